#!/usr/bin/env bash
# A stage call of the GPU check: bash benchmarks/gpu_stage.sh [BUNDLE]   (default .gpu_bundle)
# Installs (under .gpu_cache/site) every bundle file whose parts are all on this machine now, and probes the
# machine: GPU, Python, the packages the check imports. Exit 0: the bundle is complete; 3: parts still to carry
# (the next call carries the next part while the machine is warm); other: an error. Writes $OUT/stage.txt.
set -uo pipefail
cd "$(dirname "$0")/.."
BUNDLE="${1:-.gpu_bundle}"
OUT="${OUT:-gpu_check_out}"
export WORK="${WORK:-.gpu_cache}"
mkdir -p "$OUT" "$WORK"

stage() {
    echo "== stage $(date -u +%FT%TZ): $(hostname), parts here: $(ls -d "$BUNDLE"/p* 2>/dev/null | tr '\n' ' ')"
    local t0 rc; t0=$(date +%s)
    python3 benchmarks/gpu_bundle.py unpack --bundle "$BUNDLE" --work "$WORK"; rc=$?
    echo "unpack: rc $rc in $(( $(date +%s) - t0 )) s"
    [ "$rc" -eq 0 ] || [ "$rc" -eq 3 ] || return "$rc"
    # shellcheck source=gpu_env.sh
    source benchmarks/gpu_env.sh
    gpu_link_libs
    gpu_install_project
    echo "== machine"
    (nvidia-smi --query-gpu=name,memory.total,driver_version,clocks.sm --format=csv,noheader 2>&1 || echo "no nvidia-smi") | head -4
    echo "$(nproc) cores, $(free -g 2>/dev/null | awk '/Mem:/ {print $2 " GiB memory"}'), $(df -h . | awk 'NR == 2 {print $4 " free disk"}')"
    python3 benchmarks/gpu_bundle.py probe --work "$WORK" || return 1
    return "$rc"
}
stage 2>&1 | tee -a "$OUT/stage.txt"
exit "${PIPESTATUS[0]}"
