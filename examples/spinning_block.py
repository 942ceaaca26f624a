"""A free steel cube spun about its axis through many revolutions: rigid motion under each kinematics (VERIFICATION
rung 24, PHYSICS §1.15).

The cube (side 20 mm, 2×2×2 hex8i) starts with the rigid velocity field v = ω × (X − X_c), its edge speed 5e-4 of
the wave speed. Started unstressed, it breathes about the centrifugal stretch of its spin, whose strain energy is of
order (v/c_d)² of its kinetic energy: at most 2.6e-7 here (9.2e-7 at twice the speed, four times as much). A
corotational element strains only by what it deforms: the strain energy stays at that level and the angular momentum
Σ m x × v (conserved exactly by central differences when every element force has zero moment) stays put. A small
(geometrically linear) element sees the rotation as the infinitesimal mode u = t ω × X: the nodes fly off on their
tangents, the cube swells and stops turning, and its strain, measured in its own deformed frame, grows as (ωt)²/2.

u grows to the cube's size, and float32 rounds it at ~6e-8 of that every step; the corotational force reads u with
its compensation (u + u_comp in float64, PHYSICS §1.9, §1.15), so the element sees its positions without that
round-off and the run needs no damping (evaluated from the rounded u, the vibration it fed the cube grew to 3.4e-4 of
the kinetic energy over ten revolutions). ``--damping-ratio`` adds stiffness-proportional damping (ξ at the highest
element frequency; in the corotated frame it cannot touch the rigid rotation): it lets the breathing decay to the
static stretch.

The strain energy is measured two ways: ``solver`` is the run's own energy record (½ u·f_int for small, ½ d̄ᵀ K d̄
for corotational); ``objective`` is ½ d̄ᵀ K d̄ of the nodal positions, with the best-fit rotation of each element
computed here in float64, for either kinematics.

    python examples/spinning_block.py --json out.json
    python examples/spinning_block.py --kinematics small --revolutions 2
    python examples/spinning_block.py --kinematics finite --element hex8r
"""

from __future__ import annotations

import numpy as np

import warpcrack as wc
from warpcrack import example
from warpcrack.elements import ElementError
from warpcrack.elements.corotational import fit_vectors
from warpcrack.mesh import Layer, box_mesh

SIDE = 0.02  # [m]
STEEL = wc.Isotropic(E=210e9, nu=0.3, rho=7850.0, name="steel")
EDGE_SPEED_OVER_WAVE_SPEED = 5.0e-4  # ω (SIDE/√2) / c_d: centrifugal strain energy ≲ 3e-7 of the kinetic energy
SAMPLES_PER_REVOLUTION = 8
DAMPING_RATIO = 0.0  # ξ of Rayleigh β at the highest element frequency (none: the test is of the undamped motion)


def cube_mesh(n=2, element_shape="hexahedron"):
    """The n×n×n steel cube of side ``SIDE`` centred at the origin (``element_shape`` "tetra": gmsh's tetrahedra)."""
    mesh = box_mesh(SIDE, SIDE, [Layer(SIDE, n, "block", STEEL)], n, n, element_shape=element_shape)
    mesh.points -= mesh.points.mean(axis=0)
    return mesh


def build_model(kinematics="corotational", element="hex8i", n=2, damping_ratio=DAMPING_RATIO, device="cpu",
                mesh=None, edge_speed=EDGE_SPEED_OVER_WAVE_SPEED):
    """The cube (``mesh``, centred at the origin; default ``cube_mesh(n)``) with v_0 = ω × X about z, ω from
    ``edge_speed`` (ω (SIDE/√2) / c_d), and Rayleigh β giving ``damping_ratio`` at the highest element frequency;
    returns (model, ω [rad/s])."""
    mesh = cube_mesh(n) if mesh is None else mesh
    c_d = np.sqrt(STEEL.E * (1 - STEEL.nu) / (STEEL.rho * (1 + STEEL.nu) * (1 - 2 * STEEL.nu)))
    omega = edge_speed * c_d / (SIDE / np.sqrt(2.0))
    omega_max = 2.0 / mesh.to_builder(element=element).finalize(device).element_dt_undamped.min()
    builder = mesh.to_builder(element=element, kinematics=kinematics)
    builder.set_initial_velocity(np.cross([0.0, 0.0, omega], mesh.points))
    builder.set_rayleigh_damping(beta=2.0 * damping_ratio / omega_max)
    return builder.finalize(device), omega


def objective_strain_energy(model, u) -> float:
    """Σ_e ½ d̄ᵀ K_e d̄ [J] with d̄ = Rᵀ(x − x_c) − (X − X_c) and R the polar rotation of the element's least-squares
    deformation gradient (PHYSICS §1.15), in float64 from the displacements u (node_count, 3)."""
    total = 0.0
    for b in model.blocks:
        X = model.coords[b.connectivity]
        x = X + u[b.connectivity]
        Xc, Y = fit_vectors(X)
        xc = x - x.mean(axis=1, keepdims=True)
        W, _, Vt = np.linalg.svd(np.einsum("nIi,nIj->nij", xc, Y))
        R = W @ Vt
        d = (np.einsum("nji,nIj->nIi", R, xc) - Xc).reshape(len(X), -1)
        K = b.shape_K[b.elem_shape]
        total += 0.5 * float(np.einsum("ni,nij,nj->", d, K, d))
    return total


def displacement(state) -> np.ndarray:
    """u [m], (node_count, 3) float64: the float32 u with its compensation (the part of the increments u has not
    taken up, PHYSICS §1.9), the displacement the corotational force is evaluated from."""
    return state.u.numpy().astype(np.float64) + state.u_comp.numpy().astype(np.float64)


def angular_momentum(model, state) -> np.ndarray:
    """Σ m x_{n+1} × v_{n+½} [kg m²/s], the form central differences conserve (PHYSICS §1.15), in float64."""
    x = model.coords + displacement(state)
    v = state.v_half.numpy().astype(np.float64)
    return np.sum(model.mass_host[:, None] * np.cross(x, v), axis=0)


def spin(model, omega, revolutions=10, dt_factor=0.9) -> dict:
    """Run ``model`` (spinning at ω [rad/s]) through ``revolutions`` at Δt = ``dt_factor`` × the stable step,
    sampled ``SAMPLES_PER_REVOLUTION`` times a revolution (the run's own energy record four times as often): the
    largest strain/kinetic energy ratio both ways, the angular momentum drift, the total energy's change, the size
    change and the largest rotation a small run saw."""
    period = 2 * np.pi / omega
    dt = dt_factor * model.stable_dt
    steps = int(np.ceil(period / SAMPLES_PER_REVOLUTION / dt))
    sim = wc.Simulation(model, dt, outputs=wc.Outputs(energy_interval=steps * dt / 4),
                        checks=wc.Checks(energy_tolerance=None))
    L0 = angular_momentum(model, sim.state)
    kinetic0 = 0.5 * float(np.sum(model.mass_host[:, None] * model.initial_velocity**2))
    ratios, drifts, solver_ratios, totals, wall = [], [], [], [], 0.0
    for _ in range(revolutions * SAMPLES_PER_REVOLUTION):
        result = sim.run(steps=steps)
        wall += result.wall_s
        u = displacement(sim.state)
        ratios.append(objective_strain_energy(model, u) / kinetic0)
        drifts.append(float(np.linalg.norm(angular_momentum(model, sim.state) - L0) / np.linalg.norm(L0)))
        e = result.energy
        solver_ratios.append(float(np.max(np.abs(e["internal_J"]) / np.abs(e["kinetic_J"]))))
        totals.append(float(np.asarray(e["total_J"])[-1]))
    x = model.coords + displacement(sim.state)
    return {"revolutions": sim.time / period, "steps": sim.step_count,
            "omega_rad_s": omega, "max_strain_over_kinetic": max(ratios),
            "max_solver_strain_over_kinetic": max(solver_ratios), "angular_momentum_drift": max(drifts),
            "total_energy_change": (totals[-1] - totals[0]) / kinetic0,
            "size_growth": float(np.sqrt(np.mean(np.sum(x**2, axis=1)) /
                                         np.mean(np.sum(model.coords**2, axis=1))) - 1.0),
            "max_rotation_deg": result.max_rotation_deg, "wall_s": wall}


def run(kinematics="corotational", revolutions=10, element="hex8i", damping_ratio=DAMPING_RATIO, device="cpu"):
    """The example: the 2×2×2 cube of ``element`` with ``kinematics`` spun through ``revolutions`` (``spin``)."""
    model, omega = build_model(kinematics, element, damping_ratio=damping_ratio, device=device)
    return {"kinematics": kinematics, "element": element, "damping_ratio": damping_ratio,
            **spin(model, omega, revolutions)}


def main(argv=None):
    p = example.parser(__doc__, quick_help="two revolutions instead of ten")
    p.add_argument("--kinematics", default="corotational", choices=["small", "corotational", "finite"],
                   help="finite: with --element hex8r (the element's large-rotation kinematics, PHYSICS §1.16)")
    p.add_argument("--element", default="hex8i")
    p.add_argument("--revolutions", type=int, default=10)
    p.add_argument("--damping-ratio", type=float, default=DAMPING_RATIO,
                   help="ξ of stiffness-proportional damping at the highest element frequency (0: undamped)")
    args = p.parse_args(argv)
    with example.on_device(args.device):
        try:
            numbers = run(args.kinematics, 2 if args.quick else args.revolutions, args.element, args.damping_ratio,
                          args.device)
        except ElementError as e:  # an element without the kinematics asked for: say so, as for a bad option
            p.error(str(e))
    example.print_numbers({k: v for k, v in numbers.items() if not isinstance(v, str)}, width=32)
    example.write_json(numbers, args.json)
    return numbers


if __name__ == "__main__":
    main()
