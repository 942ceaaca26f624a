"""Smoke test of benchmarks/throughput.py: it runs, writes the records it promises, and its baseline uses the
stiffness of warpcrack.modal. Nothing about speed is asserted."""

import importlib.util
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import scipy.sparse.linalg as spla

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "benchmarks" / "throughput.py"
RECORD_KEYS = ("element", "elements", "steps", "seconds", "element_updates_per_s",
               "baseline_element_updates_per_s", "ratio_to_baseline", "device")
NUMBER_KEYS = ("elements", "steps", "seconds", "element_updates_per_s", "baseline_element_updates_per_s",
               "ratio_to_baseline")
RATIO_RTOL = 1e-6  # the ratio is computed from the two rates, so only rounding separates them
STIFFNESS_RTOL = 1e-6  # float32 K_ff against float64 assembly cast to float32: summation order only


def _load_benchmark():
    spec = importlib.util.spec_from_file_location("throughput_benchmark", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_throughput_quick_writes_records(tmp_path):
    out = tmp_path / "throughput.json"
    proc = subprocess.run([sys.executable, str(SCRIPT), "--quick", "--elements", "hex8r", "--json", str(out)],
                          cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-4000:]
    data = json.loads(out.read_text())
    records = data["records"]
    assert records, "no records written"
    for rec in records:
        missing = [k for k in RECORD_KEYS if k not in rec]
        assert not missing, f"record {rec.get('mesh')} lacks {missing}"
        assert rec["element"] == "hex8r"
        assert rec["device"] == "cpu"  # the benchmark's default device
        for key in NUMBER_KEYS:
            value = rec[key]
            assert isinstance(value, (int, float)) and math.isfinite(value) and value > 0, (key, value)
        ratio = rec["element_updates_per_s"] / rec["baseline_element_updates_per_s"]
        assert math.isclose(rec["ratio_to_baseline"], ratio, rel_tol=RATIO_RTOL)
    assert {r["mesh"] for r in records} >= {"60x4x2"}  # the cantilever mesh is always timed
    machine = data["machine"]
    for key in ("cpu", "cores", "warp", "numpy", "scipy"):
        assert machine.get(key), key
    assert "60x4x2" in proc.stdout and "overhead" in proc.stdout


def test_baseline_stiffness_is_warpcrack_modal(device):
    """The baseline's chunked K_ff equals assemble_stiffness(model)[free][:, free], chunk boundaries included."""
    from warpcrack.modal import assemble_stiffness, free_dofs

    bench = _load_benchmark()
    for kind in ("hex8r", "tet4"):
        model = bench.build_model(kind, 0.04, 0.01, 0.01, (4, 2, 1), device)
        free = free_dofs(model)
        expected = assemble_stiffness(model)[free][:, free].astype(np.float32)
        got = bench.assemble_free_stiffness(model, chunk=3)
        assert got.dtype == np.float32 and got.shape == expected.shape
        assert spla.norm(got - expected) <= STIFFNESS_RTOL * spla.norm(expected), kind
