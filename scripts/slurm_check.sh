#!/usr/bin/env bash
# A real-Slurm check of `pglqmix sweep --slurm` (docs/SWEEP.md): installs Debian's slurm-wlm and
# munge when missing, starts a single-node Slurm on this machine (munged, slurmctld and slurmd
# with a generated slurm.conf in a temporary folder: proctrack/linuxproc, task/none, no
# cgroups), submits a small --quick sweep (PGL-QMIX seeds 1-2 and CBS on 20³) as a job array,
# stops one running task with SIGTERM to check that it checkpoints, requeues and resumes,
# waits for the array, checks that the manifest says every run is done, reports the
# directory with `pglqmix report`, and stops the daemons it started.
# Prints "skipped: <why>" and exits 0 when Slurm cannot be installed or started here; exits 1
# when the sweep under Slurm does not work.
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$PWD
echo "== Slurm job arrays on a single-node Slurm (scripts/slurm_check.sh)"

skip() { echo "skipped: $*"; exit 0; }
fail() { echo "slurm_check: FAILED: $*" >&2; exit 1; }

BIN=${PGLQMIX_BIN:-$ROOT/target/release/pglqmix}
if [ ! -x "$BIN" ]; then
  command -v cargo >/dev/null || skip "no pglqmix binary at $BIN and no cargo to build it"
  nice -n 19 cargo build --release -p pglqmix
fi

if ! command -v slurmctld >/dev/null || ! command -v slurmd >/dev/null || ! command -v munged >/dev/null; then
  [ "$(id -u)" -eq 0 ] || skip "slurm-wlm is not installed and installing it needs root"
  command -v apt-get >/dev/null || skip "slurm-wlm is not installed and there is no apt-get"
  echo "== installing slurm-wlm and munge (apt-get)"
  if ! (nice -n 19 apt-get update -qq && DEBIAN_FRONTEND=noninteractive nice -n 19 \
        apt-get install -y -qq --no-install-recommends slurm-wlm munge) >/tmp/slurm_check_apt.log 2>&1; then
    tail -5 /tmp/slurm_check_apt.log
    skip "apt-get install slurm-wlm munge failed (log: /tmp/slurm_check_apt.log)"
  fi
fi
[ "$(id -u)" -eq 0 ] || skip "starting munged, slurmctld and slurmd here needs root"

T=$(mktemp -d /tmp/pgl-slurm-check.XXXXXX)
chmod 755 "$T"
PIDS=()
cleanup() {
  for p in "${PIDS[@]:-}"; do
    [ -n "$p" ] && kill "$p" 2>/dev/null || true
  done
  sleep 1
}
trap cleanup EXIT

# munge: a key, and a daemon unless one answers already.
if ! munge -n </dev/null >/dev/null 2>&1; then
  if [ ! -s /etc/munge/munge.key ]; then
    (command -v mungekey >/dev/null && mungekey --create --keyfile=/etc/munge/munge.key) \
      || dd if=/dev/urandom of=/etc/munge/munge.key bs=1024 count=1 2>/dev/null
    chown munge:munge /etc/munge/munge.key 2>/dev/null || true
    chmod 400 /etc/munge/munge.key
  fi
  mkdir -p /run/munge /var/lib/munge /var/log/munge
  chown munge:munge /run/munge /var/lib/munge /var/log/munge 2>/dev/null || true
  if id munge >/dev/null 2>&1; then
    runuser -u munge -- munged --foreground >"$T/munged.log" 2>&1 &
  else
    munged --foreground --force >"$T/munged.log" 2>&1 &
  fi
  PIDS+=($!)
  for _ in $(seq 50); do munge -n </dev/null >/dev/null 2>&1 && break; sleep 0.2; done
  munge -n </dev/null >/dev/null 2>&1 || { tail -5 "$T/munged.log"; skip "munged did not start"; }
fi

HOST=$(hostname -s)
CPUS=$(nproc)
MEM_MB=$(( $(awk '/MemTotal/ {print $2}' /proc/meminfo) / 1024 - 256 ))
mkdir -p "$T/state" "$T/spool"
cat >"$T/slurm.conf" <<EOF
ClusterName=pglcheck
SlurmctldHost=$HOST(127.0.0.1)
SlurmctldPort=16817
SlurmdPort=16818
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
StateSaveLocation=$T/state
SlurmdSpoolDir=$T/spool
SlurmctldPidFile=$T/slurmctld.pid
SlurmdPidFile=$T/slurmd.pid
SlurmctldLogFile=$T/slurmctld.log
SlurmdLogFile=$T/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
MpiDefault=none
ReturnToService=2
MaxArraySize=1001
MinJobAge=600
KillWait=30
NodeName=$HOST NodeAddr=127.0.0.1 CPUs=$CPUS RealMemory=$MEM_MB State=UNKNOWN
PartitionName=check Nodes=ALL Default=YES MaxTime=INFINITE State=UP
EOF
export SLURM_CONF="$T/slurm.conf"
echo "== single-node Slurm in $T ($HOST, $CPUS CPUs, ${MEM_MB} MB)"
slurmctld -D -f "$SLURM_CONF" >"$T/slurmctld.out" 2>&1 &
PIDS+=($!)
slurmd -D -f "$SLURM_CONF" >"$T/slurmd.out" 2>&1 &
PIDS+=($!)
up=""
for _ in $(seq 60); do
  if sinfo -h -o "%t" 2>/dev/null | grep -qE "^(idle|mix|alloc)"; then up=1; break; fi
  sleep 1
done
if [ -z "$up" ]; then
  tail -5 "$T/slurmctld.log" "$T/slurmd.log" "$T/slurmctld.out" "$T/slurmd.out" 2>/dev/null || true
  skip "slurmctld/slurmd did not bring the node up"
fi

# The small sweep under --quick. 12,000 steps, so that after the first checkpoint (the
# evaluation at 6,000) training goes on for several seconds of updates: the SIGTERM below must
# land in `train`, not in the eval/validate steps after it (with 2,000 steps training ended
# 2 s after its first checkpoint, and the signal could miss it).
cat >"$T/check.toml" <<'EOF'
[sweep]
algos = ["pgl-qmix", "cbs"]
grids = [20]
seeds = [1, 2]
quick_steps = 12_000
EOF
OUT="$T/sweep"
"$BIN" sweep "$T/check.toml" --quick --out "$OUT" --slurm --time 00:20:00 --cpus-per-task 1 \
  --array-limit 2 --partition check
[ -f "$OUT/sweep.sbatch" ] || fail "no sweep.sbatch written"
JOB=$(sbatch --parsable "$OUT/sweep.sbatch") || fail "sbatch refused $OUT/sweep.sbatch"
JOB=${JOB%%;*}
echo "== submitted array job $JOB"

# Task 0 (pgl-qmix-20-s1): once it has a checkpoint, SIGTERM its batch shell (what Slurm
# sends before the time limit): it must save, requeue itself and finish on its next start.
for _ in $(seq 240); do
  [ -f "$OUT/pgl-qmix-20-s1/checkpoints/last/model.safetensors" ] && break
  sleep 0.5
done
[ -f "$OUT/pgl-qmix-20-s1/checkpoints/last/model.safetensors" ] || fail "task 0 made no checkpoint"
scancel --signal=TERM --batch "${JOB}_0" || fail "scancel --signal=TERM --batch ${JOB}_0"
echo "== sent SIGTERM to task ${JOB}_0"

deadline=$((SECONDS + 480))
while squeue -h -j "$JOB" 2>/dev/null | grep -q .; do
  # A requeued task waits for its begin time; let it start now.
  for t in $(squeue -h -j "$JOB" -t PD -o "%i" 2>/dev/null); do
    scontrol update jobid="$t" StartTime=now >/dev/null 2>&1 || true
  done
  [ $SECONDS -lt $deadline ] || { squeue -j "$JOB"; fail "the array did not finish in 8 minutes"; }
  sleep 2
done

echo "== manifest"
cut -c1-120 "$OUT/manifest.jsonl"
runs=$(grep -c . "$OUT/manifest.jsonl")
done_runs=$(grep -c '"state":"done"' "$OUT/manifest.jsonl" || true)
[ "$runs" -eq 3 ] || fail "expected 3 runs in the manifest, found $runs"
[ "$done_runs" -eq "$runs" ] || { tail -20 "$OUT"/logs/*; fail "$done_runs of $runs runs done"; }
grep '"name":"pgl-qmix-20-s1"' "$OUT/manifest.jsonl" | grep -q '"attempts":2' \
  || fail "pgl-qmix-20-s1 was not interrupted and resumed (attempts != 2)"
grep -q "pglqmix train --resume pgl-qmix-20-s1" "$OUT/logs/pgl-qmix-20-s1.log" \
  || fail "pgl-qmix-20-s1 did not resume with train --resume"

"$BIN" report "$OUT" --out "$OUT/report" --bootstrap-reps 2000 >"$T/report.txt" 2>&1 \
  || { tail -5 "$T/report.txt"; fail "pglqmix report $OUT failed"; }
for needle in "Table 3" "Table 4" "Success rates over seeds"; do
  grep -q "$needle" "$OUT/report/report.md" || fail "report.md lacks $needle"
done
echo "slurm_check: ok: 3 runs done under Slurm (one SIGTERMed, requeued and resumed), report written"
rm -rf "$T"
