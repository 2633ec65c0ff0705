# Helpers of scripts/ab_env.sh and scripts/ab_train.sh (sourced, not run).

# old_commit REV: prints the full commit REV names, or says why not and fails.
old_commit() {
    git rev-parse --verify --quiet "$1^{commit}" || {
        echo "OLD_REV: '$1' is not a commit of this repository" >&2; return 2; }
}

# host_line: the CPU, its vCPU count and its vector flags, for the record beside every figure.
host_line() {
    echo "host: $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs), $(nproc) vCPUs, flags: $(grep -m1 flags /proc/cpuinfo | tr ' ' '\n' | grep -E '^(avx2|fma|avx512[a-z0-9_]*|avx_vnni|amx[a-z0-9_]*)$' | tr '\n' ' ')"
}
