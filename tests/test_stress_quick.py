"""The quick subset of benchmarks/stress.py: stability limits and guards hold (the full set is a benchmark).

The benchmark runs as a subprocess (``--quick --cases ... --json``), each test with the cases it checks."""

import json
import os
import subprocess
import sys

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def stress(tmp_path, *cases):
    """The JSON report of ``benchmarks/stress.py --quick`` for ``cases``."""
    js = tmp_path / "stress.json"
    proc = subprocess.run([sys.executable, os.path.join(ROOT, "benchmarks", "stress.py"), "--quick", "--cases",
                           *cases, "--json", str(js)], capture_output=True, text=True, timeout=600, cwd=ROOT)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-3000:]
    return json.loads(js.read_text())


def test_dt_sweep_limit_and_catch(tmp_path):
    r = stress(tmp_path, "dt_sweep")["dt_sweep"]
    assert r["estimate_over_true"] < 1.0  # the element-wise estimate is conservative
    assert r["largest_stable_factor"] >= 0.95
    assert all(row["stable"] for row in r["rows"] if row["factor"] < 1.0)
    assert all(not row["stable"] for row in r["rows"] if row["factor"] > 1.0)
    assert r["max_steps_to_catch"] <= 100


def test_breathing_contact_quick(tmp_path):
    r = stress(tmp_path, "breathing")["breathing"]
    assert r["energy_balance_error"] < 5e-3
    assert r["max_penetration_over_size"] <= 1e-6 * (1 + 1e-6)
    assert r["nonconverged_steps"] == 0 and r["max_active_pairs"] > 0


def test_extreme_cases_run_clean(tmp_path):
    report = stress(tmp_path, "stiffness_ratio", "thin_elements", "one_element", "fast_impact", "stick_slip")
    assert report["stiffness_ratio"]["energy_balance_error"] < 1e-3
    thin = report["thin_elements"]
    assert abs(thin["aspect_ratio"] - 50) < 1e-6 and abs(thin["f1_error"]) < 0.05
    one = report["one_element"]
    assert one["hourglass_share_of_internal"] > 0.5  # the warning sign of too few elements through a layer
    fast = report["fast_impact"]
    assert np.isclose(fast["plateau_stress_pa"], fast["analytic_stress_pa"], rtol=0.01)
    slip = report["stick_slip"]
    assert slip["push_1.02"]["bottom_slip_m"] > 5 * slip["push_0.98"]["bottom_slip_m"]
