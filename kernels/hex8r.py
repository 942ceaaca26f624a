"""hex8R: uniform-strain hexahedron with Flanagan–Belytschko hourglass control (F&B 1981; DESIGN §1.4).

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
"""

import functools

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


@wp.func
def scale_columns(A: wp.mat33, d: wp.vec3) -> wp.mat33:
    """A diag(d)."""
    return wp.mat33(A[0, 0] * d[0], A[0, 1] * d[1], A[0, 2] * d[2],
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


@wp.func
def node_moments(p0: wp.vec3, p1: wp.vec3, p2: wp.vec3, p3: wp.vec3, p4: wp.vec3, p5: wp.vec3, p6: wp.vec3,
                 p7: wp.vec3):
    """Moments Σ_I s_I p_I of eight node values (VTK order) over the sign patterns of the reference nodes.

    Returns the linear moments as the columns of a matrix [U_ξ U_η U_ζ] and the hourglass moments
    (U_ηζ, U_ζξ, U_ξη, U_ξηζ) in the order of the F&B base vectors Γ_α (``warpcrack.elements.HOURGLASS_BASE``).
    The node values enter first as differences (p_1 − p_0, ...), so a translating element cancels exactly.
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
    """Force kernel for hex8R, specialised at build time (DESIGN §2.4).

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
        # Data in:
        u: wp.array(dtype=wp.vec3),
        v_half: wp.array(dtype=wp.vec3),
        # Out:
        f_int: wp.array(dtype=wp.vec3),
        f_damp: wp.array(dtype=wp.vec3),
        energy_out: wp.array(dtype=wp.float64),
    ):
        e = wp.tid()
        s = elem_shape[e]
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
            U, q0, q1, q2, q3 = node_moments(u[n0], u[n1], u[n2], u[n3], u[n4], u[n5], u[n6], u[n7])
            Bd = wp.vec3(B[0, 0], B[1, 1], B[2, 2])
            if wp.static(axis_aligned):
                H = scale_columns(U, Bd)
            else:
                H = U * B
            if wp.static(need_velocity):
                V, r0, r1, r2, r3 = node_moments(v_half[n0], v_half[n1], v_half[n2], v_half[n3], v_half[n4],
                                                 v_half[n5], v_half[n6], v_half[n7])
                if wp.static(axis_aligned):
                    Hv = scale_columns(V, Bd)
                else:
                    Hv = V * B
        else:
            # Σ_I b_I = 0 and Σ_I γ_Iα = 0, so displacements relative to node 0 give the same H and q with less
            # float32 cancellation when the element mostly translates.
            u_ref = u[elem_nodes[e, 0]]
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
                if wp.static(need_velocity):
                    v_I = v_half[node]
                    Hv += wp.outer(v_I, b_I)
                    r0 += g_I[0] * v_I
                    r1 += g_I[1] * v_I
                    r2 += g_I[2] * v_I
                    r3 += g_I[3] * v_I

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
                e_hg = wp.float32(0.5) * (wp.dot(hq0, q0) + wp.dot(hq1, q1) + wp.dot(hq2, q2) + wp.dot(hq3, q3))
                wp.atomic_add(energy_out, E_HOURGLASS, wp.float64(e_hg))

        if wp.static(need_velocity):
            sigma_d = wp.mat33(0.0)
            dq0 = wp.vec3(0.0)
            dq1 = wp.vec3(0.0)
            dq2 = wp.vec3(0.0)
            dq3 = wp.vec3(0.0)
            if wp.static(beta_damping):
                # DESIGN §1.6: β K v, the same operator applied to the lagged velocity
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
                sigma_d += shape_bulk[s] * wp.trace(Hv) * wp.identity(n=3, dtype=wp.float32)
            if wp.static(viscous_hourglass):
                dq0 += C * r0
                dq1 += C * r1
                dq2 += C * r2
                dq3 += C * r3
            sigma_d = vol * sigma_d

        if wp.static(parallelepiped):
            # f_I = σ b_I + Σ_α Γ_Iα C q_α: moments (Bσ)_row k for ξ, η, ζ and hq_α for the hourglass patterns
            if wp.static(axis_aligned):
                P = wp.transpose(scale_columns(sigma, Bd))  # diag(B) σ, σ symmetric
            else:
                P = B * sigma
            f0, f1, f2, f3, f4, f5, f6, f7 = node_values(P[0], P[1], P[2], hq0, hq1, hq2, hq3)
            add_to_nodes(f_int, n0, n1, n2, n3, n4, n5, n6, n7, f0, f1, f2, f3, f4, f5, f6, f7)
            if wp.static(need_velocity):
                if wp.static(axis_aligned):
                    Pd = wp.transpose(scale_columns(sigma_d, Bd))
                else:
                    Pd = B * sigma_d
                d0, d1, d2, d3, d4, d5, d6, d7 = node_values(Pd[0], Pd[1], Pd[2], dq0, dq1, dq2, dq3)
                add_to_nodes(f_damp, n0, n1, n2, n3, n4, n5, n6, n7, d0, d1, d2, d3, d4, d5, d6, d7)
        else:
            for I in range(8):
                node = elem_nodes[e, I]
                b_I = shape_b[s, I]
                g_I = shape_gamma[s, I]
                f = sigma * b_I + g_I[0] * hq0 + g_I[1] * hq1 + g_I[2] * hq2 + g_I[3] * hq3
                wp.atomic_add(f_int, node, f)
                if wp.static(need_velocity):
                    fd = sigma_d * b_I + g_I[0] * dq0 + g_I[1] * dq1 + g_I[2] * dq2 + g_I[3] * dq3
                    wp.atomic_add(f_damp, node, fd)

    return eval_hex8r_internal_force
