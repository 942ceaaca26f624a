"""Stress tests of numerical stability (the reliability issue); ``--quick`` is the subset the test suite runs.

Cases:
  dt_sweep        Δt from 0.5 to 1.2 × the true critical step (λ_max of the assembled system): largest stable
                  factor and how many steps the guard needs to stop an unstable run.
  breathing       the delaminated sandwich beam, undamped, with contact: energy-balance error and max residual
                  penetration relative to the crack-face element size over a long run (1e6 steps by default).
  stiffness_ratio a two-layer beam with a 1000:1 modulus ratio between the layers.
  thin_elements   hex8i elements with aspect ratio 1:50 in a cantilever: frequency against Euler–Bernoulli.
  one_element     hex8r with one element through a bending beam: the hourglass share of the internal energy.
  fast_impact     the bar on a rigid wall at 100× the verification speed (10 km/s).
  stick_slip      a block pushed at 0.98 and 1.02 × μ m g: it sticks, then it slides.

    python benchmarks/stress.py --json stress.json            # the full set (about 10 minutes on this CPU)
    python benchmarks/stress.py --quick                       # seconds
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

import numpy as np
import warp as wp

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(ROOT, "examples"))

import warpcrack as wc  # noqa: E402
from warpcrack import faces  # noqa: E402
from warpcrack.materials import MATERIALS  # noqa: E402
from warpcrack.mesh import Layer, box_mesh  # noqa: E402
from warpcrack.modal import bending_modes, critical_time_step, modal_analysis  # noqa: E402


def dt_sweep(quick):
    builder, mesh = _beam("hex8i", (8, 1, 2), (0.08, 0.01, 0.01))
    builder.set_initial_velocity(np.random.default_rng(2).normal(size=(mesh.points.shape[0], 3)))
    model = builder.finalize("cpu")
    dt_true = critical_time_step(model)
    steps = 5_000 if quick else 100_000
    rows = []
    for factor in (0.5, 0.8, 0.9, 0.95, 0.99, 1.01, 1.05, 1.1, 1.2):
        sim = wc.Simulation(model, dt=factor * dt_true, outputs=wc.Outputs(energy_interval=dt_true * 1000),
                            force_dt=True)
        try:
            r = sim.run(steps=steps)
            rows.append({"factor": factor, "stable": True, "energy_balance_error": r.energy_balance_error})
        except wc.DivergenceError as exc:
            rows.append({"factor": factor, "stable": False, "caught_at_step": sim.step_count,
                         "message": str(exc)[:160]})
    stable = [r["factor"] for r in rows if r["stable"]]
    caught = [r["caught_at_step"] for r in rows if not r["stable"]]
    return {"true_critical_dt_s": dt_true, "estimate_dt_s": model.stable_dt,
            "estimate_over_true": model.stable_dt / dt_true, "steps": steps, "rows": rows,
            "largest_stable_factor": max(stable), "max_steps_to_catch": max(caught) if caught else None}


def _beam(kind, n, size, layers=None):
    steel = MATERIALS["steel"]
    layers = layers or [Layer(size[2], n[2], "beam", steel)]
    mesh = box_mesh(size[0], size[1], layers, n[0], n[1], element_shape="tetra" if kind == "tet4" else "hexahedron")
    b = mesh.to_builder(element=kind)
    b.fix("clamp")
    return b, mesh


def breathing(quick):
    from warpcrack.scene import build_scene, load_scene

    scene = load_scene(os.path.join(ROOT, "examples", "scenes", "sandwich_delamination.toml")).quick()
    scene.data["geometry"]["nx"] = 40
    scene.data["geometry"]["ny"] = 1
    built = build_scene(scene)
    model = built.model
    steps = 20_000 if quick else 1_000_000
    sim = wc.Simulation(model, outputs=wc.Outputs(energy_interval=model.stable_dt * 0.9 * max(steps // 500, 1)),
                        progress=False)
    t0 = time.perf_counter()
    r = sim.run(steps=steps)
    size = float(np.min(faces.sizes(model.coords[built.crack.plus_faces])))
    return {"steps": steps, "simulated_s": r.time, "wall_s": time.perf_counter() - t0,
            "energy_balance_error": r.energy_balance_error, "max_penetration_m": r.max_penetration,
            "face_size_m": size, "max_penetration_over_size": r.max_penetration / size,
            "contact_dissipated_J": float(r.energy["contact_dissipated_J"][-1]),
            "friction_dissipated_J": float(r.energy["friction_dissipated_J"][-1]),
            "nonconverged_steps": r.contact_stats["nonconverged"], "max_active_pairs": int(r.contact["active"].max())
            if r.contact else 0}


def stiffness_ratio(quick):
    hard = MATERIALS["steel"]
    soft = wc.Isotropic(hard.E / 1000, 0.3, hard.rho, name="soft")
    b, _ = _beam("hex8i", (30, 1, 3), (0.3, 0.02, 0.012),
                 [Layer(0.004, 1, "bottom", hard), Layer(0.004, 1, "core", soft), Layer(0.004, 1, "top", hard)])
    b.add_nodal_load("tip", total_force=(0, 0, -50.0), amplitude=wc.HalfSine(1e-4))
    model = b.finalize("cpu")
    r = wc.Simulation(model, outputs=wc.Outputs(energy_interval=1e-5)).run(t_end=2e-3 if quick else 2e-2)
    return {"steps": r.steps, "energy_balance_error": r.energy_balance_error, "dt_s": r.dt,
            "critical": model.describe_element(model.critical_element)}


def thin_elements(quick):
    import cantilever

    n = (6, 1, 1) if quick else (12, 1, 2)  # 0.3 m / 6 = 50 mm long, 1 mm ... aspect 1:50 through h/1 = 10 mm: 5:1
    L, h = 0.3, 0.3 / n[0] / 50 * n[2]  # element length / thickness = 50
    mesh = box_mesh(L, 0.02, [Layer(h, n[2], "beam", MATERIALS["steel"])], n[0], n[1])
    b = mesh.to_builder(element="hex8i")
    b.fix("clamp")
    b.add_nodal_load("tip", total_force=(0, 0, -0.01), amplitude=wc.HalfSine(1e-3))
    model = b.finalize("cpu")
    f1 = float(bending_modes(modal_analysis(model, modes=4))[0])
    eb = cantilever.euler_bernoulli_hz(0, L=L, b=0.02, h=h)
    r = wc.Simulation(model, outputs=wc.Outputs(energy_interval=1e-4)).run(steps=5_000 if quick else 100_000)
    return {"aspect_ratio": (L / n[0]) / (h / n[2]), "f1_modal_hz": f1, "f1_euler_bernoulli_hz": eb,
            "f1_error": f1 / eb - 1, "energy_balance_error": r.energy_balance_error, "steps": r.steps}


def one_element(quick):
    b, _ = _beam("hex8r", (30, 1, 1), (0.3, 0.02, 0.01))
    b.add_nodal_load("tip", total_force=(0, 0, -50.0), amplitude=wc.HalfSine(2e-4))
    model = b.finalize("cpu")
    f1 = float(bending_modes(modal_analysis(model, modes=4))[0])
    r = wc.Simulation(model, outputs=wc.Outputs(energy_interval=1e-5)).run(t_end=2e-3 if quick else 2e-2)
    e = r.energy
    stored = e["internal_J"] + e["hourglass_J"]
    share = float(np.max(e["hourglass_J"]) / np.max(stored))
    return {"hourglass_share_of_internal": share, "f1_modal_hz": f1, "f1_euler_bernoulli_hz": 92.835,
            "energy_balance_error": r.energy_balance_error}


def fast_impact(quick):
    from warpcrack.verification import bar_impact

    v0 = 100 * bar_impact.V0
    model = bar_impact.build_model(nx=50 if quick else 200, v0=v0)
    sim = wc.Simulation(model, checks=wc.Checks(energy_tolerance=None))
    r = sim.run(t_end=bar_impact.GAP / v0 + 1.2 * 2 * bar_impact.L / bar_impact.p_wave_speed())
    force = r.contact["normal_force_N"]
    return {"v0_mps": v0, "completed": True, "max_penetration_m": r.max_penetration,
            "energy_balance_error": r.energy_balance_error,
            "plateau_stress_pa": float(np.median(force[force > 0]) / bar_impact.A_SIDE**2),
            "analytic_stress_pa": bar_impact.BAR.rho * bar_impact.p_wave_speed() * v0}


def stick_slip(quick):
    import sliding_block

    out = {}
    for ratio in (0.98, 1.02):
        r = sliding_block.run(mu=0.3, push_ratio=ratio, t_end=0.02 if quick else 0.05)
        out[f"push_{ratio}"] = {"bottom_slip_m": r["bottom_slip_m"], "top_displacement_m": r["top_displacement_m"],
                                "energy_balance_error": r["energy_balance_error"]}
    return out


CASES = {"dt_sweep": dt_sweep, "breathing": breathing, "stiffness_ratio": stiffness_ratio,
         "thin_elements": thin_elements, "one_element": one_element, "fast_impact": fast_impact,
         "stick_slip": stick_slip}


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--quick", action="store_true")
    p.add_argument("--cases", nargs="*", default=list(CASES), choices=list(CASES))
    p.add_argument("--json", default=None)
    args = p.parse_args(argv)
    wp.config.log_level = 30
    report = {}
    for name in args.cases:
        t0 = time.perf_counter()
        report[name] = CASES[name](args.quick)
        report[name]["case_wall_s"] = time.perf_counter() - t0
        print(f"{name}: " + json.dumps({k: v for k, v in report[name].items() if k != "rows"}, default=float))
    if "dt_sweep" in report:
        for row in report["dt_sweep"]["rows"]:
            print(f"  Δt = {row['factor']:.2f} × critical: " + ("stable" if row["stable"] else
                                                                  f"caught at step {row['caught_at_step']}"))
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(report, fh, indent=2, default=float)
    return report


if __name__ == "__main__":
    main()
