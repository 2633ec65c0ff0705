#!/usr/bin/env bash
# The transfer table of the README ("Crossing traffic"): every published traffic policy
# (results/traffic-N/weights/sS, trained with N UAVs) flown greedily on every traffic suite of
# 20³ (results/traffic-M/suite.json, M = 4, 8, 16), validated by our rules. Writes
# transfer.csv (one row per policy and suite). Then the same with UAVs parked on their targets
# as obstacles for the others (env.parked_as_obstacles = true written into a copy of each
# policy's config.toml; docs/ENV.md, "Parked UAVs"), whatever the policy was trained with:
# transfer-parked.csv. The trajectories and validations go to cells/ (not committed; re-made
# in a few minutes).
#   results/traffic-transfer/run.sh            # BIN=path/to/pglqmix to use another binary
set -euo pipefail
cd "$(dirname "$0")/../.."
B=${BIN:-target/release/pglqmix}
D=results/traffic-transfer
mkdir -p "$D/cells"
for mode in plain parked; do
  csv=$D/transfer.csv
  [ "$mode" = parked ] && csv=$D/transfer-parked.csv
  out="$csv.tmp"
  echo "trained_on,seed,evaluated_on,episodes,successes,collisions,timeouts,success_rate,mean_soc" > "$out"
  for w in results/traffic-*/weights/s*; do
    [ -d "$w" ] || continue
    trained=$(basename "$(dirname "$(dirname "$w")")")
    seed=$(basename "$w")
    policy=$w
    if [ "$mode" = parked ]; then
      policy="$D/cells/weights-$trained-$seed-parked"
      rm -rf "$policy"
      cp -r "$w" "$policy"
      python3 - "$policy/config.toml" <<'PY'
import sys
p = sys.argv[1]
s = open(p).read()
if "parked_as_obstacles" not in s:
    assert "\n[env]\n" in s, f"{p}: no [env] table"
    s = s.replace("\n[env]\n", "\n[env]\nparked_as_obstacles = true\n", 1)
else:
    s = s.replace("parked_as_obstacles = false", "parked_as_obstacles = true")
open(p, "w").write(s)
PY
    fi
    for suite in results/traffic-4 results/traffic-8 results/traffic-16; do
      m=$(basename "$suite")
      t="$D/cells/$trained-$seed-on-$m-$mode.json"
      "$B" eval --checkpoint "$policy" --suite "$suite/suite.json" --out "$t" > /dev/null 2>&1
      # validate exits non-zero when an episode fails; the JSON holds the verdict either way.
      "$B" validate --suite "$suite/suite.json" --trajectories "$t" --json > "${t%.json}.validate.json" || true
      python3 - "$trained" "$seed" "$m" "${t%.json}.validate.json" >> "$out" <<'PY'
import json, sys
trained, seed, m, path = sys.argv[1:]
s = json.load(open(path))["summary"]
print(f"{trained},{seed[1:]},{m},{s['episodes']},{s['successes']},{s['collisions']},"
      f"{s['timeouts']},{s['success_rate']:.5f},{s['mean_soc']:.3f}")
PY
    done
  done
  mv "$out" "$csv"
  cat "$csv"
done
