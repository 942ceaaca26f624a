"""VERIFICATION rungs 1–4 at element level: patch test, rigid-body modes, lumped mass, stable step."""

import numpy as np
import pytest

import warpcrack as wc
from warpcrack import elements as el
from warpcrack.elements import hex8r, hexahedron, tet4
from warpcrack.solver import internal_force

STEEL = wc.Isotropic(210e9, 0.3, 7850.0, name="steel")
PLY = wc.Orthotropic(135e9, 10e9, 10e9, 0.3, 0.3, 0.45, 5e9, 5e9, 3.4e9, 1600.0, name="cfrp")
HEX_KINDS = ["hex8r", "hex8", "hex8_bbar", "hex8i"]
FULL_RANK_KINDS = ["hex8", "hex8_bbar", "hex8i", "tet4"]

# float32 kernels: a force residual is measured against the characteristic nodal force σ h²
FORCE_RTOL = 2e-5
ENERGY_RTOL = 1e-5


def grid_hexes(gx, gy, gz):
    """Nodes of the grid gx × gy × gz and its hexahedra in VTK order."""
    X, Y, Z = np.meshgrid(gx, gy, gz, indexing="ij")
    pts = np.stack([X.ravel(), Y.ravel(), Z.ravel()], axis=1)
    ny, nz = len(gy), len(gz)
    idx = lambda i, j, k: (i * ny + j) * nz + k  # noqa: E731
    hexes = np.array([[idx(i, j, k), idx(i + 1, j, k), idx(i + 1, j + 1, k), idx(i, j + 1, k),
                       idx(i, j, k + 1), idx(i + 1, j, k + 1), idx(i + 1, j + 1, k + 1), idx(i, j + 1, k + 1)]
                      for i in range(len(gx) - 1) for j in range(ny - 1) for k in range(nz - 1)])
    return pts, hexes


def distorted_cube_mesh(h=0.01, seed=1):
    """2×2×2 hexes of a cube of side 2h with every node but the corners moved by up to 0.15 h."""
    g = np.linspace(0.0, 2 * h, 3)
    pts, hexes = grid_hexes(g, g, g)
    rng = np.random.default_rng(seed)
    corner = np.all((pts == 0) | (pts == 2 * h), axis=1)
    pts = pts + np.where(corner[:, None], 0.0, rng.uniform(-0.15 * h, 0.15 * h, pts.shape))
    return pts, hexes


def hexes_to_tets(hexes):
    """Each hex → 6 tets around its 0–6 diagonal (conforming on a structured grid of equal orientation)."""
    paths = [(1, 2), (2, 3), (3, 7), (7, 4), (4, 5), (5, 1)]
    tets = [[h[0], h[a], h[b], h[6]] for h in hexes for a, b in paths]
    return np.array(tets)


def fix_orientation(pts, tets):
    X = pts[tets]
    det = np.linalg.det(X[:, 1:] - X[:, :1])
    tets = tets.copy()
    tets[det < 0, 1], tets[det < 0, 2] = tets[det < 0, 2], tets[det < 0, 1].copy()
    return tets


def build(kind, pts, conn, device, material=STEEL):
    b = wc.ModelBuilder()
    b.add_nodes(pts)
    b.add_elements(kind, conn, material)
    return b.finalize(device)


def patch_mesh(kind):
    pts, hexes = distorted_cube_mesh()
    if kind == "tet4":
        return pts, fix_orientation(pts, hexes_to_tets(hexes))
    return pts, hexes


@pytest.mark.parametrize("kind", HEX_KINDS + ["tet4"])
@pytest.mark.parametrize("material", [STEEL, PLY], ids=["isotropic", "orthotropic"])
def test_patch_test_linear_field(kind, material, device):
    """Rung 1: u = A x gives zero force at the interior node and the exact strain energy ½ σ:ε V."""
    pts, conn = patch_mesh(kind)
    A = np.array([[1.0, 0.4, -0.2], [0.3, -0.5, 0.6], [-0.1, 0.2, 0.8]]) * 1e-4
    u = pts @ A.T
    model = build(kind, pts, conn, device, material)
    f, _ = internal_force(model, u)
    eps = 0.5 * (A + A.T)
    ev = np.array([eps[0, 0], eps[1, 1], eps[2, 2], 2 * eps[1, 2], 2 * eps[2, 0], 2 * eps[0, 1]])
    D = material.stiffness_matrix()
    sigma_scale = np.abs(D @ ev).max()
    f_char = sigma_scale * 0.01**2
    interior = 13  # centre node of the 3×3×3 grid
    assert np.abs(f[interior]).max() < FORCE_RTOL * f_char
    # the boundary forces balance (no net force), and work = 2 × strain energy
    assert np.abs(f.sum(axis=0)).max() < FORCE_RTOL * f_char * 27
    X = pts[conn]
    volume = el.element_type(kind).geometry(X)[0].sum()
    energy_exact = 0.5 * ev @ D @ ev * volume
    assert abs(0.5 * np.sum(u * f) - energy_exact) < ENERGY_RTOL * energy_exact * 10


@pytest.mark.parametrize("kind", HEX_KINDS + ["tet4"])
def test_rigid_body_motion_gives_no_force(kind, device):
    """Rung 2: translation and a small rotation produce zero internal force (float32 scale)."""
    pts, conn = patch_mesh(kind)
    model = build(kind, pts, conn, device)
    theta = np.array([1e-4, -2e-4, 3e-4])
    W = np.array([[0, -theta[2], theta[1]], [theta[2], 0, -theta[0]], [-theta[1], theta[0], 0]])
    u = (pts - pts.mean(axis=0)) @ W.T + np.array([1e-3, -2e-3, 5e-4])
    f, _ = internal_force(model, u)
    f_char = STEEL.E * 1e-4 * 0.01**2  # a strain of 1e-4 over one element face
    assert np.abs(f).max() < 1e-3 * f_char


@pytest.mark.parametrize("kind", FULL_RANK_KINDS)
def test_stiffness_symmetric_with_six_zero_modes(kind):
    """Rung 2: K_e symmetric, exactly 6 zero eigenvalues (rigid-body modes)."""
    pts, conn = patch_mesh(kind)
    K = el.element_type(kind).stiffness(pts[conn[:3]], STEEL.stiffness_matrix())
    for Ke in K:
        assert np.abs(Ke - Ke.T).max() < 1e-12 * np.abs(Ke).max()
        ev = np.linalg.eigvalsh(Ke)
        zero = np.abs(ev) < 1e-9 * ev.max()
        assert zero.sum() == 6
        assert ev[~zero].min() > 0


def test_hex8r_hourglass_modes():
    """Rung 2: one-point hex8r has 12 hourglass + 6 rigid zero modes; hourglass control stiffens exactly 12 of
    them and leaves the 18 linear (rigid + constant strain) fields untouched (γ ⟂ linear fields)."""
    pts, conn = distorted_cube_mesh()
    X = pts[conn[:2]]
    D = STEEL.stiffness_matrix()
    K0 = hex8r.element_stiffness(X, D, hourglass_kappa=0.0)
    K1 = hex8r.element_stiffness(X, D, hourglass_kappa=0.05)
    for Ke0, Ke1 in zip(K0, K1):
        ev0 = np.linalg.eigvalsh(Ke0)
        assert (np.abs(ev0) < 1e-9 * ev0.max()).sum() == 18
        ev1 = np.linalg.eigvalsh(Ke1)
        assert (np.abs(ev1) < 1e-9 * ev1.max()).sum() == 6
    V, b = hexahedron.volume_and_mean_gradient(X)
    gamma = hex8r.hourglass_vectors(X, b)
    linear = np.concatenate([np.ones((2, 8, 1)), X], axis=2)  # 1, x, y, z at the nodes
    assert np.abs(np.einsum("nIa,nIk->nak", gamma, linear)).max() < 1e-12
    # and the hourglass term of K_e does nothing to a linear displacement field
    A = np.random.default_rng(0).normal(size=(3, 3))
    u_lin = (X @ A.T).reshape(2, 24)
    dK = K1 - K0
    assert np.abs(np.einsum("nij,nj->ni", dK, u_lin)).max() < 1e-10 * np.abs(dK).max()


@pytest.mark.parametrize("kind", HEX_KINDS + ["tet4"])
def test_lumped_mass_sums_to_rho_v(kind, device):
    """Rung 3: lumped mass sums to ρV per element and for the mesh."""
    pts, conn = patch_mesh(kind)
    m_e = el.element_type(kind).lumped_mass(pts[conn], STEEL.rho)
    if kind == "tet4":
        V = tet4.geometry(pts[conn])[0]
    else:
        V = hexahedron.volume_and_mean_gradient(pts[conn])[0]
    np.testing.assert_allclose(m_e.sum(axis=1), STEEL.rho * V, rtol=1e-12)
    model = build(kind, pts, conn, device)
    np.testing.assert_allclose(model.total_mass(), STEEL.rho * V.sum(), rtol=1e-12)


def test_hex8r_unit_cube_stable_step(device):
    """Rung 4: unit cube hex8r Δt_e = h/(√3 c_d), and it is the model's critical step."""
    h = 1.0
    pts = hexahedron.reference_nodes() * 0.5 * h + 0.5 * h
    model = build("hex8r", pts, np.arange(8)[None], device)
    expected = h / (np.sqrt(3.0) * STEEL.dilatational_wave_speed())
    assert model.stable_dt == pytest.approx(expected, rel=1e-12)
    assert model.critical_element == 0


@pytest.mark.parametrize("kind", FULL_RANK_KINDS)
def test_element_step_bounds_assembled_system(kind, device):
    """The element-wise estimate never exceeds the true critical step 2/ω_max of the assembled system."""
    from warpcrack.modal import critical_time_step

    pts, conn = patch_mesh(kind)
    model = build(kind, pts, conn, device)
    assert model.stable_dt <= critical_time_step(model) * (1 + 1e-9)


def test_orthotropic_rotation_matches_rotated_geometry():
    """Rotating the material by R equals rotating the element by Rᵀ: K_e(D_rot, X) = Q K_e(D, X_rot) Qᵀ."""
    from warpcrack.materials import orientation_matrix, rotate_stiffness

    R = orientation_matrix((1.0, 1.0, 0.2), (0.0, 0.3, 1.0))
    pts, conn = distorted_cube_mesh()
    X = pts[conn[:1]]
    D = PLY.stiffness_matrix()
    K_rot_mat = el.element_type("hex8i").stiffness(X, rotate_stiffness(D, R))
    K_rot_geo = el.element_type("hex8i").stiffness(X @ R, D)  # coordinates in material axes: x' = Rᵀ x
    Q = np.kron(np.eye(8), R)
    np.testing.assert_allclose(K_rot_mat[0], Q @ K_rot_geo[0] @ Q.T, rtol=0, atol=1e-9 * np.abs(K_rot_mat).max())


def graded_parallelepiped_mesh(seed=3, sheared=True):
    """3×2×2 hexes on graded grid lines, mapped by a shear and a rotation (or left axis-aligned): 12
    parallelepipeds, all of distinct shape."""
    pts, hexes = grid_hexes([0.0, 0.01, 0.025, 0.045], [0.0, 0.008, 0.02], [0.0, 0.006, 0.01])
    if not sheared:
        return pts, hexes
    shear = np.array([[1.0, 0.3, -0.2], [0.0, 1.0, 0.25], [0.0, 0.0, 1.0]])
    q, _ = np.linalg.qr(np.random.default_rng(seed).normal(size=(3, 3)))
    rotation = q * np.sign(np.linalg.det(q))
    return pts @ (rotation @ shear).T, hexes


def general_hex8r_force(model, u, v):
    """The same forces through the general hex8R path (per-node b_I and γ_Iα), for comparison."""
    import warp as wp

    blk = model.blocks[0]
    first = np.unique(blk.elem_shape, return_index=True)[1]
    _, grad = hexahedron.volume_and_mean_gradient(model.coords[blk.connectivity[first]])
    a = blk.arrays
    fast = a.shape_b, a.parallelepiped, a.axis_aligned
    a.shape_b = wp.array(grad.astype(np.float32), dtype=wp.vec3, device=model.device)
    a.parallelepiped = a.axis_aligned = False
    try:
        return internal_force(model, u, v)
    finally:
        a.shape_b, a.parallelepiped, a.axis_aligned = fast


@pytest.mark.parametrize("sheared", [True, False], ids=["sheared", "axis-aligned"])
@pytest.mark.parametrize("material,hourglass,damped", [(STEEL, "stiffness", False), (STEEL, "viscous", True),
                                                        (PLY, "stiffness", True), (PLY, "viscous", False)],
                         ids=["iso-stiffness", "iso-viscous-damped", "ortho-stiffness-damped", "ortho-viscous"])
def test_hex8r_parallelepiped_path_matches_general_and_stiffness(material, hourglass, damped, sheared, device):
    """The butterfly kernels for parallelepipeds and axis-aligned boxes (ARCHITECTURE §2.4 specialisations) give the
    general path's f_int and f_damp, and f_int = K_e u from the float64 element stiffness."""
    pts, conn = graded_parallelepiped_mesh(sheared=sheared)
    b = wc.ModelBuilder()
    b.add_nodes(pts)
    orientation = None if material.isotropic else np.linalg.qr(np.random.default_rng(5).normal(size=(3, 3)))[0]
    if orientation is not None:
        orientation = orientation * np.sign(np.linalg.det(orientation))
    b.add_elements("hex8r", conn, material, orientation=orientation, hourglass=hourglass)
    if damped:
        b.set_rayleigh_damping(beta=1e-6)
        b.set_bulk_viscosity(0.06)
    model = b.finalize(device)
    blk = model.blocks[0]
    assert blk.arrays.parallelepiped and blk.arrays.axis_aligned == (not sheared)
    assert np.unique(blk.elem_shape).size == 12
    rng = np.random.default_rng(7)
    u = 1e-5 * rng.normal(size=pts.shape) + 1e-3  # a translation on top: the moments must cancel it
    v = 1e-1 * rng.normal(size=pts.shape)
    f, fd = internal_force(model, u, v)
    f_ref, fd_ref = general_hex8r_force(model, u, v)
    scale = np.abs(f_ref).max()
    assert np.abs(f - f_ref).max() < FORCE_RTOL * scale
    if damped or hourglass == "viscous":
        assert np.abs(fd - fd_ref).max() < FORCE_RTOL * np.abs(fd_ref).max()
    # K_e u assembled in float64 (stiffness-form hourglass only: the viscous form is not in K_e)
    if hourglass == "stiffness":
        K = hex8r.element_stiffness(pts[conn], blk.D)
        f_K = np.zeros_like(pts)
        np.add.at(f_K, conn, np.einsum("nij,nj->ni", K, (u - 1e-3)[conn].reshape(len(conn), 24)).reshape(-1, 8, 3))
        assert np.abs(f - f_K).max() < FORCE_RTOL * np.abs(f_K).max()


def test_hex8r_parallelepiped_detection(device):
    """Graded, sheared, rotated boxes take the butterfly path; a distorted mesh does not."""
    pts, conn = graded_parallelepiped_mesh()
    blk = build("hex8r", pts, conn, device).blocks[0]
    assert blk.arrays.parallelepiped and not blk.arrays.axis_aligned
    blk = build("hex8r", *graded_parallelepiped_mesh(sheared=False), device).blocks[0]
    assert blk.arrays.parallelepiped and blk.arrays.axis_aligned
    pts, conn = distorted_cube_mesh()
    assert not build("hex8r", pts, conn, device).blocks[0].arrays.parallelepiped
    hex8_arrays = build("hex8", *graded_parallelepiped_mesh(), device).blocks[0].arrays
    assert not getattr(hex8_arrays, "parallelepiped", False)  # hex8r only
