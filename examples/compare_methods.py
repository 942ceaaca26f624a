"""Explicit + kinematic contact vs explicit + penalty vs implicit Newmark + Lagrange multipliers, side by side.

The method study behind warpcrack chose explicit dynamics with kinematic contact because the usual alternatives
misbehave on a breathing crack: implicit Newmark (trapezoidal rule) with Lagrange-multiplier contact gave
non-physical contact-force oscillations, and penalty contact with an explicit scheme needs a much smaller time step
(and diverges at the kinematic one). This script runs the three methods on three scenes — the bar on a rigid wall
(docs/verification.md rung 14), two bars colliding (rung 13) and the delaminated sandwich cantilever — and reports
for each: completed or not, Δt, wall time, energy-balance error, max penetration and the contact-force oscillation
(rms of the high-frequency part relative to the rms force). Plots: contact force histories and energy balance.

    python examples/compare_methods.py --json out.json
    python examples/compare_methods.py --quick
"""

from __future__ import annotations

import os
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)

import warpcrack as wc  # noqa: E402
from warpcrack import example  # noqa: E402
from warpcrack.implicit import ActiveSetError, ImplicitSimulation  # noqa: E402

METHODS = ("explicit-kinematic", "explicit-penalty", "implicit-lagrange")
SMOOTH_SAMPLES = 9  # moving-average window that separates the high-frequency part of a contact force


def hf_rms(force: np.ndarray) -> float:
    """rms(F − moving average of F) / rms(F): the share of the contact force that chatters step to step."""
    if force.size < SMOOTH_SAMPLES or not np.any(force):
        return float("nan")
    smooth = np.convolve(force, np.ones(SMOOTH_SAMPLES) / SMOOTH_SAMPLES, mode="same")
    return float(np.sqrt(np.mean((force - smooth) ** 2)) / np.sqrt(np.mean(force**2)))


def bar_scene(quick):
    from warpcrack.verification import bar_impact

    nx = 50 if quick else 200
    k_elem = bar_impact.BAR.E * (bar_impact.A_SIDE**2 / 4) / (bar_impact.L / nx)  # axial stiffness of an end element
    return {"name": "bar impact", "t_end": 1.2e-4, "penalty": 100.0 * k_elem,
            "build": lambda method, penalty=0.0: bar_impact.build_model(nx, method=method, penalty=penalty)}


def two_bars_scene(quick):
    import two_bars

    nx = 25 if quick else 100
    k_elem = two_bars.BAR.E * (two_bars.SIDE**2 / 4) / (two_bars.L / nx)

    def build(method, penalty=0.0):
        return two_bars.build_model(nx, method=method, penalty=penalty)

    lam, mu = two_bars.BAR.lame
    c = np.sqrt((lam + 2 * mu) / two_bars.BAR.rho)
    return {"name": "two bars", "t_end": 1.5 * 2 * two_bars.L / c, "penalty": 100.0 * k_elem, "build": build}


def sandwich_scene(quick):
    from warpcrack.scene import build_scene, load_scene

    scene = load_scene(os.path.join(HERE, "scenes", "sandwich_delamination.toml"))
    scene = scene.quick() if quick else scene
    scene.data["contact"]["mu"] = 0.0  # the implicit comparison is frictionless
    t_end = 2.5e-4 if quick else 0.02  # quick: contact from 7 µs on, 18 000 penalty steps
    mat = wc.materials.material("glass_epoxy")
    k_elem = mat.E3 * (0.2 / scene.data["geometry"]["nx"]) * (0.025 / scene.data["geometry"]["ny"]) / 1e-3

    def build(method, penalty=0.0):
        if method == "kinematic":
            return build_scene(scene).model
        scene.data["contact"]["penalty"] = penalty
        try:
            return build_scene(scene, contact="penalty").model
        finally:
            scene.data["contact"].pop("penalty", None)

    return {"name": "delaminated sandwich", "t_end": t_end, "penalty": 100.0 * k_elem, "build": build}


def run_method(scene, method, out_dir, dt_kinematic=None):
    t0 = time.perf_counter()
    rec = {"scene": scene["name"], "method": method, "completed": True, "reason": ""}
    try:
        if method == "explicit-kinematic":
            model = scene["build"]("kinematic")
            sim = wc.Simulation(model, outputs=wc.Outputs(dir=out_dir), checks=wc.Checks(energy_tolerance=None),
                                progress=False)
            result = sim.run(t_end=scene["t_end"])
        elif method == "explicit-penalty":
            model = scene["build"]("penalty", scene["penalty"])
            sim = wc.Simulation(model, outputs=wc.Outputs(dir=out_dir), checks=wc.Checks(energy_tolerance=None),
                                progress=False)
            result = sim.run(t_end=scene["t_end"])
        else:
            model = scene["build"]("kinematic")
            sim = ImplicitSimulation(model, dt=dt_kinematic, output_dir=out_dir, progress=False)
            result = sim.run(t_end=scene["t_end"])
        force = result.contact["normal_force_N"]
        rec.update(dt_s=result.dt, steps=result.steps, energy_balance_error=result.energy_balance_error,
                   max_penetration_m=result.max_penetration, contact_force_hf_rms=hf_rms(force),
                   peak_contact_force_n=float(force.max()), t=result.contact["t_s"].tolist(),
                   force=force.tolist(), energy_t=result.energy["time_s"].tolist(),
                   energy_error=result.energy["balance_error"].tolist())
    except (wc.DivergenceError, ActiveSetError, FloatingPointError) as exc:
        rec.update(completed=False, reason=str(exc)[:300], dt_s=getattr(sim, "dt", float("nan")),
                   energy_balance_error=float("nan"), max_penetration_m=float("nan"),
                   contact_force_hf_rms=float("nan"))
    rec["wall_s"] = time.perf_counter() - t0
    return rec


def plot(records, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    scenes = list(dict.fromkeys(r["scene"] for r in records))
    fig, axes = plt.subplots(2, len(scenes), figsize=(5 * len(scenes), 7), squeeze=False)
    colors = {"explicit-kinematic": "k", "explicit-penalty": "C0", "implicit-lagrange": "C3"}
    for j, s in enumerate(scenes):
        for r in (r for r in records if r["scene"] == s and r["completed"]):
            axes[0, j].plot(np.array(r["t"]) * 1e6, r["force"], color=colors[r["method"]], lw=0.8,
                            label=f"{r['method']} (Δt {r['dt_s']:.2g} s)")
            axes[1, j].semilogy(np.array(r["energy_t"]) * 1e6, np.maximum(r["energy_error"], 1e-16),
                                color=colors[r["method"]], lw=0.8)
        axes[0, j].set_title(s)
        axes[0, j].set_ylabel("Σ normal contact force [N]")
        axes[1, j].set_ylabel("energy-balance error")
        axes[1, j].set_xlabel("time [µs]")
        axes[0, j].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv=None):
    p = example.parser(__doc__, out="runs/compare_methods", device=False)
    args = p.parse_args(argv)
    records = []
    with example.on_device("cpu"):  # the implicit comparison runs on the host (scipy.sparse)
        for make in (bar_scene, two_bars_scene, sandwich_scene):
            scene = make(args.quick)
            dt_kin = None
            for method in METHODS:
                out = os.path.join(args.out, scene["name"].replace(" ", "_"), method)
                rec = run_method(scene, method, out, dt_kin)
                if method == "explicit-kinematic":
                    dt_kin = rec["dt_s"]
                records.append(rec)
    os.makedirs(args.out, exist_ok=True)
    png = os.path.join(args.out, "compare_methods.png")
    plot(records, png)
    print(f"{'scene':22s} {'method':20s} {'done':5s} {'Δt [s]':>10s} {'wall [s]':>9s} {'energy err':>10s} "
          f"{'max pen [m]':>11s} {'force hf rms':>12s}")
    for r in records:
        print(f"{r['scene']:22s} {r['method']:20s} {str(r['completed']):5s} {r['dt_s']:10.3g} {r['wall_s']:9.2f} "
              f"{r['energy_balance_error']:10.2e} {r['max_penetration_m']:11.2e} {r['contact_force_hf_rms']:12.3f}")
        if not r["completed"]:
            print(f"    {r['reason']}")
    print(f"plot: {png}")
    keys = ("scene", "method", "completed", "dt_s", "wall_s", "energy_balance_error", "max_penetration_m",
            "contact_force_hf_rms", "reason", "steps", "peak_contact_force_n")
    example.write_json([{k: r.get(k) for k in keys} for r in records], args.json)
    return records


if __name__ == "__main__":
    main()
