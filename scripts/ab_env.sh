#!/usr/bin/env bash
# Compares the environment (pgl-env) of an older commit with the working tree's, **in one
# process**, taking turns of MS milliseconds: on a shared or throttled machine two separate
# runs of one binary differ by ±25% from one minute to the next, while short turns (100 ms) inside
# one process see the same host (docs/perf/env.md, "Comparing two builds in one process").
#
#   scripts/ab_env.sh OLD_REV [LINE...]     e.g. scripts/ab_env.sh main random20 guided40 inst40
#
# LINE (default: random20 guided20 guided40 inst20 inst40):
#   randomS  128 training environments of S³ × 4 UAVs (the default config, pool and stepping
#            threads, as `pglqmix_env.VecEnv(128)`), every UAV uniformly among its available
#            actions: the walk of python/bench/bench_step.py
#   guidedS  the same, the next node of the reference path with probability 0.9, else a random
#            action (env_timing's "guided" line)
#   instS    make_instance on S³ (fresh seeds)
# ROUNDS and MS (environment, default 40 and 100): turns per line and their length.
#
# Both sides run the same policy code, so only the environment differs. The old commit's
# crates/env is exported under target/ab-env/old as a package renamed pgl-env-old; the
# comparison program is scripts/ab_env/main.rs (built under target/ab-env/crate).
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$(pwd)
. scripts/ab_common.sh
[ $# -ge 1 ] || { echo "usage: scripts/ab_env.sh OLD_REV [LINE...]" >&2; exit 2; }
REV=$1; shift
SHA=$(old_commit "$REV") || exit 2
LINES=("$@")
[ ${#LINES[@]} -gt 0 ] || LINES=(random20 guided20 guided40 inst20 inst40)
for l in "${LINES[@]}"; do
    [[ $l =~ ^(random|guided|inst)[0-9]+$ ]] || {
        echo "LINE: '$l' is not randomS, guidedS or instS (S a cube side, e.g. random20)" >&2; exit 2; }
done
ROUNDS=${ROUNDS:-40}
MS=${MS:-100}
AB="$ROOT/target/ab-env"
OLD="$AB/old"
# The marker `.export` (not the `.rev` of exports made before `tar -m`, whose builds may be
# stale) names the revision exported.
if [ "$(cat "$OLD/.export" 2>/dev/null)" != "$SHA" ]; then
    rm -rf "$OLD" && mkdir -p "$OLD"
    # -m: the files get the time of extraction. `git archive` stamps them with the commit's
    # time, and cargo rebuilds a path crate only when its sources are newer than the last
    # build, so an older revision extracted after a newer one would silently reuse that build.
    git archive "$SHA" Cargo.toml crates/env | tar -x -m -C "$OLD"
    sed -i 's/^name = "pgl-env"$/name = "pgl-env-old"/' "$OLD/crates/env/Cargo.toml"
    # Its own workspace of that one crate (the old root lists members not exported): every
    # `members` / `default-members` array, one line or several, becomes ["crates/env"].
    awk '
        skip { if ($0 ~ /\]/) skip = 0; next }
        /^(default-)?members[ \t]*=/ {
            key = ($0 ~ /^default/) ? "default-members" : "members"
            print key " = [\"crates/env\"]"
            if ($0 !~ /\]/) skip = 1
            next
        }
        { print }
    ' "$OLD/Cargo.toml" > "$OLD/Cargo.toml.new" && mv "$OLD/Cargo.toml.new" "$OLD/Cargo.toml"
    echo "$SHA" > "$OLD/.export"
fi
mkdir -p "$AB/crate/src"
cp scripts/ab_env/main.rs "$AB/crate/src/main.rs"
cat > "$AB/crate/Cargo.toml" <<TOML
[package]
name = "ab-env"
version = "0.1.0"
edition = "2021"
publish = false

[workspace]

[dependencies]
old = { package = "pgl-env-old", path = "$OLD/crates/env" }
new = { package = "pgl-env", path = "$ROOT/crates/env" }
rand = "0.8"
rand_chacha = "0.3"

# The repository's release profile.
[profile.release]
debug = 1
codegen-units = 4
TOML
cargo build --release --quiet --manifest-path "$AB/crate/Cargo.toml" --target-dir "$AB/target"
echo "old: $REV ($SHA), new: the working tree of $(git rev-parse --short HEAD)"
host_line
for l in "${LINES[@]}"; do
    "$AB/target/release/ab-env" "$l" "$ROUNDS" "$MS"
done
