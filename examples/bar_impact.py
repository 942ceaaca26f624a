"""Elastic bar striking a rigid wall (docs/verification.md rung 14), kinematic contact against a rigid plane.

L = 0.2 m, square section 0.02 m, E = 200 GPa, ν = 0.3, ρ = 8000 kg/m³, lateral displacements constrained (so the
wave speed is c_p = √(E(1−ν)/(ρ(1+ν)(1−2ν))) = 5801 m/s), initial gap 2 mm, v₀ = 100 m/s toward the wall.
Analytic: contact starts at gap/v₀ = 20 µs, lasts 2L/c_p = 68.95 µs, contact stress ρ c_p v₀ = 4.64 GPa.

    python examples/bar_impact.py            # plot in runs/bar_impact/contact_force.png
    python examples/bar_impact.py --quick --json out.json
"""

from __future__ import annotations

import os

import numpy as np

import warpcrack as wc
from warpcrack import example
from warpcrack.verification.bar_impact import A_SIDE, V0, analytic, build_model


def contact_window(t, force, penetration=None, approach_speed=None):
    """Onset and duration [s] of the first contact and its plateau force (median while in contact) [N].

    The first step that carries force found the faces interpenetrating by δ at its end, t + Δt; with the approach
    speed known, contact began at t + Δt − δ/v. Without it the onset is taken as that step's time.
    """
    on = np.flatnonzero(force > 0.0)
    if on.size == 0:
        return float("nan"), float("nan"), 0.0
    first = on[0]
    off = np.flatnonzero(force[first:] <= 0.0)
    last = first + (off[0] if off.size else force.size - first)
    dt = t[1] - t[0]
    onset = t[first]
    if penetration is not None and approach_speed:
        onset = t[first] + dt - penetration[first] / approach_speed
    end = t[last - 1] + dt
    return float(onset), float(end - onset), float(np.median(force[first:last]))


def run(nx=100, element="hex8r", device="cpu", out_dir=None, t_end=1.2e-4, method="kinematic", penalty=0.0,
        dt=None, force_dt=False):
    model = build_model(nx, element, device, method, penalty)
    sim = wc.Simulation(model, dt=dt, outputs=wc.Outputs(dir=out_dir, history_sets=["xmax"]),
                        checks=wc.Checks(energy_tolerance=None), force_dt=force_dt)
    result = sim.run(t_end=t_end)
    c = result.contact
    t, force = c["t_s"], c["normal_force_N"]
    onset, duration, plateau = contact_window(t, force, c["predicted_penetration_m"], V0)
    out = {
        "contact_onset_s": onset,
        "contact_duration_s": duration,
        **analytic(),
        "peak_contact_stress_pa": float(force.max() / A_SIDE**2),
        "plateau_contact_stress_pa": plateau / A_SIDE**2,
        "max_penetration_m": result.max_penetration,
        "dt_s": result.dt,
        "stable_dt_s": model.stable_dt,
        "steps": result.steps,
        "wall_s": result.wall_s,
        "energy_balance_error": result.energy_balance_error,
        "method": method,
        "elements": model.element_count,
    }
    return out, (t, force)


def plot(path, t, force, numbers):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4))
    ax.plot(t * 1e6, force / A_SIDE**2 / 1e9, "k-", lw=1, label="warpcrack (kinematic contact)")
    on, dur = numbers["analytic_onset_s"], numbers["analytic_duration_s"]
    ax.axvline(on * 1e6, color="C3", ls="--", label="analytic onset / end")
    ax.axvline((on + dur) * 1e6, color="C3", ls="--")
    ax.axhline(numbers["analytic_contact_stress_pa"] / 1e9, color="C0", ls=":", label="ρ c_p v₀")
    ax.set_xlabel("time [µs]")
    ax.set_ylabel("contact stress [GPa]")
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv=None):
    p = example.parser(__doc__, out="runs/bar_impact")
    p.add_argument("--nx", type=int, default=None, help="elements along the bar (default 200, quick 50)")
    p.add_argument("--element", default="hex8r", choices=sorted(wc.ELEMENT_TYPES))
    args = p.parse_args(argv)
    nx = args.nx or (50 if args.quick else 200)
    with example.on_device(args.device):
        numbers, (t, force) = run(nx, args.element, args.device, args.out)
    os.makedirs(args.out, exist_ok=True)
    png = os.path.join(args.out, "contact_force.png")
    plot(png, t, force, numbers)
    numbers["plot_png"] = png
    example.print_numbers(numbers, ("contact_onset_s", "analytic_onset_s", "contact_duration_s", "analytic_duration_s",
                                    "plateau_contact_stress_pa", "analytic_contact_stress_pa",
                                    "peak_contact_stress_pa", "max_penetration_m", "dt_s"), width=28)
    example.write_json(numbers, args.json)
    return numbers


if __name__ == "__main__":
    main()
