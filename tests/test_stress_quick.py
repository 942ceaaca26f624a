"""The quick subset of benchmarks/stress.py: stability limits and guards hold (the full set is a benchmark)."""

import os
import sys

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(ROOT, "benchmarks"))

import stress  # noqa: E402


def test_dt_sweep_limit_and_catch():
    r = stress.dt_sweep(quick=True)
    assert r["estimate_over_true"] < 1.0  # the element-wise estimate is conservative
    assert r["largest_stable_factor"] >= 0.95
    assert all(row["stable"] for row in r["rows"] if row["factor"] < 1.0)
    assert all(not row["stable"] for row in r["rows"] if row["factor"] > 1.0)
    assert r["max_steps_to_catch"] <= 100


def test_breathing_contact_quick():
    r = stress.breathing(quick=True)
    assert r["energy_balance_error"] < 5e-3
    assert r["max_penetration_over_size"] <= 1e-6 * (1 + 1e-6)
    assert r["nonconverged_steps"] == 0 and r["max_active_pairs"] > 0


def test_extreme_cases_run_clean():
    assert stress.stiffness_ratio(quick=True)["energy_balance_error"] < 1e-3
    thin = stress.thin_elements(quick=True)
    assert abs(thin["aspect_ratio"] - 50) < 1e-6 and abs(thin["f1_error"]) < 0.05
    one = stress.one_element(quick=True)
    assert one["hourglass_share_of_internal"] > 0.5  # the warning sign of too few elements through a layer
    fast = stress.fast_impact(quick=True)
    assert np.isclose(fast["plateau_stress_pa"], fast["analytic_stress_pa"], rtol=0.01)
    slip = stress.stick_slip(quick=True)
    assert slip["push_1.02"]["bottom_slip_m"] > 5 * slip["push_0.98"]["bottom_slip_m"]
