#!/usr/bin/env bash
# Right of way (`env.right_of_way`, docs/ENV.md "Right of way") on the crossing-traffic suites:
# the A* prior flown without learning (`pglqmix eval --prior`) and every published traffic
# policy (results/traffic-N/weights/sS, results/traffic-N/{parked,giveway}/weights/sS), each flown under
# four sets of masks, whatever it was trained with: none (the paper's rules), parked UAVs as
# obstacles, right of way, both. Every trajectory file is validated by our rules; matrix.csv
# has one row per policy, suite and masks: successes, collisions, timeouts, and the mean over
# the solved maps of the sum of costs divided by CBS's on the same map (CBS solves them all).
# Trajectories and validations go to cells/ (not committed; re-made in about a minute).
#   results/traffic-row/run.sh            # BIN=path/to/pglqmix to use another binary
set -euo pipefail
cd "$(dirname "$0")/../.."
B=${BIN:-target/release/pglqmix}
D=results/traffic-row
mkdir -p "$D/cells"
declare -A MASKS=(
  [none]="parked_as_obstacles = false
right_of_way = false"
  [parked]="parked_as_obstacles = true
right_of_way = false"
  [row]="parked_as_obstacles = false
right_of_way = true"
  [parked+row]="parked_as_obstacles = true
right_of_way = true"
)
out="$D/matrix.csv.tmp"
echo "policy,suite,masks,episodes,successes,collisions,timeouts,success_rate,soc_vs_cbs" > "$out"
for suite in traffic-4 traffic-8 traffic-16 traffic-16-40; do
  S=results/$suite
  "$B" validate --suite "$S/suite.json" --trajectories "$S/cbs.json" --json > "$D/cells/cbs-on-$suite.validate.json" || true
  policies=(prior)
  # The policies trained on 20³ fly the 20³ suites.
  [ "$suite" != traffic-16-40 ] && policies+=(results/traffic-{4,8,16}/weights/s* results/traffic-{8,16}/{parked,giveway}/weights/s*)
  for p in "${policies[@]}"; do
    [ "$p" = prior ] || [ -d "$p" ] || continue
    if [ "$p" = prior ]; then name=prior; else
      # results/traffic-8/parked/weights/s1 -> traffic-8-parked-s1
      name=${p#results/}; name=${name/\/weights\//-}; name=${name//\//-}
    fi
    for m in none parked row parked+row; do
      t="$D/cells/$name-on-$suite-$m.json"
      if [ "$p" = prior ]; then
        "$B" eval --prior --suite "$S/suite.json" --env "${MASKS[$m]}" --out "$t" > /dev/null 2>&1
      else
        "$B" eval --checkpoint "$p" --suite "$S/suite.json" --env "${MASKS[$m]}" --out "$t" > /dev/null 2>&1
      fi
      # validate exits non-zero when an episode fails; the JSON holds the verdict either way.
      "$B" validate --suite "$S/suite.json" --trajectories "$t" --json > "${t%.json}.validate.json" || true
      python3 - "$name" "$suite" "$m" "${t%.json}.validate.json" "$D/cells/cbs-on-$suite.validate.json" >> "$out" <<'PY'
import json, sys
name, suite, masks, path, cbs_path = sys.argv[1:]
v, cbs = json.load(open(path)), json.load(open(cbs_path))
s = v["summary"]
ref = {e["instance"]: e["soc"] for e in cbs["episodes"] if e["outcome"] == "success"}
ratios = [e["soc"] / ref[e["instance"]] for e in v["episodes"]
          if e["outcome"] == "success" and e["instance"] in ref]
soc = f"{sum(ratios) / len(ratios):.4f}" if ratios else ""
print(f"{name},{suite},{masks},{s['episodes']},{s['successes']},{s['collisions']},"
      f"{s['timeouts']},{s['success_rate']:.5f},{soc}")
PY
    done
  done
done
mv "$out" "$D/matrix.csv"
column -s, -t "$D/matrix.csv"
