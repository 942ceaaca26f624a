"""Implicit Newmark + Lagrange multipliers: a correct solver on its own, and the comparison the study makes."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest

import warpcrack as wc
from warpcrack.implicit import ActiveSetError, ImplicitSimulation
from warpcrack.verification import bar_impact
from conftest import STEEL, beam_builder

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

AGREEMENT = 1e-3  # implicit vs explicit tip history, same mesh, smooth pulse: max difference / max amplitude


@pytest.mark.parametrize("factor", [1, 10])
def test_contact_free_cantilever_agrees_with_explicit(factor, device):
    """Same mesh, same loads: the Newmark and central-difference tip histories agree to 1e-3 of the amplitude
    (Δt_implicit = 1× and 10× the explicit step); Newmark's energy balance closes to round-off."""
    # the cantilever of examples/cantilever.py, one element across the width (the pulse bends it in x–z only): the
    # same Δt (set by the 5 mm layers) and the same differences as with two (1.2e-5 and 4.8e-4 of the amplitude at
    # 1× and 10×, against 1.2e-5 and 4.5e-4), at 30 % less time
    builder, _ = beam_builder("hex8i", n=(30, 1, 2))
    builder.add_nodal_load("tip", total_force=(0.0, 0.0, -100.0), amplitude=wc.HalfSine(1e-3))
    model = builder.finalize(device)
    ex = wc.Simulation(model, outputs=wc.Outputs(history_sets=["tip"], history_interval=1e-5)).run(t_end=0.01)
    im = ImplicitSimulation(model, dt=factor * ex.dt, history_sets=["tip"], history_interval=1e-5).run(t_end=0.01)
    a = ex.history["tip"]["u"][:, 2]
    b = np.interp(ex.history["tip"]["t"], im.history["tip"]["t"], im.history["tip"]["u"][:, 2])
    assert np.abs(a - b).max() < AGREEMENT * np.abs(a).max()
    assert im.energy_balance_error < 1e-8


def test_damped_balance_and_rigid_wall_constraint(device):
    """With Rayleigh damping the trapezoidal energy identity still closes; against the wall the active set keeps
    every node out of the plane (δ ≤ tolerance) and the contact force only pushes."""
    model = bar_impact.build_model(nx=50, device=device)
    sim = ImplicitSimulation(model, dt=model.stable_dt)
    r = sim.run(t_end=4e-5)  # the first 20 µs of contact
    assert r.contact["active"].max() > 0
    assert r.max_penetration <= sim.tol
    assert r.contact["normal_force_N"].min() >= 0.0
    assert r.energy_balance_error < 1e-8
    assert r.contact_stats["unsettled_steps"] == 0


def test_lagrange_contact_injects_energy_and_is_stopped(device):
    """On the bar impact the trapezoidal rule with Lagrange multipliers lets the contact forces do positive work
    when nodes release (the chatter the study saw): the stored energy passes 10× what was put in and the run is
    stopped with that diagnosis instead of running on to overflow."""
    model = bar_impact.build_model(nx=50, device=device)
    with pytest.raises(wc.DivergenceError, match="energy injected by the Lagrange-multiplier"):
        ImplicitSimulation(model, dt=model.stable_dt).run(t_end=1.2e-4)
    from warpcrack.mesh import Layer, box_mesh

    mesh = box_mesh(0.3, 0.02, [Layer(0.01, 1, "s", wc.Isotropic(**STEEL, name="steel"))], 15, 1)
    b = mesh.to_builder(element="hex8i")
    b.fix("clamp")
    b.add_nodal_load("tip", total_force=(0, 0, -100.0), amplitude=wc.HalfSine(1e-4))
    b.set_rayleigh_damping(alpha=50.0, beta=1e-6)
    damped = ImplicitSimulation(b.finalize(device), dt=2e-6).run(t_end=0.01)
    assert damped.energy["damping_dissipated_J"][-1] > 0
    assert damped.energy_balance_error < 1e-8


def test_unsettled_active_set_is_reported_not_silent(tmp_path, device):
    """With a one-iteration cap the bar's active set cannot settle: the run stops with the step and time, and the
    outputs written so far stay on disk."""
    model = bar_impact.build_model(nx=50, device=device)
    sim = ImplicitSimulation(model, dt=model.stable_dt, max_active_set_iterations=1, output_dir=str(tmp_path))
    with pytest.raises(ActiveSetError, match=r"did not settle in 1 iterations at step \d+, t = "):
        sim.run(t_end=4e-5)
    assert (tmp_path / "history.csv").stat().st_size > 0
    r = ImplicitSimulation(model, dt=model.stable_dt, max_active_set_iterations=1, allow_unsettled=True).run(
        t_end=4e-5)
    assert r.contact_stats["unsettled_steps"] > 0


def test_friction_is_refused(device):
    mesh_model = bar_impact.build_model(nx=10, device=device)
    mesh_model.contacts[0] = type(mesh_model.contacts[0])(**{**mesh_model.contacts[0].__dict__,
                                                             "settings": wc.ContactSettings(mu=0.3)})
    with pytest.raises(ValueError, match="frictionless"):
        ImplicitSimulation(mesh_model)


def test_scene_solver_implicit(tmp_path, device):
    from warpcrack.runner import run_scene
    from warpcrack.scene import load_scene

    scene = load_scene(os.path.join(ROOT, "examples", "scenes", "sandwich_delamination.toml")).quick()
    scene.data["time"]["solver"] = "implicit"
    scene.data["time"]["end"] = 1e-3
    scene.data["contact"]["mu"] = 0.0
    summary = run_scene(scene, str(tmp_path / "imp"), device=device)
    assert summary["solver"] == "implicit" and summary["steps"] > 0
    for f in summary["files"]:
        assert (tmp_path / "imp" / f).is_file()


def test_compare_methods_quick_shows_the_claim(tmp_path):
    """Kinematic contact: the full stable Δt and a smooth contact force; penalty: a much smaller Δt; implicit
    Lagrange: a contact force that chatters step to step."""
    js = tmp_path / "cmp.json"
    proc = subprocess.run([sys.executable, os.path.join(ROOT, "examples", "compare_methods.py"), "--quick", "--out",
                           str(tmp_path / "cmp"), "--json", str(js)], capture_output=True, text=True, timeout=900,
                          cwd=ROOT)
    assert proc.returncode == 0, proc.stderr[-3000:]
    records = json.loads(js.read_text())
    keys = {"scene", "method", "completed", "dt_s", "wall_s", "energy_balance_error", "max_penetration_m",
            "contact_force_hf_rms"}
    assert all(keys <= set(r) for r in records) and len(records) == 9
    by = {(r["scene"], r["method"]): r for r in records}
    for scene in ("bar impact", "two bars"):
        kin, pen, imp = (by[(scene, m)] for m in ("explicit-kinematic", "explicit-penalty", "implicit-lagrange"))
        assert kin["completed"] and kin["contact_force_hf_rms"] < 0.2
        assert not imp["completed"] or imp["contact_force_hf_rms"] > 2 * kin["contact_force_hf_rms"]
        assert pen["dt_s"] < 0.5 * kin["dt_s"]
    assert not by[("bar impact", "implicit-lagrange")]["completed"]
