"""Where and when the failed episodes of a trajectory file first break the rules.

    python3 fail_where.py SUITE TRAJ [EARLY_STEPS]

Each failed episode is replayed to its first violation (two UAVs in one voxel: "parked" when
one of them has finished on its target, else "vertex"; two UAVs exchanging voxels: "swap"; no
violation: "timeout"), the same classes and counts as `pglqmix report paths`'s failures table.
Each is then placed: in the first EARLY_STEPS steps (default 7: the UAVs leaving the start
slab), in the target slab (x >= nx - max(1, nx // 5), the crossing scenarios' targets), or
between.
"""
import collections, json, sys

suite, traj = json.load(open(sys.argv[1])), json.load(open(sys.argv[2]))
early_steps = int(sys.argv[3]) if len(sys.argv) > 3 else 7
inst = {i['index']: i for i in suite['instances']}
nx = suite['size']
target_x = nx - max(1, nx // 5)
where = {w: collections.Counter() for w in ('early', 'target slab', 'between')}
for e in traj['episodes']:
    if e['outcome'] == 'success':
        continue
    paths, targets = e['paths'], [tuple(t) for t in inst[e['instance']]['targets']]
    pos = lambda i, k: tuple(paths[i][min(k, len(paths[i]) - 1)])
    first = None
    for k in range(1, max(len(p) for p in paths)):
        cur = [pos(i, k) for i in range(len(paths))]
        prev = [pos(i, k - 1) for i in range(len(paths))]
        parked = [all(tuple(p) == targets[i] for p in paths[i][k - 1:]) for i in range(len(paths))]
        for v, n in collections.Counter(cur).items():
            if n > 1:
                ids = [i for i in range(len(paths)) if cur[i] == v]
                first = (k, 'parked' if any(parked[i] for i in ids) else 'vertex', v)
                break
        if first is None:
            for i in range(len(paths)):
                for j in range(i + 1, len(paths)):
                    if cur[i] == prev[j] and cur[j] == prev[i] and cur[i] != cur[j]:
                        first = (k, 'swap', cur[i])
        if first:
            break
    if first is None:
        where['between']['timeout'] += 1
        continue
    k, kind, v = first
    w = 'early' if k <= early_steps else 'target slab' if v[0] >= target_x else 'between'
    where[w][kind] += 1
print(f"{sys.argv[2]}: steps 1-{early_steps} / target slab x >= {target_x} / between")
for w, c in where.items():
    print(f"  {w}: {sum(c.values())} {dict(sorted(c.items()))}")
