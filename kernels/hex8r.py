"""hex8R: uniform-strain hexahedron with Flanagan–Belytschko hourglass control (F&B 1981; PHYSICS §1.4).

Per element, from its distinct shape s (geometry + material, deduplicated at build time):
    H = Σ_I u_I ⊗ b_I                 displacement gradient from the mean gradient b = (1/V)∫∇N dV
    f_I = V σ(H) b_I                  uniform-strain force
    q_α = Σ_I γ_Iα u_I,  f_I += C_hg Σ_α γ_Iα q_α      hourglass (stiffness form)
With the viscous form the hourglass force is C_v Σ_α γ_Iα q̇_α and goes to the damping force.

Parallelepiped shapes (every element of a structured box mesh) take a cheaper path with the same result: their nodes
are x_I = x̄ + J g_I with g_I = (ξ_I, η_I, ζ_I), so b_I = Bᵀ g_I with B = J⁻¹/8 and γ_Iα = Γ_Iα exactly (Γ_α·x = 0).
All eight moments Σ_I s_I u_I of the node values over the sign patterns s ∈ {1, ξ, η, ζ, ξη, ζξ, ηζ, ξηζ} come out
of one 3-stage butterfly (24 vector additions, no multiplications):
    H = [U_ξ U_η U_ζ] B,   q_α = U_α,
and the nodal forces are the inverse butterfly of the moments (0, Bσ rows, C q_α): 35 % of the flops of the general
path, with 3 × 3 of shape data instead of 8 × 7.

The three paths (general, parallelepiped, axis-aligned) are one kernel factory whose ``wp.static`` branches call the
small functions below per concept: displacement gradient and hourglass moments, stress, hourglass force and energy,
damping stress, force scatter. The new ones are inlined (``inline=True``), so that every path compiles to the float32
operations, in the order, of a kernel written out in one body.
"""

import functools
from typing import Any

import warp as wp

from . import MODULE_OPTIONS
from .energy import E_HOURGLASS

wp.set_module_options(MODULE_OPTIONS)

vec6 = wp.types.vector(length=6, dtype=wp.float32)
mat66 = wp.types.matrix(shape=(6, 6), dtype=wp.float32)


@wp.func
def isotropic_stress(H: wp.mat33, lame: wp.vec2) -> wp.mat33:
    """σ = λ tr(ε) I + 2μ ε with ε = sym(H) [Pa]."""
    eps = wp.float32(0.5) * (H + wp.transpose(H))
    return lame[0] * wp.trace(eps) * wp.identity(n=3, dtype=wp.float32) + wp.float32(2.0) * lame[1] * eps


@wp.func
def anisotropic_stress(H: wp.mat33, D: mat66) -> wp.mat33:
    """σ = D ε in Voigt order (xx, yy, zz, yz, zx, xy), engineering shear strains [Pa]."""
    e = vec6(H[0, 0], H[1, 1], H[2, 2], H[1, 2] + H[2, 1], H[2, 0] + H[0, 2], H[0, 1] + H[1, 0])
    s = D * e
    return wp.mat33(s[0], s[5], s[4], s[5], s[1], s[3], s[4], s[3], s[2])


@wp.func(inline=True)
def bulk_viscous_stress(c_b: wp.float32, Hv: wp.mat33) -> wp.mat33:
    """Linear bulk-viscosity stress c_b ε̇_vol I with ε̇_vol = tr(Ḣ) [Pa] (c_b = b1 ρ c_d L_e)."""
    return c_b * wp.trace(Hv) * wp.identity(n=3, dtype=wp.float32)


@wp.func(inline=True)
def hourglass_energy(hq0: wp.vec3, hq1: wp.vec3, hq2: wp.vec3, hq3: wp.vec3, q0: wp.vec3, q1: wp.vec3, q2: wp.vec3,
                     q3: wp.vec3) -> wp.float32:
    """Stiffness-form hourglass energy ½ Σ_α (C q_α)·q_α [J] from the hourglass forces hq_α = C q_α."""
    return wp.float32(0.5) * (wp.dot(hq0, q0) + wp.dot(hq1, q1) + wp.dot(hq2, q2) + wp.dot(hq3, q3))


@wp.func(inline=True)
def mean_gradient_moments(elem_nodes: wp.array2d(dtype=wp.int32), shape_b: wp.array2d(dtype=wp.vec3),
                          shape_gamma: wp.array2d(dtype=wp.vec4), e: int, s: int, x: wp.array(dtype=wp.vec3),
                          x_ref: wp.vec3):
    """General shape: H = Σ_I (x_I − x_ref) ⊗ b_I and the hourglass moments q_α = Σ_I γ_Iα (x_I − x_ref).

    Σ_I b_I = 0 and Σ_I γ_Iα = 0, so a reference value (node 0's displacement) changes neither H nor q but removes
    the float32 cancellation when the element mostly translates.
    """
    H = wp.mat33(0.0)
    q0 = wp.vec3(0.0)
    q1 = wp.vec3(0.0)
    q2 = wp.vec3(0.0)
    q3 = wp.vec3(0.0)
    for I in range(8):
        b_I = shape_b[s, I]
        g_I = shape_gamma[s, I]
        x_I = x[elem_nodes[e, I]] - x_ref
        H += wp.outer(x_I, b_I)
        q0 += g_I[0] * x_I
        q1 += g_I[1] * x_I
        q2 += g_I[2] * x_I
        q3 += g_I[3] * x_I
    return H, q0, q1, q2, q3


@wp.func(inline=True)
def mean_gradient_moments_and_rates(elem_nodes: wp.array2d(dtype=wp.int32), shape_b: wp.array2d(dtype=wp.vec3),
                                    shape_gamma: wp.array2d(dtype=wp.vec4), e: int, s: int,
                                    u: wp.array(dtype=wp.vec3), u_ref: wp.vec3, v: wp.array(dtype=wp.vec3)):
    """``mean_gradient_moments`` of u (relative to u_ref) and of v (H_v = Σ_I v_I ⊗ b_I, r_α = Σ_I γ_Iα v_I) in
    one pass over the nodes, which reads b_I and γ_Iα once for both."""
    H = wp.mat33(0.0)
    q0 = wp.vec3(0.0)
    q1 = wp.vec3(0.0)
    q2 = wp.vec3(0.0)
    q3 = wp.vec3(0.0)
    Hv = wp.mat33(0.0)
    r0 = wp.vec3(0.0)
    r1 = wp.vec3(0.0)
    r2 = wp.vec3(0.0)
    r3 = wp.vec3(0.0)
    for I in range(8):
        node = elem_nodes[e, I]
        b_I = shape_b[s, I]
        g_I = shape_gamma[s, I]
        u_I = u[node] - u_ref
        H += wp.outer(u_I, b_I)
        q0 += g_I[0] * u_I
        q1 += g_I[1] * u_I
        q2 += g_I[2] * u_I
        q3 += g_I[3] * u_I
        v_I = v[node]
        Hv += wp.outer(v_I, b_I)
        r0 += g_I[0] * v_I
        r1 += g_I[1] * v_I
        r2 += g_I[2] * v_I
        r3 += g_I[3] * v_I
    return H, q0, q1, q2, q3, Hv, r0, r1, r2, r3


@wp.func(inline=True)
def add_mean_gradient_forces(f: wp.array(dtype=wp.vec3), elem_nodes: wp.array2d(dtype=wp.int32),
                             shape_b: wp.array2d(dtype=wp.vec3), shape_gamma: wp.array2d(dtype=wp.vec4), e: int,
                             s: int, sigma: wp.mat33, h0: wp.vec3, h1: wp.vec3, h2: wp.vec3, h3: wp.vec3):
    """General shape: f_I += σ b_I + Σ_α γ_Iα h_α (σ already multiplied by V), atomically."""
    for I in range(8):
        b_I = shape_b[s, I]
        g_I = shape_gamma[s, I]
        wp.atomic_add(f, elem_nodes[e, I], sigma * b_I + g_I[0] * h0 + g_I[1] * h1 + g_I[2] * h2 + g_I[3] * h3)


@wp.func(inline=True)
def add_mean_gradient_forces_and_damping(f: wp.array(dtype=wp.vec3), fd: wp.array(dtype=wp.vec3),
                                         elem_nodes: wp.array2d(dtype=wp.int32), shape_b: wp.array2d(dtype=wp.vec3),
                                         shape_gamma: wp.array2d(dtype=wp.vec4), e: int, s: int, sigma: wp.mat33,
                                         h0: wp.vec3, h1: wp.vec3, h2: wp.vec3, h3: wp.vec3, sigma_d: wp.mat33,
                                         d0: wp.vec3, d1: wp.vec3, d2: wp.vec3, d3: wp.vec3):
    """``add_mean_gradient_forces`` for f (σ, h_α) and fd (σ_d, d_α) in one pass over the nodes."""
    for I in range(8):
        node = elem_nodes[e, I]
        b_I = shape_b[s, I]
        g_I = shape_gamma[s, I]
        wp.atomic_add(f, node, sigma * b_I + g_I[0] * h0 + g_I[1] * h1 + g_I[2] * h2 + g_I[3] * h3)
        wp.atomic_add(fd, node, sigma_d * b_I + g_I[0] * d0 + g_I[1] * d1 + g_I[2] * d2 + g_I[3] * d3)


@wp.func
def scale_columns(A: Any, d: Any):
    """A diag(d), in A's precision (float32 here; float64 for the finite-strain kernels' gradient)."""
    return type(A)(A[0, 0] * d[0], A[0, 1] * d[1], A[0, 2] * d[2],
                   A[1, 0] * d[0], A[1, 1] * d[1], A[1, 2] * d[2],
                   A[2, 0] * d[0], A[2, 1] * d[1], A[2, 2] * d[2])


@wp.func
def add_to_nodes(f: wp.array(dtype=wp.vec3), n0: int, n1: int, n2: int, n3: int, n4: int, n5: int, n6: int,
                 n7: int, f0: wp.vec3, f1: wp.vec3, f2: wp.vec3, f3: wp.vec3, f4: wp.vec3, f5: wp.vec3, f6: wp.vec3,
                 f7: wp.vec3):
    """Scatter one element's eight nodal forces (atomically: elements share nodes)."""
    wp.atomic_add(f, n0, f0)
    wp.atomic_add(f, n1, f1)
    wp.atomic_add(f, n2, f2)
    wp.atomic_add(f, n3, f3)
    wp.atomic_add(f, n4, f4)
    wp.atomic_add(f, n5, f5)
    wp.atomic_add(f, n6, f6)
    wp.atomic_add(f, n7, f7)


@wp.func(inline=True)
def parallelepiped_gradient(U: Any, B: Any):
    """Parallelepiped: H = [U_ξ U_η U_ζ] B from the linear moments U of the node values (U and B of one
    precision)."""
    return U * B


@wp.func(inline=True)
def axis_aligned_gradient(U: Any, Bd: Any):
    """Axis-aligned box (B diagonal, entries Bd): H = U diag(Bd) (U and Bd of one precision)."""
    return scale_columns(U, Bd)


@wp.func(inline=True)
def parallelepiped_force_moments(sigma: wp.mat33, B: wp.mat33) -> wp.mat33:
    """Parallelepiped: rows k of B σ are the ξ, η, ζ moments of the uniform-strain forces σ b_I."""
    return B * sigma


@wp.func(inline=True)
def axis_aligned_force_moments(sigma: wp.mat33, Bd: wp.vec3) -> wp.mat33:
    """Axis-aligned box: diag(Bd) σ (= (σ diag(Bd))ᵀ, σ symmetric)."""
    return wp.transpose(scale_columns(sigma, Bd))


@wp.func
def node_moments(p0: Any, p1: Any, p2: Any, p3: Any, p4: Any, p5: Any, p6: Any, p7: Any):
    """Moments Σ_I s_I p_I of eight node values (VTK order) over the sign patterns of the reference nodes.

    Returns the linear moments as the columns of a matrix [U_ξ U_η U_ζ] and the hourglass moments
    (U_ηζ, U_ζξ, U_ξη, U_ξηζ) in the order of the F&B base vectors Γ_α
    (``warpcrack.elements.hex8r.HOURGLASS_BASE``).
    The node values enter first as differences (p_1 − p_0, ...), so a translating element cancels exactly. Generic
    in the vector type: the small kernels call it on float32 values, the finite-strain ones on float64 relative
    displacements.
    """
    # ξ stage on the node pairs that differ in ξ only: (0,1), (3,2), (4,5), (7,6)
    a0 = p0 + p1
    a1 = p1 - p0
    a2 = p3 + p2
    a3 = p2 - p3
    a4 = p4 + p5
    a5 = p5 - p4
    a6 = p7 + p6
    a7 = p6 - p7
    # η stage
    b0 = a0 + a2
    b2 = a2 - a0
    b1 = a1 + a3
    b3 = a3 - a1
    b4 = a4 + a6
    b6 = a6 - a4
    b5 = a5 + a7
    b7 = a7 - a5
    # ζ stage (the constant moment b0 + b4 is not needed)
    u_xi = b1 + b5
    u_eta = b2 + b6
    u_zeta = b4 - b0
    u_xi_eta = b3 + b7
    u_zeta_xi = b5 - b1
    u_eta_zeta = b6 - b2
    u_xyz = b7 - b3
    lin = wp.matrix_from_cols(u_xi, u_eta, u_zeta)
    return lin, u_eta_zeta, u_zeta_xi, u_xi_eta, u_xyz


@wp.func
def node_values(c_xi: wp.vec3, c_eta: wp.vec3, c_zeta: wp.vec3, c_eta_zeta: wp.vec3, c_zeta_xi: wp.vec3,
                c_xi_eta: wp.vec3, c_xyz: wp.vec3):
    """f_I = Σ_s s_I c_s: node values (VTK order) from their moments (no constant part): the inverse butterfly."""
    # ζ stage
    b0 = -c_zeta
    b4 = c_zeta
    b1 = c_xi - c_zeta_xi
    b5 = c_xi + c_zeta_xi
    b2 = c_eta - c_eta_zeta
    b6 = c_eta + c_eta_zeta
    b3 = c_xi_eta - c_xyz
    b7 = c_xi_eta + c_xyz
    # η stage
    a0 = b0 - b2
    a2 = b0 + b2
    a1 = b1 - b3
    a3 = b1 + b3
    a4 = b4 - b6
    a6 = b4 + b6
    a5 = b5 - b7
    a7 = b5 + b7
    # ξ stage, back to VTK order
    return a0 - a1, a0 + a1, a2 + a3, a2 - a3, a4 - a5, a4 + a5, a6 + a7, a6 - a7


@functools.cache
def eval_hex8r_internal_force_kernel(orthotropic: bool, viscous_hourglass: bool, beta_damping: bool,
                                     bulk_viscosity: bool, energy: bool, parallelepiped: bool = False,
                                     axis_aligned: bool = False):
    """Force kernel for hex8R, specialised at build time (ARCHITECTURE §2.4).

    Args:
        orthotropic: Stress from a stored 6×6 D (already rotated to global axes) instead of (λ, μ).
        viscous_hourglass: Hourglass resistance from velocities (damping force) instead of displacements.
        beta_damping: Add the stiffness-proportional Rayleigh force β K v to the damping force.
        bulk_viscosity: Add the linear bulk-viscosity pressure to the damping force.
        energy: Add the stiffness-form hourglass energy into the energy array.
        parallelepiped: Every shape of the block is a parallelepiped: moments by the butterfly, ``shape_b`` holds
            one B = J⁻¹/8 per shape (shape (S, 3) of rows) and ``shape_gamma`` is not read.
        axis_aligned: Parallelepipeds with edges along x, y, z (B diagonal): H and the force moments scale the
            moments' columns instead of multiplying by B (a further ~20 % of the element cost).
    """
    assert parallelepiped or not axis_aligned
    need_velocity = viscous_hourglass or beta_damping or bulk_viscosity

    @wp.kernel(module="unique", module_options=MODULE_OPTIONS)
    def eval_hex8r_internal_force(
        # Model:
        elem_nodes: wp.array2d(dtype=wp.int32),
        elem_shape: wp.array(dtype=wp.int32),
        shape_b: wp.array2d(dtype=wp.vec3),
        shape_gamma: wp.array2d(dtype=wp.vec4),
        shape_volume: wp.array(dtype=wp.float32),
        shape_hourglass: wp.array(dtype=wp.float32),
        shape_lame: wp.array(dtype=wp.vec2),
        shape_D: wp.array(dtype=mat66),
        shape_bulk: wp.array(dtype=wp.float32),
        beta: wp.float32,
        # In:
        u_in: wp.array(dtype=wp.vec3),
        v_half_in: wp.array(dtype=wp.vec3),
        # Out:
        f_int_out: wp.array(dtype=wp.vec3),
        f_damp_out: wp.array(dtype=wp.vec3),
        energy_out: wp.array(dtype=wp.float64),
    ):
        e = wp.tid()
        s = elem_shape[e]
        # displacement gradient H and hourglass moments q_α (rates Hv, r_α from v_{n−½} for the damping force)
        if wp.static(parallelepiped):
            n0 = elem_nodes[e, 0]
            n1 = elem_nodes[e, 1]
            n2 = elem_nodes[e, 2]
            n3 = elem_nodes[e, 3]
            n4 = elem_nodes[e, 4]
            n5 = elem_nodes[e, 5]
            n6 = elem_nodes[e, 6]
            n7 = elem_nodes[e, 7]
            B = wp.matrix_from_rows(shape_b[s, 0], shape_b[s, 1], shape_b[s, 2])
            U, q0, q1, q2, q3 = node_moments(u_in[n0], u_in[n1], u_in[n2], u_in[n3], u_in[n4], u_in[n5], u_in[n6],
                                             u_in[n7])
            Bd = wp.vec3(B[0, 0], B[1, 1], B[2, 2])
            if wp.static(axis_aligned):
                H = axis_aligned_gradient(U, Bd)
            else:
                H = parallelepiped_gradient(U, B)
            if wp.static(need_velocity):
                V, r0, r1, r2, r3 = node_moments(v_half_in[n0], v_half_in[n1], v_half_in[n2], v_half_in[n3],
                                                 v_half_in[n4], v_half_in[n5], v_half_in[n6], v_half_in[n7])
                if wp.static(axis_aligned):
                    Hv = axis_aligned_gradient(V, Bd)
                else:
                    Hv = parallelepiped_gradient(V, B)
        elif wp.static(need_velocity):
            H, q0, q1, q2, q3, Hv, r0, r1, r2, r3 = mean_gradient_moments_and_rates(
                elem_nodes, shape_b, shape_gamma, e, s, u_in, u_in[elem_nodes[e, 0]], v_half_in)
        else:
            H, q0, q1, q2, q3 = mean_gradient_moments(elem_nodes, shape_b, shape_gamma, e, s, u_in,
                                                      u_in[elem_nodes[e, 0]])

        # uniform-strain stress (times V) and stiffness-form hourglass forces C q_α
        vol = shape_volume[s]
        if wp.static(orthotropic):
            sigma = anisotropic_stress(H, shape_D[s])
        else:
            sigma = isotropic_stress(H, shape_lame[s])
        sigma = vol * sigma
        C = shape_hourglass[s]
        if wp.static(viscous_hourglass):
            hq0 = wp.vec3(0.0)
            hq1 = wp.vec3(0.0)
            hq2 = wp.vec3(0.0)
            hq3 = wp.vec3(0.0)
        else:
            hq0 = C * q0
            hq1 = C * q1
            hq2 = C * q2
            hq3 = C * q3
            if wp.static(energy):
                wp.atomic_add(energy_out, E_HOURGLASS, wp.float64(hourglass_energy(hq0, hq1, hq2, hq3, q0, q1, q2,
                                                                                    q3)))

        # damping stress (times V) and hourglass damping forces: β K v, bulk viscosity, viscous hourglass
        if wp.static(need_velocity):
            sigma_d = wp.mat33(0.0)
            dq0 = wp.vec3(0.0)
            dq1 = wp.vec3(0.0)
            dq2 = wp.vec3(0.0)
            dq3 = wp.vec3(0.0)
            if wp.static(beta_damping):
                # PHYSICS §1.6: β K v, the same operator applied to the lagged velocity
                if wp.static(orthotropic):
                    sigma_d = beta * anisotropic_stress(Hv, shape_D[s])
                else:
                    sigma_d = beta * isotropic_stress(Hv, shape_lame[s])
                if wp.static(not viscous_hourglass):
                    dq0 = (beta * C) * r0
                    dq1 = (beta * C) * r1
                    dq2 = (beta * C) * r2
                    dq3 = (beta * C) * r3
            if wp.static(bulk_viscosity):
                sigma_d += bulk_viscous_stress(shape_bulk[s], Hv)
            if wp.static(viscous_hourglass):
                dq0 += C * r0
                dq1 += C * r1
                dq2 += C * r2
                dq3 += C * r3
            sigma_d = vol * sigma_d

        # nodal forces f_I = σ b_I + Σ_α γ_Iα h_α, scattered atomically (elements share nodes)
        if wp.static(parallelepiped):
            # moments (Bσ)_row k for ξ, η, ζ and hq_α for the hourglass patterns, then the inverse butterfly
            if wp.static(axis_aligned):
                P = axis_aligned_force_moments(sigma, Bd)
            else:
                P = parallelepiped_force_moments(sigma, B)
            f0, f1, f2, f3, f4, f5, f6, f7 = node_values(P[0], P[1], P[2], hq0, hq1, hq2, hq3)
            add_to_nodes(f_int_out, n0, n1, n2, n3, n4, n5, n6, n7, f0, f1, f2, f3, f4, f5, f6, f7)
            if wp.static(need_velocity):
                if wp.static(axis_aligned):
                    Pd = axis_aligned_force_moments(sigma_d, Bd)
                else:
                    Pd = parallelepiped_force_moments(sigma_d, B)
                d0, d1, d2, d3, d4, d5, d6, d7 = node_values(Pd[0], Pd[1], Pd[2], dq0, dq1, dq2, dq3)
                add_to_nodes(f_damp_out, n0, n1, n2, n3, n4, n5, n6, n7, d0, d1, d2, d3, d4, d5, d6, d7)
        elif wp.static(need_velocity):
            add_mean_gradient_forces_and_damping(f_int_out, f_damp_out, elem_nodes, shape_b, shape_gamma, e, s, sigma,
                                                 hq0, hq1, hq2, hq3, sigma_d, dq0, dq1, dq2, dq3)
        else:
            add_mean_gradient_forces(f_int_out, elem_nodes, shape_b, shape_gamma, e, s, sigma, hq0, hq1, hq2, hq3)

    return eval_hex8r_internal_force
