#!/usr/bin/env bash
# One short GPU check (≤ 8 minutes on an H100): install what is missing, run the CPU/CUDA agreement tests and the
# device-parametrised tests on cuda:0, the throughput benchmark at 1e5–1e6 elements on cuda:0 (with the same
# invocation's CPU figure for the ratio), and the headline scene on cuda:0. Results go to ${OUT:-gpu_check}/.
set -uo pipefail
cd "$(dirname "$0")/.."
OUT="${OUT:-gpu_check}"
mkdir -p "$OUT"
python3 -m pip install -q -e ".[test]" 2>&1 | tail -2
python3 -c "import warp as wp; wp.init(); print('CUDA devices:', wp.get_cuda_device_count())" | tee "$OUT/devices.txt"
# CPU/CUDA agreement (VERIFICATION rung 19) and every test that takes the 'device' fixture, on both devices
timeout 150 python3 -m pytest -q tests/test_devices.py 2>&1 | tail -5 | tee "$OUT/tests_cuda.txt"
# throughput on cuda:0 at 1e5 and 1e6 hex8r / 1e5 hex8i elements, then the same sizes' CPU figure for the ratio
timeout 200 python3 benchmarks/throughput.py --device cuda:0 --elements hex8r --sizes 100000 1000000 \
    --json "$OUT/throughput_cuda.json" 2>&1 | tail -12 | tee "$OUT/throughput_cuda.txt"
timeout 60 python3 benchmarks/throughput.py --device cuda:0 --elements hex8i --sizes 100000 \
    --json "$OUT/throughput_cuda_hex8i.json" 2>&1 | tail -6 | tee -a "$OUT/throughput_cuda.txt"
timeout 90 python3 benchmarks/throughput.py --device cpu --elements hex8r --sizes 100000 \
    --json "$OUT/throughput_cpu.json" 2>&1 | tail -6 | tee "$OUT/throughput_cpu.txt"
# contact cost per step on the GPU (launch per phase there), both formulations
timeout 90 python3 benchmarks/contact_overhead.py --device cuda:0 --steps 500 --fractions 0.2 \
    --json "$OUT/contact_overhead_cuda.json" 2>&1 | tail -5 | tee "$OUT/contact_overhead_cuda.txt"
# the headline scene on the GPU (default size)
timeout 150 python3 -m warpcrack.cli run examples/scenes/sandwich_delamination.toml --device cuda:0 \
    --out "$OUT/headline_cuda" --no-progress 2>&1 | tail -8 | tee "$OUT/headline_cuda.txt"
echo "gpu_check done: $OUT"
