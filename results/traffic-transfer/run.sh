#!/usr/bin/env bash
# The transfer table of the README ("Crossing traffic"): every published traffic policy
# (results/traffic-N/weights/sS, trained with N UAVs) flown greedily on every traffic suite of
# 20³ (results/traffic-M/suite.json, M = 4, 8, 16), validated by our rules. Writes
# transfer.csv (one row per policy and suite). Then the same with UAVs parked on their targets
# as obstacles for the others (`eval --env "parked_as_obstacles = true"`; docs/ENV.md, "Parked
# UAVs"), whatever the policy was trained with: transfer-parked.csv. Last the policies trained
# with that option (results/traffic-N/parked/weights/sS, experiments/traffic-N-parked.toml),
# which fly with it as trained: transfer-trained-parked.csv; and those trained with the
# give-way flags too (results/traffic-N/giveway/weights/sS, experiments/traffic-8-giveway.toml):
# transfer-trained-giveway.csv. The trajectories and validations
# go to cells/ (not committed; re-made in a few minutes).
#   results/traffic-transfer/run.sh            # BIN=path/to/pglqmix to use another binary
set -euo pipefail
cd "$(dirname "$0")/../.."
B=${BIN:-target/release/pglqmix}
D=results/traffic-transfer
mkdir -p "$D/cells"
for mode in plain parked trained-parked trained-giveway; do
  csv=$D/transfer.csv
  weights=(results/traffic-*/weights/s*)
  [ "$mode" = parked ] && csv=$D/transfer-parked.csv
  case $mode in trained-*)
    csv=$D/transfer-$mode.csv && weights=(results/traffic-*/"${mode#trained-}"/weights/s*) ;;
  esac
  out="$csv.tmp"
  echo "trained_on,seed,evaluated_on,episodes,successes,collisions,timeouts,success_rate,mean_soc" > "$out"
  for w in "${weights[@]}"; do
    [ -d "$w" ] || continue
    trained=$(basename "$(dirname "$(dirname "$w")")")
    case $mode in trained-*)
      trained=$(basename "$(dirname "$(dirname "$(dirname "$w")")")")-${mode#trained-} ;;
    esac
    seed=$(basename "$w")
    for suite in results/traffic-4 results/traffic-8 results/traffic-16; do
      m=$(basename "$suite")
      t="$D/cells/$trained-$seed-on-$m-$mode.json"
      env=()
      [ "$mode" = parked ] && env=(--env "parked_as_obstacles = true")
      "$B" eval --checkpoint "$w" --suite "$suite/suite.json" "${env[@]}" --out "$t" > /dev/null 2>&1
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
