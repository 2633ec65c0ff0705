"""How the UAVs of each failed episode first meet, and whether they saw each other.

    python3 meetings.py SUITE TRAJ [K]

For each failed episode's first two-UAV violation at step k: "together" (both entered a voxel
that was free at k-1), "into a UAV" (one was already there at k-1), or "swap"; and, at k-1,
each UAV's rank among the other's visible UAVs (within r_o = 3, nearest first, ties by lower
index), i.e. whether it was among the K nearest the observation holds (default 4).
"""
import collections, json, sys

suite, traj = json.load(open(sys.argv[1])), json.load(open(sys.argv[2]))
K = int(sys.argv[3]) if len(sys.argv) > 3 else 4
R = 3.0
kinds, seen, nearest = collections.Counter(), collections.Counter(), 0
for e in traj['episodes']:
    if e['outcome'] == 'success':
        continue
    paths = e['paths']
    n = len(paths)
    at = lambda k: [tuple(p[min(k, len(p) - 1)]) for p in paths]
    hit = None
    for k in range(1, max(len(p) for p in paths)):
        cur, prev = at(k), at(k - 1)
        for i in range(n):
            for j in range(i + 1, n):
                if cur[i] == cur[j]:
                    hit = (k, i, j, 'into a UAV' if cur[i] in (prev[i], prev[j]) else 'together')
                elif cur[i] == prev[j] and cur[j] == prev[i]:
                    hit = (k, i, j, 'swap')
                if hit:
                    break
            if hit:
                break
        if hit:
            break
    if not hit:
        kinds['timeout'] += 1
        continue
    k, a, b, kind = hit
    kinds[kind] += 1
    prev = at(k - 1)
    d2 = lambda x, y: sum((prev[x][t] - prev[y][t]) ** 2 for t in range(3))
    def rank(x, y):
        vis = sorted((d2(x, j), j) for j in range(n) if j != x and d2(x, j) ** 0.5 <= R)
        ids = [j for _, j in vis]
        return ids.index(y) if y in ids else None
    ra, rb = rank(a, b), rank(b, a)
    ok = lambda r: r is not None and r < K
    seen['both saw the other' if ok(ra) and ok(rb) else 'one saw the other' if ok(ra) or ok(rb) else 'neither saw the other'] += 1
    nearest += ra == 0 and rb == 0
print(f"{sys.argv[2]}: {dict(kinds)}; {dict(seen)} (K = {K}); each the other's nearest: {nearest}")
