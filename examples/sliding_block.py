"""Block sliding on a rigid plane with Coulomb friction (docs/verification.md rung 15).

A soft cube (side 10 mm) rests on the plane z = 0 under gravity and starts with v₀ along x. Analytic: it stops
after d = v₀²/(2μg) at t = v₀/(μg). With ``--push P`` instead (no initial velocity) a tangential force P is applied
on the top face: for P ≤ μ m g the block does not slide at all.

    python examples/sliding_block.py --json out.json
    python examples/sliding_block.py --push-ratio 0.5
"""

from __future__ import annotations

import numpy as np

import warpcrack as wc
from warpcrack import example
from warpcrack.mesh import Layer, box_mesh

SIDE, G = 0.01, 9.81
SOFT = wc.Isotropic(1e7, 0.3, 1000.0, name="soft")


PUSH_START, PUSH_RAMP = 5e-3, 5e-3  # the push ramps up once the block has settled under its weight
SETTLE_DAMPING = 2000.0  # α [1/s] that settles the drop onto the plane in the push case


def build_model(mu=0.3, v0=0.5, push=0.0, n=2, element="hex8r", device="cpu"):
    mesh = box_mesh(SIDE, SIDE, [Layer(SIDE, n, "block", SOFT)], n, n)
    builder = mesh.to_builder(element=element)
    builder.set_gravity((0.0, 0.0, -G))
    if v0:
        builder.set_initial_velocity((v0, 0.0, 0.0))
    if push:
        builder.add_nodal_load("zmax", total_force=(push, 0.0, 0.0),
                               amplitude=wc.SmoothStep(PUSH_START, PUSH_START + PUSH_RAMP))
        builder.set_rayleigh_damping(alpha=SETTLE_DAMPING)
    builder.add_rigid_plane("zmin", point=(0.0, 0.0, 0.0), normal=(0.0, 0.0, 1.0), name="floor", mu=mu)
    return builder.finalize(device)


def run(mu=0.3, v0=0.5, push_ratio=0.0, t_end=None, device="cpu", out_dir=None):
    mass = SOFT.rho * SIDE**3
    push = push_ratio * mu * mass * G
    model = build_model(mu, v0 if not push_ratio else 0.0, push, device=device)
    t_stop = v0 / (mu * G)
    t_end = t_end or (1.25 * t_stop if not push_ratio else 0.05)
    sim = wc.Simulation(model, outputs=wc.Outputs(history_sets=["zmin", "zmax"], history_interval=1e-4, dir=out_dir))
    result = sim.run(t_end=t_end)
    h = result.history["zmin"]
    t, ux, vx = h["t"], h["u"][:, 0], h["v"][:, 0]
    out = {"mu": mu, "dt_s": result.dt, "steps": result.steps, "wall_s": result.wall_s,
           "energy_balance_error": result.energy_balance_error, "max_penetration_m": result.max_penetration}
    if push_ratio:
        pushed = t >= PUSH_START
        slip = ux[pushed] - ux[pushed][0]
        out.update(push_n=push, push_ratio=push_ratio, bottom_slip_m=float(np.abs(slip).max()),
                   top_displacement_m=float(np.abs(result.history["zmax"]["u"][pushed, 0]).max()),
                   final_bottom_velocity_mps=float(vx[-1]))
    else:
        moving = np.flatnonzero(vx > 1e-3 * v0)
        stop = moving[-1] + 1 if moving.size and moving[-1] + 1 < t.size else t.size - 1
        out.update(stop_distance_m=float(ux[stop]), analytic_stop_distance_m=v0**2 / (2 * mu * G),
                   stop_time_s=float(t[stop]), analytic_stop_time_s=t_stop,
                   friction_dissipated_J=float(result.energy["friction_dissipated_J"][-1]),
                   initial_kinetic_J=0.5 * mass * v0**2)
    return out


def main(argv=None):
    p = example.parser(__doc__, quick_help="(the default run is already short)")
    p.add_argument("--mu", type=float, default=0.3)
    p.add_argument("--v0", type=float, default=0.5, help="initial speed [m/s]")
    p.add_argument("--push-ratio", type=float, default=0.0, help="P / (μ m g) of a tangential push instead of v0")
    args = p.parse_args(argv)
    with example.on_device(args.device):
        numbers = run(args.mu, args.v0, args.push_ratio, device=args.device, out_dir=args.out)
    example.print_numbers(numbers, width=26)
    example.write_json(numbers, args.json)
    return numbers


if __name__ == "__main__":
    main()
