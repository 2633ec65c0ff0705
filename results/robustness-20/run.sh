#!/usr/bin/env bash
# The robustness matrix of docs/LEARN.md ("Robustness off the training distribution"): 16 suite
# families of 20³ with 4 UAVs (placement × density × obstacle kind), 128 maps each on suite
# seed 11 (no training or evaluation suite uses it), the classical planners, and the greedy
# policies given as NAME=CHECKPOINT arguments (CHECKPOINT `prior`: the A* prior flown without
# learning; a CHECKPOINT ending in `@masks`: flown with parked UAVs as obstacles and right of
# way, `env.parked_as_obstacles` and `env.right_of_way`). Re-running it rewrites every file here but
# README.md; `summary.py` turns the validations into matrix.csv and the README's table.
#   results/robustness-20/run.sh pgl-qmix-s1=results/defaults-20/weights/s1 ...
set -euo pipefail
cd "$(dirname "$0")/../.."
B=${BIN:-target/release/pglqmix}
D=results/robustness-20
SEED=${SEED:-11}
for placement in uniform cross; do
  for density in 0.12 0.20; do
    for kind in mixed urban boxes clutter; do
      cell=$D/$placement-$density-$kind
      mkdir -p "$cell"
      "$B" suite export --size 20 --seed "$SEED" --count 128 --n-uavs 4 --placement "$placement" \
        --density "$density" --kind "$kind" --out "$cell/suite.json" > /dev/null
      for a in astar pp cbs; do
        "$B" plan --algo "$a" --suite "$cell/suite.json" --out "$cell/$a.json" > /dev/null
      done
      for spec in "$@"; do
        name=${spec%%=*}
        what=${spec#*=}
        env=()
        # CHECKPOINT@masks: flown with parked UAVs as obstacles and right of way (docs/ENV.md).
        case $what in *@masks)
          what=${what%@masks}
          env=(--env $'parked_as_obstacles = true\nright_of_way = true') ;;
        esac
        # prior: the A* prior flown without learning (pglqmix eval --prior).
        if [ "$what" = prior ]; then
          "$B" eval --prior --suite "$cell/suite.json" "${env[@]}" --out "$cell/$name.json" > /dev/null
        else
          "$B" eval --checkpoint "$what" --suite "$cell/suite.json" "${env[@]}" --out "$cell/$name.json" > /dev/null
        fi
      done
      for t in "$cell"/*.json; do
        case $t in */suite.json | */validate-*.json) continue ;; esac
        n=$(basename "$t" .json)
        # validate exits non-zero when an episode fails; the JSON holds the verdict either way.
        "$B" validate --suite "$cell/suite.json" --trajectories "$t" --json > "$cell/validate-$n.json" || true
      done
      echo "$cell done"
    done
  done
done
python3 "$D/summary.py"
