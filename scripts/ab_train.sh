#!/usr/bin/env bash
# Compares whole training runs of an older commit and of the working tree **on the same host in
# the same minutes**: the two `pglqmix train` processes take turns of TURN seconds, the one
# whose turn it is running on every vCPU (its default threads) while the other is stopped
# (SIGSTOP / SIGCONT). Each run's active time is the sum of its turns; the `wall_s` of its
# summary counts the stops too. On a shared VM two runs made half an hour apart differ by more
# than a tenth (docs/PERFORMANCE.md, "Whole training runs"), so only such a pair's ratio counts.
#
#   scripts/ab_train.sh OLD_REV [TRAIN_ARG...]     e.g. scripts/ab_train.sh 23a846f --seed 1
#
# TRAIN_ARG: what both runs get after `pglqmix train` (default: --seed 1, the default run);
# `--out` and `--quiet` are set here. TURN (environment, default 60): seconds per turn.
# The old commit is exported under target/ab-train/old and built there, the working tree in
# its usual target directory; the runs are written to
# target/ab-train/runs/{old,new}. At the end the script prints both active times, their ratio,
# and whether the two metrics.csv agree in every column but the wall times (`wall_s`,
# `eval_wall_s`). Ctrl-C stops both runs (their `last` checkpoints are saved as on any SIGTERM).
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$(pwd)
. scripts/ab_common.sh
[ $# -ge 1 ] || { echo "usage: scripts/ab_train.sh OLD_REV [TRAIN_ARG...]" >&2; exit 2; }
REV=$1; shift
SHA=$(old_commit "$REV") || exit 2
ARGS=("$@")
[ ${#ARGS[@]} -gt 0 ] || ARGS=(--seed 1)
for a in "${ARGS[@]}"; do
    case $a in --out|--out=*|--quiet) echo "TRAIN_ARG: '$a' is set by the script; leave it out" >&2; exit 2 ;; esac
done
TURN=${TURN:-60}
[[ $TURN =~ ^[1-9][0-9]*$ ]] || { echo "TURN: '$TURN' is not a whole number of seconds (>= 1)" >&2; exit 2; }
AB="$ROOT/target/ab-train"
OLD="$AB/old"
# `tar -m`: the files get the time of extraction, so cargo never reuses a newer build for an
# older revision (git archive stamps the commit's time; see scripts/ab_env.sh).
if [ "$(cat "$OLD/.export" 2>/dev/null)" != "$SHA" ]; then
    rm -rf "$OLD" && mkdir -p "$OLD"
    git archive "$SHA" | tar -x -m -C "$OLD"
    echo "$SHA" > "$OLD/.export"
fi
echo "building $REV ($SHA) and the working tree of $(git rev-parse --short HEAD)" >&2
cargo build --release --quiet -p pglqmix --manifest-path "$OLD/Cargo.toml" --target-dir "$AB/old-target"
NEW_TARGET=${CARGO_TARGET_DIR:-$ROOT/target}
cargo build --release --quiet -p pglqmix --target-dir "$NEW_TARGET"
BIN_OLD="$AB/old-target/release/pglqmix"
BIN_NEW="$NEW_TARGET/release/pglqmix"
RUNS="$AB/runs"
rm -rf "$RUNS" && mkdir -p "$RUNS"
echo "old: $REV ($SHA), new: the working tree of $(git rev-parse --short HEAD)"
host_line
echo "train ${ARGS[*]}, turns of $TURN s"

# A run is alive while its process exists and is no zombie (a child that has exited but not
# been waited for still answers `kill -0`).
alive() { [ -r "/proc/$1/stat" ] && [ "$(awk '{print $3}' "/proc/$1/stat")" != Z ]; }
PIDS=()
stop_all() {
    for p in "${PIDS[@]}"; do
        kill -TERM "$p" 2>/dev/null || true
        kill -CONT "$p" 2>/dev/null || true
    done
    wait || true
    echo "stopped; the runs so far are in $RUNS" >&2
    exit 130
}
trap stop_all INT TERM HUP

# Each process is stopped as soon as it exists, before it has done any work.
"$BIN_OLD" train "${ARGS[@]}" --out "$RUNS/old" --quiet > "$RUNS/old.log" 2>&1 &
P_OLD=$!; kill -STOP "$P_OLD"; PIDS+=("$P_OLD")
"$BIN_NEW" train "${ARGS[@]}" --out "$RUNS/new" --quiet > "$RUNS/new.log" 2>&1 &
P_NEW=$!; kill -STOP "$P_NEW"; PIDS+=("$P_NEW")

declare -A active=([old]=0 [new]=0) pid=([old]=$P_OLD [new]=$P_NEW)
now_ms() { echo $(( $(date +%s%N) / 1000000 )); }
side=old; turns=0
while alive "$P_OLD" || alive "$P_NEW"; do
    alive "${pid[$side]}" || { [ $side = old ] && side=new || side=old; }
    p=${pid[$side]}
    t0=$(now_ms); kill -CONT "$p"
    end=$(( t0 + TURN * 1000 ))
    while alive "$p" && [ "$(now_ms)" -lt "$end" ]; do sleep 0.2; done
    kill -STOP "$p" 2>/dev/null || true
    active[$side]=$(( active[$side] + $(now_ms) - t0 ))
    turns=$((turns + 1))
    echo "$(date -u +%T) turn $turns ($side): old ${active[old]} ms, new ${active[new]} ms" >> "$RUNS/turns.log"
    [ $side = old ] && side=new || side=old
done
rc=0
wait "$P_OLD" || rc=$?
[ $rc -eq 0 ] || { echo "the old run failed (exit $rc; $RUNS/old.log):" >&2; tail -n 5 "$RUNS/old.log" >&2; exit 1; }
wait "$P_NEW" || rc=$?
[ $rc -eq 0 ] || { echo "the new run failed (exit $rc; $RUNS/new.log):" >&2; tail -n 5 "$RUNS/new.log" >&2; exit 1; }
awk -v o="${active[old]}" -v n="${active[new]}" -v t="$turns" 'BEGIN {
    printf "active time: old %.1f s, new %.1f s, new/old %.3f (%d turns)\n", o / 1000, n / 1000, n / o, t }'
# Every column but wall_s (4) and eval_wall_s (14).
if cmp -s <(cut -d, -f1-3,5-13 "$RUNS/old/metrics.csv") <(cut -d, -f1-3,5-13 "$RUNS/new/metrics.csv"); then
    echo "metrics.csv: equal in every column but the wall times"
else
    echo "metrics.csv: the runs differ (compare $RUNS/old/metrics.csv and $RUNS/new/metrics.csv)"
fi
