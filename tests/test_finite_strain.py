"""Finite strain hex8r and tet4 (PHYSICS §1.16, VERIFICATION rung 24): rigid rotation, the St Venant–Kirchhoff
stress of a homogeneous stretch, and the linear limit."""

import numpy as np
import pytest

import warpcrack as wc
from warpcrack.kernels.energy import E_HOURGLASS, E_STRAIN
from warpcrack.mesh import Layer, box_mesh
from warpcrack.model import State

from conftest import STEEL

EPS32 = float(np.finfo(np.float32).eps)
SIDE = 0.02  # block side [m]
# spurious force of a rigid rotation: the float32 u (|u| ~ the block's size, no compensation here) and b_I are
# rounded at ε, so |E| ~ few ε, a nodal force of a few ε E A_e; measured ≤ 1.2 ε E A_e (2×2×2 blocks, regular and
# distorted)
ROTATION_FORCE = 32 * EPS32
STRESS_TOLERANCE = 64 * EPS32  # face resultant of a homogeneous stretch against P·N A₀ (float32, |H| ≤ 0.3)

ELEMENTS = (("hex8r", "hexahedron"), ("tet4", "tetra"))


def _rotation(angle, axis):
    axis = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    K = np.cross(np.eye(3), axis)
    return np.eye(3) + np.sin(angle) * K + (1.0 - np.cos(angle)) * K @ K


def _block(element, shape, kinematics, device, distort=False, n=2):
    material = wc.Isotropic(**STEEL, name="steel")
    mesh = box_mesh(SIDE, SIDE, [Layer(SIDE, n, "block", material)], n, n, element_shape=shape)
    if distort:  # move the interior node and a few surface nodes off the grid: the general (non-butterfly) path
        rng = np.random.default_rng(3)
        mesh.points += rng.uniform(-0.08, 0.08, mesh.points.shape) * SIDE / n
    builder = mesh.to_builder(element=element, kinematics=kinematics)
    return mesh, builder.finalize(device)


def _force_and_energy(model, u):
    """f_int(u) (node_count, 3) [N] and the strain energy [J] as a run counts it (½ u·f_int per node plus what the
    element kernels add), with the hourglass part."""
    state = State(model)
    state.u.assign(np.asarray(u, dtype=np.float32))
    state.energy.zero_()
    for b in model.blocks:
        b.formulation.eval_internal_force(model, b, state, state.f_int, state.f_damp, state.energy).launch()
    f = state.f_int.numpy().astype(np.float64)
    e = state.energy.numpy()
    return f, 0.5 * float(np.sum(u * f)) + e[E_STRAIN], e[E_HOURGLASS]


@pytest.mark.parametrize("element,shape", ELEMENTS)
def test_rigid_rotation_stores_no_strain_and_no_hourglass_force(device, element, shape):
    """A block turned rigidly by 60° about an oblique axis (and translated): finite strain gives float32 round-off
    for the force, strain and hourglass energies; small strain sees a strain of order one."""
    R = _rotation(np.radians(60.0), (1.0, 2.0, 3.0))
    for distort in (False, True):
        mesh, model = _block(element, shape, "finite", device, distort)
        X = mesh.points
        u = X @ R.T - X + np.array([0.3, -0.1, 0.2]) * SIDE
        f, strain, hourglass = _force_and_energy(model, u)
        scale = STEEL["E"] * (SIDE / 2) ** 2  # E A_e
        assert np.abs(f).max() < ROTATION_FORCE * scale, (element, distort, np.abs(f).max() / scale)
        # energy of a float32 strain ε: ½ E ε² V; the rotation's is that with ε ~ few EPS32
        assert abs(strain) < 0.5 * STEEL["E"] * (ROTATION_FORCE**2) * SIDE**3
        assert abs(hourglass) < 0.5 * STEEL["E"] * (ROTATION_FORCE**2) * SIDE**3
        _, small = _block(element, shape, "small", device, distort)
        f_small, strain_small, _ = _force_and_energy(small, u)
        assert np.abs(f_small).max() > 0.1 * scale
        assert strain_small > 1e-3 * STEEL["E"] * SIDE**3


def _svk_pk1(F, lam, mu):
    E = 0.5 * (F.T @ F - np.eye(3))
    return F @ (lam * np.trace(E) * np.eye(3) + 2.0 * mu * E)


@pytest.mark.parametrize("element,shape", ELEMENTS)
def test_homogeneous_stretch_gives_the_svk_stress(device, element, shape):
    """Uniaxial stretch λ = 1.3 and a general homogeneous F (stretch, shear and rotation) imposed on a distorted
    block: the resultant on the x = L face is P N A₀ with the closed-form SVK stress P = F (λ tr E I + 2μ E), interior
    nodes carry no force, and the strain energy is Ψ(E) V₀."""
    material = wc.Isotropic(**STEEL)
    lam, mu = material.lame
    mesh, model = _block(element, shape, "finite", device, distort=False, n=2)
    X = mesh.points
    xmax = np.flatnonzero(np.isclose(X[:, 0], SIDE))
    boundary = np.any(np.isclose(X, 0.0) | np.isclose(X, SIDE), axis=1)
    R = _rotation(np.radians(35.0), (0.0, 1.0, 1.0))
    for F in (np.diag([1.3, 1.0, 1.0]), R @ np.array([[1.2, 0.1, 0.0], [0.05, 0.9, 0.1], [0.0, -0.1, 1.1]])):
        u = X @ (F - np.eye(3)).T
        f, strain, _ = _force_and_energy(model, u)
        P = _svk_pk1(F, lam, mu)
        expected = P @ np.array([1.0, 0.0, 0.0]) * SIDE**2
        assert np.allclose(f[xmax].sum(axis=0), expected, rtol=0.0, atol=STRESS_TOLERANCE * np.abs(P).max() * SIDE**2)
        assert np.abs(f[~boundary]).max() < STRESS_TOLERANCE * np.abs(P).max() * SIDE**2
        E = 0.5 * (F.T @ F - np.eye(3))
        psi = 0.5 * lam * np.trace(E) ** 2 + mu * np.sum(E * E)
        assert strain == pytest.approx(psi * SIDE**3, rel=STRESS_TOLERANCE)
    # the uniaxial case in closed form: S11 = (λ + 2μ)(λ_s² − 1)/2, P11 = λ_s S11
    s = 1.3
    f, _, _ = _force_and_energy(model, X @ (np.diag([s, 1.0, 1.0]) - np.eye(3)).T)
    assert f[xmax, 0].sum() == pytest.approx(s * (lam + 2 * mu) * (s * s - 1) / 2 * SIDE**2, rel=STRESS_TOLERANCE)


def test_every_hex8r_path_gives_the_nodal_forces_of_p(device):
    """A homogeneous F on an axis-aligned box, a sheared box (parallelepipeds: the butterfly with a full B) and a
    distorted box (the general path): f_I = Σ_e V_e P b_I^e assembled here in float64 (the hourglass part is zero,
    F being homogeneous)."""
    from warpcrack.elements.hexahedron import volume_and_mean_gradient

    material = wc.Isotropic(**STEEL)
    lam, mu = material.lame
    F = _rotation(np.radians(25.0), (2.0, 1.0, 0.5)) @ np.array([[1.1, 0.05, 0.0], [0.0, 0.95, 0.08],
                                                                   [0.02, 0.0, 1.04]])
    P = _svk_pk1(F, lam, mu)
    shear = np.array([[1.0, 0.3, 0.0], [0.0, 1.0, 0.2], [0.0, 0.0, 1.0]])
    for layout, (parallelepiped, axis_aligned) in (("box", (True, True)), ("sheared", (True, False)),
                                                     ("distorted", (False, False))):
        mesh = box_mesh(SIDE, SIDE, [Layer(SIDE, 2, "block", material)], 2, 2)
        if layout == "sheared":
            mesh.points = mesh.points @ shear.T
        elif layout == "distorted":
            mesh.points += np.random.default_rng(7).uniform(-0.08, 0.08, mesh.points.shape) * SIDE / 2
        model = mesh.to_builder(element="hex8r", kinematics="finite").finalize(device)
        arrays = model.blocks[0].arrays
        assert (arrays.parallelepiped, arrays.axis_aligned) == (parallelepiped, axis_aligned), layout
        X = mesh.points
        f, _, _ = _force_and_energy(model, X @ (F - np.eye(3)).T)
        conn = model.blocks[0].connectivity
        V, b = volume_and_mean_gradient(X[conn])
        expected = np.zeros_like(X)
        np.add.at(expected, conn, V[:, None, None] * np.einsum("ij,nIj->nIi", P, b))
        assert np.abs(f - expected).max() < STRESS_TOLERANCE * np.abs(P).max() * SIDE**2, layout


def _voigt(E):
    """Voigt vector (xx, yy, zz, yz, zx, xy) with engineering shears of a symmetric strain."""
    return np.array([E[0, 0], E[1, 1], E[2, 2], 2 * E[1, 2], 2 * E[2, 0], 2 * E[0, 1]])


def _tensor(s):
    return np.array([[s[0], s[5], s[4]], [s[5], s[1], s[3]], [s[4], s[3], s[2]]])


def test_orthotropic_stretch_gives_the_svk_stress_of_d(device):
    """The orthotropic path: S = D E (material axes = global axes of the reference), P = F S on the faces."""
    ply = wc.materials.material("carbon_epoxy")
    mesh = box_mesh(SIDE, SIDE, [Layer(SIDE, 2, "block", ply)], 2, 2)
    for element in ("hex8r",):
        model = mesh.to_builder(element=element, kinematics="finite").finalize(device)
        X = mesh.points
        xmax = np.flatnonzero(np.isclose(X[:, 0], SIDE))
        F = _rotation(np.radians(50.0), (1.0, -1.0, 2.0)) @ np.array([[1.05, 0.02, 0.0], [0.0, 0.98, 0.03],
                                                                        [0.01, 0.0, 1.02]])
        f, _, _ = _force_and_energy(model, X @ (F - np.eye(3)).T)
        E = 0.5 * (F.T @ F - np.eye(3))
        P = F @ _tensor(model.blocks[0].D @ _voigt(E))
        assert np.allclose(f[xmax].sum(axis=0), P[:, 0] * SIDE**2, rtol=0.0,
                           atol=STRESS_TOLERANCE * np.abs(P).max() * SIDE**2)


@pytest.mark.parametrize("element,shape", ELEMENTS)
def test_damping_is_objective(device, element, shape):
    """Rayleigh β, bulk viscosity and hourglass damping act on Ė = sym(Fᵀ Ḟ), the current volume rate and the
    corotated hourglass rates: a distorted, deformed block turned by 40° and spinning rigidly (v = ω × x) gets no
    damping force, where the small element's β K v brakes it."""
    R = _rotation(np.radians(40.0), (0.0, 1.0, 1.0))
    omega = np.array([300.0, -200.0, 100.0])  # [rad/s]
    scale = None
    for kinematics in ("finite", "small"):
        mesh = box_mesh(SIDE, SIDE, [Layer(SIDE, 2, "block", wc.Isotropic(**STEEL))], 2, 2, element_shape=shape)
        mesh.points += np.random.default_rng(5).uniform(-0.08, 0.08, mesh.points.shape) * SIDE / 2  # general path
        builder = mesh.to_builder(element=element, kinematics=kinematics)
        builder.set_rayleigh_damping(beta=1e-7)
        builder.set_bulk_viscosity(0.06)
        model = builder.finalize(device)
        X = mesh.points
        # a deformed element (random strains ~1e-3, hourglass modes included) turned by R and spinning rigidly
        x = (X + 1e-3 * SIDE * np.random.default_rng(9).standard_normal(X.shape)) @ R.T
        state = State(model)
        state.u.assign((x - X).astype(np.float32))
        state.v_half.assign(np.cross(omega, x - x.mean(axis=0)).astype(np.float32))
        for b in model.blocks:
            b.formulation.eval_internal_force(model, b, state, state.f_int, state.f_damp).launch()
        f_damp = np.abs(state.f_damp.numpy()).max()
        if kinematics == "small":
            assert f_damp > 1e3 * scale
        else:
            # β E ε̇ A_e with ε̇ the float32 round-off of a rotation rate |ω|: the force a true strain rate ~1e-5 |ω|
            # would give
            scale = 1e-7 * STEEL["E"] * np.linalg.norm(omega) * (SIDE / 2) ** 2 * 1e-5
            assert f_damp < scale, f_damp / scale


def test_small_and_finite_agree_at_small_amplitude(device):
    """VERIFICATION rung 24 (linear limit): a cantilever set vibrating at w/L ~ 1e-5 has the same tip history (both
    components) with small and finite kinematics to 1e-4 of its amplitude, for hex8r and tet4."""
    from conftest import small_vibration_tip_history

    for element, n in (("hex8r", (10, 1, 2)), ("tet4", (8, 1, 2))):
        small, finite = (small_vibration_tip_history(device, element, n, k) for k in ("small", "finite"))
        amplitude = np.abs(small).max()
        assert amplitude > 1e-7
        assert np.abs(finite - small).max() < 1e-4 * amplitude, element


SPIN_STRAIN = 1e-6  # strain / kinetic energy of the free spin: its centrifugal breathing is 1.1e-7 to 3.5e-7 here
# (hex8i corotational: 2.6e-7); a deformation read from the float32 u, or H rounded to float32, fed it ~1e-3 per turn
SPIN_ANGULAR_MOMENTUM = 1e-5  # relative drift of Σ m x × v (≤ 2.5e-6 after two revolutions: the float32 velocity)


def _spinning_block():
    """examples/spinning_block.py as a module (its cube, speed and float64 measures)."""
    import importlib.util
    import os

    path = os.path.join(os.path.dirname(__file__), "..", "examples", "spinning_block.py")
    spec = importlib.util.spec_from_file_location("examples_spinning_block", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.parametrize("element,shape,path", (("hex8r", "hexahedron", "axis-aligned"),
                                                ("hex8r", "hexahedron", "parallelepiped"),
                                                ("hex8r", "hexahedron", "general"), ("tet4", "tetra", None)))
def test_free_spin_stores_no_strain_and_keeps_its_angular_momentum(device, element, shape, path):
    """VERIFICATION rung 24, PHYSICS §1.16: the example's steel cube (2×2×2 cells) spun about z, undamped, through
    two revolutions (hex8r on its three paths: the cube, the cube turned 30° about x, the cube with its centre node
    moved; tet4): the strain energy, in float64 with each element's polar rotation and in the run's own record,
    stays at the centrifugal breathing and the angular momentum holds. With H and E from the float32 u in float32
    the ratio reached 1.3e-3 to 4.7e-3."""
    spin = _spinning_block()
    mesh = spin.cube_mesh(element_shape=shape)
    if path == "parallelepiped":
        mesh.points = mesh.points @ _rotation(np.radians(30.0), (1.0, 0.0, 0.0)).T
    elif path == "general":
        mesh.points[np.argmin(np.linalg.norm(mesh.points, axis=1))] += [1e-4, 2e-4, -1e-4]
    model, omega = spin.build_model("finite", element, damping_ratio=0.0, device=device, mesh=mesh)
    if element == "hex8r":
        arrays = model.blocks[0].arrays
        assert (arrays.parallelepiped, arrays.axis_aligned) == {"axis-aligned": (True, True),
                                                                "parallelepiped": (True, False),
                                                                "general": (False, False)}[path]
    dt = 0.9 * model.stable_dt
    steps = int(np.ceil(2 * np.pi / omega / 8 / dt))
    sim = wc.Simulation(model, dt, outputs=wc.Outputs(energy_interval=steps * dt / 2),
                        checks=wc.Checks(energy_tolerance=None))
    L0 = spin.angular_momentum(model, sim.state)
    kinetic = 0.5 * float(np.sum(model.mass_host[:, None] * model.initial_velocity**2))
    for _ in range(16):
        e = sim.run(steps=steps).energy
        strain = spin.objective_strain_energy(model, spin.displacement(sim.state))
        assert strain < SPIN_STRAIN * kinetic, strain / kinetic
        assert np.max(np.abs(e["internal_J"]) / e["kinetic_J"]) < SPIN_STRAIN
        L = spin.angular_momentum(model, sim.state)
        assert np.linalg.norm(L - L0) < SPIN_ANGULAR_MOMENTUM * np.linalg.norm(L0)
    assert sim.time * omega >= 4 * np.pi
