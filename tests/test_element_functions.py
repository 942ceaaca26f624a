"""The hex8r kernel's element functions on their own (``warpcrack.kernels.hex8r``): stress, the butterfly moments
and their inverse, and the general path's gradient and hourglass moments, against numpy; and the stored-stiffness
product K_e x (``warpcrack.kernels.stored_stiffness.stiffness_product``), both of its branches."""

import functools

import numpy as np
import pytest
import warp as wp

import warpcrack as wc
from warpcrack.elements import hex8r, hexahedron
from warpcrack.elements.stored_stiffness import stiffness_columns
from warpcrack.kernels.hex8r import (anisotropic_stress, isotropic_stress, mat66, mean_gradient_moments, node_moments,
                                     node_values)
from warpcrack.kernels.stored_stiffness import stiffness_product

wp.set_module_options({"enable_backward": False})

STEEL = wc.Isotropic(210e9, 0.3, 7850.0, name="steel")
RTOL = 1e-6  # float32 arithmetic on values of order one


@wp.kernel
def stress_of(H: wp.array(dtype=wp.mat33), lame: wp.vec2, D: mat66, iso_out: wp.array(dtype=wp.mat33),
              aniso_out: wp.array(dtype=wp.mat33)):
    i = wp.tid()
    iso_out[i] = isotropic_stress(H[i], lame)
    aniso_out[i] = anisotropic_stress(H[i], D)


@wp.kernel
def butterfly_of(p: wp.array2d(dtype=wp.vec3), lin_out: wp.array(dtype=wp.mat33), hg_out: wp.array2d(dtype=wp.vec3),
                 back_out: wp.array2d(dtype=wp.vec3)):
    e = wp.tid()
    U, h0, h1, h2, h3 = node_moments(p[e, 0], p[e, 1], p[e, 2], p[e, 3], p[e, 4], p[e, 5], p[e, 6], p[e, 7])
    lin_out[e] = U
    hg_out[e, 0] = h0
    hg_out[e, 1] = h1
    hg_out[e, 2] = h2
    hg_out[e, 3] = h3
    Ut = wp.transpose(U)  # rows: the ξ, η, ζ moments
    f0, f1, f2, f3, f4, f5, f6, f7 = node_values(Ut[0], Ut[1], Ut[2], h0, h1, h2, h3)
    back_out[e, 0] = f0
    back_out[e, 1] = f1
    back_out[e, 2] = f2
    back_out[e, 3] = f3
    back_out[e, 4] = f4
    back_out[e, 5] = f5
    back_out[e, 6] = f6
    back_out[e, 7] = f7


@wp.kernel
def mean_gradient_moments_of(elem_nodes: wp.array2d(dtype=wp.int32), shape_b: wp.array2d(dtype=wp.vec3),
                             shape_gamma: wp.array2d(dtype=wp.vec4), x: wp.array(dtype=wp.vec3),
                             H_out: wp.array(dtype=wp.mat33), q_out: wp.array2d(dtype=wp.vec3)):
    e = wp.tid()
    H, q0, q1, q2, q3 = mean_gradient_moments(elem_nodes, shape_b, shape_gamma, e, e, x, x[elem_nodes[e, 0]])
    H_out[e] = H
    q_out[e, 0] = q0
    q_out[e, 1] = q1
    q_out[e, 2] = q2
    q_out[e, 3] = q3


def nan_array(shape, dtype, device):
    out = wp.empty(shape, dtype=dtype, device=device)
    out.fill_(float("nan"))
    return out


def test_stress_functions_match_hooke(device):
    """σ = λ tr(ε) I + 2μ ε from (λ, μ), and the same from the 6×6 D of the isotropic material."""
    rng = np.random.default_rng(0)
    H = rng.normal(size=(4, 3, 3)).astype(np.float32)
    lam, mu = STEEL.lame
    scale = 1.0 / STEEL.E  # order-one values in float32
    iso = nan_array(4, wp.mat33, device)
    aniso = nan_array(4, wp.mat33, device)
    wp.launch(stress_of, dim=4, inputs=[wp.array(H, dtype=wp.mat33, device=device), wp.vec2(lam * scale, mu * scale),
                                        mat66(*(STEEL.stiffness_matrix() * scale).astype(np.float32).ravel())],
              outputs=[iso, aniso], device=device)
    eps = 0.5 * (H + np.transpose(H, (0, 2, 1)))
    expected = (lam * np.trace(eps, axis1=1, axis2=2)[:, None, None] * np.eye(3) + 2 * mu * eps) * scale
    np.testing.assert_allclose(iso.numpy(), expected, rtol=RTOL, atol=RTOL * np.abs(expected).max())
    np.testing.assert_allclose(aniso.numpy(), expected, rtol=RTOL, atol=RTOL * np.abs(expected).max())


def test_butterfly_moments_and_inverse(device):
    """node_moments gives Σ_I s_I p_I over ξ, η, ζ and the hourglass patterns Γ_α; node_values maps moments back
    to Σ_s s_I c_s, which for the moments of p is 8 p minus its constant part."""
    p = np.random.default_rng(1).normal(size=(3, 8, 3)).astype(np.float32)
    lin = nan_array(3, wp.mat33, device)
    hg = nan_array((3, 4), wp.vec3, device)
    back = nan_array((3, 8), wp.vec3, device)
    wp.launch(butterfly_of, dim=3, inputs=[wp.array(p, dtype=wp.vec3, device=device)], outputs=[lin, hg, back],
              device=device)
    xi = hexahedron.REFERENCE_NODES
    np.testing.assert_allclose(lin.numpy(), np.einsum("Ik,nIj->njk", xi, p), atol=1e-5)
    np.testing.assert_allclose(hg.numpy(), np.einsum("Ia,nIj->naj", hex8r.HOURGLASS_BASE, p), atol=1e-5)
    np.testing.assert_allclose(back.numpy(), 8.0 * (p - p.mean(axis=1, keepdims=True)), atol=1e-4)


@pytest.mark.parametrize("seed", [2, 3])
def test_mean_gradient_moments_match_numpy(device, seed):
    """The general path's H = Σ_I (u_I − u_0) ⊗ b_I and q_α = Σ_I γ_Iα (u_I − u_0) on distorted hexahedra."""
    rng = np.random.default_rng(seed)
    X = hexahedron.reference_nodes()[None] + rng.uniform(-0.2, 0.2, size=(2, 8, 3))
    _, b = hexahedron.volume_and_mean_gradient(X)
    gamma = hex8r.hourglass_vectors(X, b)
    u = rng.normal(size=(16, 3)).astype(np.float32)
    conn = np.arange(16, dtype=np.int32).reshape(2, 8)
    H = nan_array(2, wp.mat33, device)
    q = nan_array((2, 4), wp.vec3, device)
    wp.launch(mean_gradient_moments_of, dim=2,
              inputs=[wp.array(conn, dtype=wp.int32, device=device), wp.array(b.astype(np.float32), dtype=wp.vec3,
                                                                              device=device),
                      wp.array(gamma.astype(np.float32), dtype=wp.vec4, device=device),
                      wp.array(u, dtype=wp.vec3, device=device)], outputs=[H, q], device=device)
    ue = u[conn].astype(np.float64)
    np.testing.assert_allclose(H.numpy(), np.einsum("nIi,nIj->nij", ue, b), atol=1e-5)
    np.testing.assert_allclose(q.numpy(), np.einsum("nIa,nIj->naj", gamma, ue), atol=1e-5)


PRODUCT_RTOL = 1e-14  # float64 sums of 24 products against the largest |K_ij x_j| (round-off ~ 24 ulp)


@functools.cache
def product_kernel(dof_count: int, simd: bool):
    vec_e = wp.types.vector(length=dof_count, dtype=wp.float64)
    product = stiffness_product(dof_count, simd)

    @wp.kernel(module="unique")
    def apply(shape_K: wp.array3d(dtype=wp.vec4d), shape: wp.array(dtype=wp.int32), x: wp.array(dtype=vec_e),
              out: wp.array(dtype=vec_e)):
        i = wp.tid()
        out[i] = product(shape_K, shape[i], x[i])

    return apply


@pytest.mark.parametrize("dof_count", [12, 24])
def test_stiffness_product_branches_match_numpy(device, dof_count):
    """K_e x of the packed (CPU) and the portable (CUDA) branch against numpy in float64, for tet4's 12 and the
    hexahedra's 24 rows, three shapes indexed per item; on the CPU the two branches give the same bits (the same
    sums in the same order), which is what lets the CUDA branch be checked here."""
    rng = np.random.default_rng(dof_count)
    K = rng.standard_normal((3, dof_count, dof_count)) * 1e9
    shapes = rng.integers(0, 3, size=64).astype(np.int32)
    x = rng.standard_normal((64, dof_count)) * 1e-6
    vec_e = wp.types.vector(length=dof_count, dtype=wp.float64)
    expected = np.einsum("nij,nj->ni", K[shapes], x)
    scale = np.einsum("nij,nj->ni", np.abs(K[shapes]), np.abs(x)).max(axis=1, keepdims=True)
    results = {}
    for simd in (True, False):
        out = wp.zeros(64, dtype=vec_e, device=device)
        wp.launch(product_kernel(dof_count, simd), dim=64,
                  inputs=[stiffness_columns(K, device), wp.array(shapes, dtype=wp.int32, device=device),
                          wp.array(x, dtype=vec_e, device=device)], outputs=[out], device=device)
        results[simd] = out.numpy()
        assert np.abs(results[simd] - expected).max(axis=1, keepdims=True).max() < PRODUCT_RTOL * scale.min(), simd
    if wp.get_device(device).is_cpu:
        np.testing.assert_array_equal(results[True], results[False])
