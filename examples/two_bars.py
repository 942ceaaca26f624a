"""Two identical elastic bars colliding end to end (docs/verification.md rung 13), kinematic contact on a crack.

Each bar L = 0.1 m, section 0.01 × 0.01 m, E = 200 GPa, ν = 0.3, ρ = 8000 kg/m³, laterally constrained (so the
wave speed is c_p). The pair is one mesh split by a crack through the whole section at x = L; the bars move toward
each other at ±v/2. Analytic: interface stress ρ c_p v/2, contact duration 2L/c_p, and the bars exchange
velocities (up to the inelastic loss at the contact nodes, which shrinks with mesh refinement).

    python examples/two_bars.py --json out.json
"""

from __future__ import annotations

import numpy as np

import warpcrack as wc
from warpcrack import example
from warpcrack.mesh import Layer, box_mesh

L, SIDE, V_REL = 0.1, 0.01, 10.0
BAR = wc.Isotropic(2e11, 0.3, 8000.0, name="steel")


def build_model(nx=50, element="hex8r", device="cpu", weighting="balanced", method="kinematic", penalty=0.0):
    mesh = box_mesh(2 * L, SIDE, [Layer(SIDE, 1, "bars", BAR)], 2 * nx, 1)
    mesh, crack = wc.split_crack(mesh, wc.PlaneRegion.box(axis="x", value=L), name="joint", allow_separation=True)
    builder = mesh.to_builder(element=element)
    builder.fix(np.arange(mesh.points.shape[0]), dofs="yz")
    centroid_x = mesh.points[mesh.cells].mean(axis=1)[:, 0]
    left = np.unique(mesh.cells[centroid_x < L])
    right = np.unique(mesh.cells[centroid_x > L])
    builder.add_node_set("left", left)
    builder.add_node_set("right", right)
    builder.set_initial_velocity((0.5 * V_REL, 0.0, 0.0), nodes="left")
    builder.set_initial_velocity((-0.5 * V_REL, 0.0, 0.0), nodes="right")
    builder.add_crack_contact(crack, weighting=weighting, method=method, penalty=penalty)
    return builder.finalize(device)


def run(nx=50, element="hex8r", device="cpu", out_dir=None, weighting="balanced"):
    model = build_model(nx, element, device, weighting)
    lam, mu = BAR.lame
    c = np.sqrt((lam + 2 * mu) / BAR.rho)
    duration = 2 * L / c
    sim = wc.Simulation(model, outputs=wc.Outputs(history_sets=["left", "right"], dir=out_dir))
    result = sim.run(t_end=1.5 * duration)
    ct = result.contact
    t, force = ct["t_s"], ct["normal_force_N"]
    on = np.flatnonzero(force > 0)
    last = on[0] + np.flatnonzero(force[on[0]:] <= 0)[0] if (force[on[0]:] <= 0).any() else force.size
    dt = result.dt
    contact_duration = t[last - 1] + dt - t[on[0]]
    v_left = result.history["left"]["v"][-1, 0]
    v_right = result.history["right"]["v"][-1, 0]
    e = result.energy
    return {
        "interface_stress_pa": float(np.median(force[on[0]:last]) / SIDE**2),
        "analytic_interface_stress_pa": BAR.rho * c * V_REL / 2,
        "contact_duration_s": float(contact_duration),
        "analytic_duration_s": duration,
        "final_velocity_left_mps": float(v_left),
        "final_velocity_right_mps": float(v_right),
        "initial_velocity_left_mps": 0.5 * V_REL,
        "contact_dissipated_fraction": float(e["contact_dissipated_J"][-1] / e["kinetic_J"][0]),
        "energy_balance_error": result.energy_balance_error,
        "max_penetration_m": result.max_penetration,
        "dt_s": dt,
        "stable_dt_s": model.stable_dt,
        "steps": result.steps,
        "wall_s": result.wall_s,
    }


def main(argv=None):
    p = example.parser(__doc__)
    p.add_argument("--nx", type=int, default=None, help="elements per bar (default 100, quick 25)")
    p.add_argument("--element", default="hex8r", choices=sorted(wc.ELEMENT_TYPES))
    p.add_argument("--weighting", default="balanced", choices=["balanced", "master_slave"])
    args = p.parse_args(argv)
    nx = args.nx or (25 if args.quick else 100)
    with example.on_device(args.device):
        numbers = run(nx, args.element, args.device, args.out, args.weighting)
    example.print_numbers(numbers, width=30)
    example.write_json(numbers, args.json)
    return numbers


if __name__ == "__main__":
    main()
