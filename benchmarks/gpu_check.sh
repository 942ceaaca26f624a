#!/usr/bin/env bash
# The GPU check, for the lent device machine (no network; what it needs arrives with the calls, see README "GPU
# check"): bash benchmarks/gpu_check.sh [--bundle DIR] [--device cuda:0|cpu] [--quick] [--budget SECONDS]
#
# Installs the bundle's last part (gpu_stage.sh), then, inside one deadline (--budget, default 480 s, each step
# cut to what is left), writes under $OUT (default gpu_check_out/):
#   1. throughput (benchmarks/throughput.py) at 1e5 and 1e6 elements, hex8r and hex8i, on cuda:0, and beside it on
#      the same machine's CPU (the CPU run in parallel, on other cores: warpcrack's CPU backend and the scipy
#      baseline are one thread each) at 1e5 and 1e6 hex8r and 1e5 hex8i, for the ratios;
#   2. the contact overhead at 20 % crack on cuda:0 (benchmarks/contact_overhead.py, both sliding formulations),
#      then the headline scene (warpcrack run examples/scenes/sandwich_delamination.toml) on cuda:0, and on the
#      CPU beside it, with their wall times (the contact kernels are compiled by then);
#   3. the test suite's cuda:0 tests (every test with the 'device' fixture at cuda:0, and tests/test_devices.py's
#      CPU/CUDA agreement tests): pytest -k cuda -n 8;
#   4. the largest meshes the time allows, hex8r then hex8i (2e6 elements, warpcrack alone: its scipy baseline
#      would take minutes to assemble; GPU memory holds far more, the gmsh mesh build is what costs).
# and summary.txt (the key numbers), log.txt (all output) and results.tar.gz (every step's output and JSON).
# --device cpu --quick is the dry run of the same steps on the CPU at small sizes (benchmarks/gpu_dry_run.sh).
set -uo pipefail
cd "$(dirname "$0")/.."
BUNDLE=.gpu_bundle DEVICE=cuda:0 QUICK=0 BUDGET=480
while [ $# -gt 0 ]; do
    case "$1" in
        --bundle) BUNDLE=$2; shift 2 ;;
        --device) DEVICE=$2; shift 2 ;;
        --quick) QUICK=1; shift ;;
        --budget) BUDGET=$2; shift 2 ;;
        *) echo "gpu_check: unknown argument $1 (see the header of $0)" >&2; exit 2 ;;
    esac
done
export OUT="${OUT:-gpu_check_out}" WORK="${WORK:-.gpu_cache}"
mkdir -p "$OUT" "$WORK"
RES="$WORK/results"
START=$(date +%s)

# step NAME SECONDS CMD...: run CMD with its output in $RES/NAME.txt, cut to the time left before the deadline;
# its exit status and wall time go to $RES/steps.tsv, its last lines to the log. SIG=INT: stop it with SIGINT,
# on which pytest still reports and writes its junit XML for the tests it ran.
step() {
    local name=$1 want=$2; shift 2
    local left=$(( BUDGET - ($(date +%s) - START) ))
    [ "$want" -gt "$left" ] && want=$left
    if [ "$want" -lt 15 ]; then
        echo "-- $name: skipped, the ${BUDGET} s budget is spent"; printf '%s\tskipped\t0\n' "$name" >> "$RES/steps.tsv"
        return 0
    fi
    echo "-- $name (≤ $want s): $*"
    local t0 rc; t0=$(date +%s.%N)
    timeout -s "${SIG:-TERM}" -k 20 "$want" "$@" > "$RES/$name.txt" 2>&1; rc=$?
    local wall; wall=$(python3 -c "print(f'{$(date +%s.%N) - $t0:.1f}')")
    printf '%s\t%s\t%s\n' "$name" "$rc" "$wall" >> "$RES/steps.tsv"
    echo "-- $name: rc $rc in $wall s$([ "$rc" -eq 124 ] && echo ' (timed out)')"
    tail -n "${TAIL:-12}" "$RES/$name.txt" | sed 's/^/   | /'
}

check() {
    bash benchmarks/gpu_stage.sh "$BUNDLE" || { echo "gpu_check: the bundle is not complete or does not import (see above); nothing run"; return 3; }
    # shellcheck source=gpu_env.sh
    source benchmarks/gpu_env.sh
    rm -rf "$RES" "$WORK"/headline_*; mkdir -p "$RES"
    printf 'step\trc\twall_s\n' > "$RES/steps.tsv"
    echo "== check on $DEVICE (quick $QUICK), budget $BUDGET s, from $(date -u +%FT%TZ); Warp kernel cache $WARP_CACHE_PATH"
    local tp=(python3 benchmarks/throughput.py --no-calculix)
    local run=(python3 -m warpcrack.cli run examples/scenes/sandwich_delamination.toml --no-progress)
    local co=(python3 benchmarks/contact_overhead.py --fractions 0.2 --sliding small finite)
    local pt=(python3 -m pytest -q -p no:cacheprovider -rfE)
    if [ "$DEVICE" != cpu ]; then
        # 1-2. on the GPU: throughput, then the headline; on other cores at the same time, the same machine's CPU
        #      figures (each of these runs on one thread), then the headline on the CPU
        (
            TAIL=6 step throughput_cpu 100 "${tp[@]}" --device cpu --elements hex8r --sizes 100000 --target 0.5 \
                --json "$RES/throughput_cpu.json"
            TAIL=4 step throughput_cpu_1e6 120 "${tp[@]}" --device cpu --elements hex8r --sizes 1000000 --target 0.5 \
                --no-baseline --json "$RES/throughput_cpu_1e6.json"
            TAIL=4 step throughput_cpu_hex8i 60 "${tp[@]}" --device cpu --elements hex8i --sizes 100000 --target 0.5 \
                --json "$RES/throughput_cpu_hex8i.json"
            TAIL=6 step headline_cpu 60 "${run[@]}" --device cpu --out "$WORK/headline_cpu"
        ) &
        local cpu_chain=$!
        step throughput_cuda 200 "${tp[@]}" --device "$DEVICE" --elements hex8r hex8i --sizes 100000 1000000 \
            --target 0.5 --no-baseline --json "$RES/throughput_cuda.json"
        # 2. contact overhead (it compiles the contact kernels too), then the headline
        step contact_overhead_cuda 50 "${co[@]}" --device "$DEVICE" --steps 500 --json "$RES/contact_overhead_cuda.json"
        TAIL=6 step headline_cuda 90 "${run[@]}" --device "$DEVICE" --out "$WORK/headline_cuda"
        wait $cpu_chain
        # 3. the tests on cuda:0
        SIG=INT step tests_cuda 150 "${pt[@]}" -n 8 -k cuda tests/ --junitxml "$RES/tests_cuda.xml"
        # 4. the largest mesh the budget allows
        step throughput_cuda_large 90 "${tp[@]}" --device "$DEVICE" --elements hex8r --sizes 2000000 --target 0.5 \
            --no-baseline --memory-budget 64 --json "$RES/throughput_cuda_large.json"
        step throughput_cuda_large_hex8i 90 "${tp[@]}" --device "$DEVICE" --elements hex8i --sizes 2000000 \
            --target 0.5 --no-baseline --memory-budget 64 --json "$RES/throughput_cuda_large_hex8i.json"
    else
        # the dry run: the same steps on the CPU, small (--quick), or at the GPU sizes (without --quick)
        local sizes=(100000 1000000) target=0.5 steps=500 quick=()
        [ "$QUICK" = 1 ] && sizes=(2000) target=0.05 steps=50 quick=(--quick)
        step throughput_cpu 200 "${tp[@]}" --device cpu --elements hex8r hex8i --sizes "${sizes[@]}" --target $target \
            --json "$RES/throughput_cpu.json"
        step contact_overhead_cpu 120 "${co[@]}" --device cpu --steps $steps --json "$RES/contact_overhead_cpu.json"
        TAIL=6 step headline_cpu 200 "${run[@]}" "${quick[@]}" --device cpu --out "$WORK/headline_cpu"
        SIG=INT step tests_cpu 300 "${pt[@]}" -n "${GPU_CHECK_WORKERS:-2}" ${GPU_CHECK_TESTS:-tests/test_devices.py \
            tests/test_elements.py} --junitxml "$RES/tests_cpu.xml"
    fi
    for d in "$WORK"/headline_*; do [ -f "$d/summary.json" ] && cp "$d/summary.json" "$RES/$(basename "$d")_summary.json"; done
    python3 benchmarks/gpu_summary.py "$RES" "$START" | tee "$OUT/summary.txt"
    tar -czf "$OUT/results.tar.gz" -C "$WORK" results
    echo "gpu_check done in $(( $(date +%s) - START )) s: $OUT/summary.txt, $OUT/log.txt, $OUT/results.tar.gz"
}
check 2>&1 | tee "$OUT/log.txt"
exit "${PIPESTATUS[0]}"
