"""Finite strain: total Lagrangian St Venant–Kirchhoff hex8R and tet4 (PHYSICS §1.16).

Per element, from the reference shape gradients b_I of its distinct shape s (the same data as the small-strain
kernels read):
    F = I + H,  H = Σ_I u_I ⊗ b_I           deformation gradient (one point: the mean gradient; tet4: exact)
    E = ½ (Fᵀ F − I),  S = λ tr(E) I + 2μ E  (or S = D E, D in the reference axes)     Green strain, PK2
    f_I = V₀ F S b_I                         nodal forces from the first Piola–Kirchhoff stress P = F S
hex8R adds the Flanagan–Belytschko hourglass force of the reference hourglass vectors γ (F&B 1981):
    q_α = Σ_I γ_Iα u_I,  f_I += C Σ_α γ_Iα q_α.
γ is orthogonal to every linear field of the reference coordinates, so any homogeneous deformation x = A X + c —
a rigid rotation included — gives q_α = 0 exactly. For a deformed element turned by R the corotated-frame force of
F&B, R (C γ (Rᵀ q)), is C γ q because C is a scalar: the hourglass force turns with the element without a polar
decomposition, its resultant is zero and its moment Σ_α q_α × C q_α is zero (angular momentum is kept).

Precision (PHYSICS §1.16): in a rotation H is O(1) and E the small remainder of its terms, so the deformation is
formed in float64 from u read with its compensation (u + u_comp, PHYSICS §1.9): H = Σ_I p_I ⊗ b_I with the relative
displacements p_I = (u + u_comp)_I − (u + u_comp)_0 (the butterfly paths take the nodal values whole), E and the
hourglass moments q_α; E and q_α are rounded to float32 once, and S, F, P, the rates and the forces are float32.

Damping in the current configuration: Rayleigh β gives S_d = β 𝔻 Ė with Ė = sym(Fᵀ Ḟ) (objective: zero in a rigid
spin) and the hourglass damping (β C, or the viscous form) acts on the corotated rates r_α − W q_α, W = skew(Ḟ F⁻¹);
the bulk viscosity the Cauchy pressure c_b J^{1/3} tr(Ḟ F⁻¹) I (current element size, current volume rate),
pulled back as P_d = J σ_d F⁻ᵀ; Ḟ = Σ_I v_I ⊗ b_I from v_{n−½}.

Energy: the integrator adds ½ u·f_int at every node, the strain energy of a linear element. A finite-strain element
adds what its strain energy V₀ Ψ(E) exceeds that by, V₀ (Ψ(E) − ½ P : H) (the hourglass part is linear and needs
none), so E_STRAIN holds the strain energy of the finite measure.
"""

import functools

import warp as wp

from . import MODULE_OPTIONS
from .energy import E_HOURGLASS, E_STRAIN
from .integrate import compensated_displacement
from .hex8r import (add_mean_gradient_forces, add_mean_gradient_forces_and_damping, add_to_nodes,
                    anisotropic_stress, axis_aligned_force_moments, axis_aligned_gradient, hourglass_energy,
                    isotropic_stress, mat66, node_moments, node_values, parallelepiped_gradient)

wp.set_module_options(MODULE_OPTIONS)


@wp.func(inline=True)
def compensated_gradient_moments(elem_nodes: wp.array2d(dtype=wp.int32), shape_b: wp.array2d(dtype=wp.vec3),
                                 shape_gamma: wp.array2d(dtype=wp.vec4), e: int, s: int,
                                 u: wp.array(dtype=wp.vec3), u_comp: wp.array(dtype=wp.vec3)):
    """General shape: H = Σ_I p_I ⊗ b_I in float64 and the hourglass moments q_α = Σ_I γ_Iα p_I (summed in float64,
    returned in float32: they are as small as the deformation), p_I relative to node 0 (p_0 = 0)."""
    n0 = elem_nodes[e, 0]
    u_ref = compensated_displacement(u, u_comp, n0)
    H = wp.mat33d()
    q0 = wp.vec3d()
    q1 = wp.vec3d()
    q2 = wp.vec3d()
    q3 = wp.vec3d()
    for I in range(1, 8):
        g_I = shape_gamma[s, I]
        p_I = compensated_displacement(u, u_comp, elem_nodes[e, I]) - u_ref
        H += wp.outer(p_I, wp.vec3d(shape_b[s, I]))
        q0 += wp.float64(g_I[0]) * p_I
        q1 += wp.float64(g_I[1]) * p_I
        q2 += wp.float64(g_I[2]) * p_I
        q3 += wp.float64(g_I[3]) * p_I
    return H, wp.vec3(q0), wp.vec3(q1), wp.vec3(q2), wp.vec3(q3)


@wp.func(inline=True)
def compensated_gradient_moments_and_rates(elem_nodes: wp.array2d(dtype=wp.int32),
                                           shape_b: wp.array2d(dtype=wp.vec3),
                                           shape_gamma: wp.array2d(dtype=wp.vec4), e: int, s: int,
                                           u: wp.array(dtype=wp.vec3), u_comp: wp.array(dtype=wp.vec3),
                                           v: wp.array(dtype=wp.vec3)):
    """``compensated_gradient_moments`` and, in float32 in the same pass over the nodes, the rates
    Ḟ = Σ_I v_I ⊗ b_I and r_α = Σ_I γ_Iα v_I (v_{n−½} is not a large number, and the damping it drives is small)."""
    n0 = elem_nodes[e, 0]
    u_ref = compensated_displacement(u, u_comp, n0)
    H = wp.mat33d()
    q0 = wp.vec3d()
    q1 = wp.vec3d()
    q2 = wp.vec3d()
    q3 = wp.vec3d()
    Hv = wp.mat33(0.0)
    r0 = wp.vec3(0.0)
    r1 = wp.vec3(0.0)
    r2 = wp.vec3(0.0)
    r3 = wp.vec3(0.0)
    for I in range(8):
        node = elem_nodes[e, I]
        b_I = shape_b[s, I]
        g_I = shape_gamma[s, I]
        p_I = compensated_displacement(u, u_comp, node) - u_ref
        H += wp.outer(p_I, wp.vec3d(b_I))
        q0 += wp.float64(g_I[0]) * p_I
        q1 += wp.float64(g_I[1]) * p_I
        q2 += wp.float64(g_I[2]) * p_I
        q3 += wp.float64(g_I[3]) * p_I
        v_I = v[node]
        Hv += wp.outer(v_I, b_I)
        r0 += g_I[0] * v_I
        r1 += g_I[1] * v_I
        r2 += g_I[2] * v_I
        r3 += g_I[3] * v_I
    return H, wp.vec3(q0), wp.vec3(q1), wp.vec3(q2), wp.vec3(q3), Hv, r0, r1, r2, r3


@wp.func
def green_strain(H: wp.mat33) -> wp.mat33:
    """Green–Lagrange strain E = ½ (H + Hᵀ + Hᵀ H) of the displacement gradient H = F − I [-].

    Written from H rather than from Fᵀ F − I, so a small strain is not the difference of two numbers near 1. In
    float32 (the field output's); the force kernels use ``green_strain_rounded``.
    """
    return wp.float32(0.5) * (H + wp.transpose(H) + wp.transpose(H) * H)


@wp.func(inline=True)
def green_strain_rounded(H: wp.mat33d) -> wp.mat33:
    """``green_strain`` of a float64 H, formed in float64 and rounded once to float32 [-], for the force kernels: in
    a large rotation H is O(1) and E is the small remainder of O(1) terms, so neither H nor the products may be
    rounded to float32 first (PHYSICS §1.16). Each of the six distinct entries once: E_ij = ½ (H_ij + H_ji + h_i·h_j),
    h_i the columns of H.
    """
    h0 = wp.vec3d(H[0, 0], H[1, 0], H[2, 0])
    h1 = wp.vec3d(H[0, 1], H[1, 1], H[2, 1])
    h2 = wp.vec3d(H[0, 2], H[1, 2], H[2, 2])
    half = wp.float64(0.5)
    e00 = wp.float32(H[0, 0] + half * wp.dot(h0, h0))
    e11 = wp.float32(H[1, 1] + half * wp.dot(h1, h1))
    e22 = wp.float32(H[2, 2] + half * wp.dot(h2, h2))
    e01 = wp.float32(half * (H[0, 1] + H[1, 0] + wp.dot(h0, h1)))
    e02 = wp.float32(half * (H[0, 2] + H[2, 0] + wp.dot(h0, h2)))
    e12 = wp.float32(half * (H[1, 2] + H[2, 1] + wp.dot(h1, h2)))
    return wp.mat33(e00, e01, e02, e01, e11, e12, e02, e12, e22)


@wp.func
def svk_energy_excess(H: wp.mat33d, S: wp.mat33) -> wp.float64:
    """Ψ(E) − ½ P : H per unit reference volume [J/m³]: Ψ = ½ S : E (SVK), P = (I + H) S; for a symmetric S this is
    −¼ S : (Hᵀ H), no difference of large terms.

    ½ P : H is the strain energy the integrator counts (½ u·f per node); this is the finite-strain remainder.
    """
    return wp.float64(-0.25) * wp.ddot(wp.mat33d(S), wp.transpose(H) * H)


@wp.func
def bulk_viscous_pk1(c_b: wp.float32, F: wp.mat33, Fdot: wp.mat33) -> wp.mat33:
    """PK1 of the bulk-viscosity pressure in the current configuration [Pa]: J σ_d F⁻ᵀ with
    σ_d = c_b J^{1/3} tr(Ḟ F⁻¹) I (b1 ρ c_d L_e with the current size L_e J^{1/3})."""
    J = wp.determinant(F)
    Finv = wp.inverse(F)
    rate = wp.trace(Fdot * Finv)
    p = c_b * wp.pow(J, wp.float32(1.0 / 3.0)) * rate
    return (J * p) * wp.transpose(Finv)


@wp.func
def green_strain_rate(F: wp.mat33, Fdot: wp.mat33) -> wp.mat33:
    """Ė = sym(Fᵀ Ḟ) [1/s]: zero in a rigid spin (Ḟ = W F, W skew), unlike sym(Ḟ)."""
    return wp.float32(0.5) * (wp.transpose(F) * Fdot + wp.transpose(Fdot) * F)


@wp.func
def corotated_rates(F: wp.mat33, Fdot: wp.mat33, q0: wp.vec3, q1: wp.vec3, q2: wp.vec3, q3: wp.vec3, r0: wp.vec3,
                    r1: wp.vec3, r2: wp.vec3, r3: wp.vec3):
    """Hourglass rates in the corotated frame, r_α − W q_α with the spin W = skew(Ḟ F⁻¹): the rate of Rᵀq_α turned
    back, so that a hourglassed element spinning rigidly (r_α = W q_α) gets no hourglass damping force."""
    L = Fdot * wp.inverse(F)
    W = wp.float32(0.5) * (L - wp.transpose(L))
    return r0 - W * q0, r1 - W * q1, r2 - W * q2, r3 - W * q3


@functools.cache
def eval_hex8r_finite_force_kernel(orthotropic: bool, viscous_hourglass: bool, beta_damping: bool,
                                   bulk_viscosity: bool, energy: bool, parallelepiped: bool = False,
                                   axis_aligned: bool = False):
    """Total Lagrangian SVK force kernel for hex8R, specialised like ``hex8r.eval_hex8r_internal_force_kernel``
    (the same shape data and the same paths: general, parallelepiped butterfly, axis-aligned butterfly).

    On the butterfly paths b_I = Bᵀ g_I, so f_I = P b_I has the moments rows of B Pᵀ (P is not symmetric).
    """
    assert parallelepiped or not axis_aligned
    need_velocity = viscous_hourglass or beta_damping or bulk_viscosity

    @wp.kernel(module="unique", module_options=MODULE_OPTIONS)
    def eval_hex8r_finite_force(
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
        u_comp_in: wp.array(dtype=wp.vec3),
        v_half_in: wp.array(dtype=wp.vec3),
        # Out:
        f_int_out: wp.array(dtype=wp.vec3),
        f_damp_out: wp.array(dtype=wp.vec3),
        energy_out: wp.array(dtype=wp.float64),
    ):
        e = wp.tid()
        s = elem_shape[e]
        # displacement gradient H = F − I (float64) and hourglass moments q_α from the relative displacements
        # p_I = u_I − u_0 read with their compensation (rates Ḟ, r_α from v_{n−½}); PHYSICS §1.16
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
            # in float64 the butterfly's first differences cancel a translation to round-off: no reference node
            U64, h0, h1, h2, h3 = node_moments(
                compensated_displacement(u_in, u_comp_in, n0), compensated_displacement(u_in, u_comp_in, n1),
                compensated_displacement(u_in, u_comp_in, n2), compensated_displacement(u_in, u_comp_in, n3),
                compensated_displacement(u_in, u_comp_in, n4), compensated_displacement(u_in, u_comp_in, n5),
                compensated_displacement(u_in, u_comp_in, n6), compensated_displacement(u_in, u_comp_in, n7))
            q0 = wp.vec3(h0)
            q1 = wp.vec3(h1)
            q2 = wp.vec3(h2)
            q3 = wp.vec3(h3)
            Bd = wp.vec3(B[0, 0], B[1, 1], B[2, 2])
            if wp.static(axis_aligned):
                H = axis_aligned_gradient(U64, wp.vec3d(Bd))
            else:
                H = parallelepiped_gradient(U64, wp.mat33d(B))
            if wp.static(need_velocity):
                V, r0, r1, r2, r3 = node_moments(v_half_in[n0], v_half_in[n1], v_half_in[n2], v_half_in[n3],
                                                 v_half_in[n4], v_half_in[n5], v_half_in[n6], v_half_in[n7])
                if wp.static(axis_aligned):
                    Hv = axis_aligned_gradient(V, Bd)
                else:
                    Hv = parallelepiped_gradient(V, B)
        elif wp.static(need_velocity):
            H, q0, q1, q2, q3, Hv, r0, r1, r2, r3 = compensated_gradient_moments_and_rates(
                elem_nodes, shape_b, shape_gamma, e, s, u_in, u_comp_in, v_half_in)
        else:
            H, q0, q1, q2, q3 = compensated_gradient_moments(elem_nodes, shape_b, shape_gamma, e, s, u_in, u_comp_in)

        # PK1 P = F S(E) (times V₀) and the hourglass forces C q_α; E in float64, then S, F and P in float32 (S is
        # proportional to E, so float32 rounds it relative to itself)
        F = wp.mat33(wp.identity(n=3, dtype=wp.float64) + H)
        E = green_strain_rounded(H)
        lame = shape_lame[s]
        D = shape_D[s]
        if wp.static(orthotropic):  # St Venant–Kirchhoff PK2: S = 𝔻 E
            S = anisotropic_stress(E, D)
        else:
            S = isotropic_stress(E, lame)
        vol = shape_volume[s]
        P = vol * (F * S)
        if wp.static(energy):
            wp.atomic_add(energy_out, E_STRAIN, wp.float64(vol) * svk_energy_excess(H, S))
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

        # damping PK1 (times V₀) and hourglass damping forces: β 𝔻 Ė, bulk viscosity, viscous hourglass
        if wp.static(need_velocity):
            P_d = wp.mat33(0.0)
            dq0 = wp.vec3(0.0)
            dq1 = wp.vec3(0.0)
            dq2 = wp.vec3(0.0)
            dq3 = wp.vec3(0.0)
            if wp.static(viscous_hourglass or beta_damping):
                # objective hourglass rates: ṙ_α less the spin of q_α, W = skew(Ḟ F⁻¹) (zero in a rigid spin)
                r0, r1, r2, r3 = corotated_rates(F, Hv, q0, q1, q2, q3, r0, r1, r2, r3)
            if wp.static(beta_damping):
                # PHYSICS §1.16: P_d = F β 𝔻 Ė, the material tangent on the objective strain rate
                Edot = green_strain_rate(F, Hv)
                if wp.static(orthotropic):
                    P_d = F * (beta * anisotropic_stress(Edot, D))
                else:
                    P_d = F * (beta * isotropic_stress(Edot, lame))
                if wp.static(not viscous_hourglass):
                    dq0 = (beta * C) * r0
                    dq1 = (beta * C) * r1
                    dq2 = (beta * C) * r2
                    dq3 = (beta * C) * r3
            if wp.static(bulk_viscosity):
                P_d += bulk_viscous_pk1(shape_bulk[s], F, Hv)
            if wp.static(viscous_hourglass):
                dq0 += C * r0
                dq1 += C * r1
                dq2 += C * r2
                dq3 += C * r3
            P_d = vol * P_d

        # nodal forces f_I = P b_I + Σ_α γ_Iα h_α, scattered atomically
        if wp.static(parallelepiped):
            if wp.static(axis_aligned):
                M = axis_aligned_force_moments(P, Bd)
            else:
                M = B * wp.transpose(P)
            f0, f1, f2, f3, f4, f5, f6, f7 = node_values(M[0], M[1], M[2], hq0, hq1, hq2, hq3)
            add_to_nodes(f_int_out, n0, n1, n2, n3, n4, n5, n6, n7, f0, f1, f2, f3, f4, f5, f6, f7)
            if wp.static(need_velocity):
                if wp.static(axis_aligned):
                    Md = axis_aligned_force_moments(P_d, Bd)
                else:
                    Md = B * wp.transpose(P_d)
                d0, d1, d2, d3, d4, d5, d6, d7 = node_values(Md[0], Md[1], Md[2], dq0, dq1, dq2, dq3)
                add_to_nodes(f_damp_out, n0, n1, n2, n3, n4, n5, n6, n7, d0, d1, d2, d3, d4, d5, d6, d7)
        elif wp.static(need_velocity):
            add_mean_gradient_forces_and_damping(f_int_out, f_damp_out, elem_nodes, shape_b, shape_gamma, e, s, P,
                                                 hq0, hq1, hq2, hq3, P_d, dq0, dq1, dq2, dq3)
        else:
            add_mean_gradient_forces(f_int_out, elem_nodes, shape_b, shape_gamma, e, s, P, hq0, hq1, hq2, hq3)

    return eval_hex8r_finite_force


@functools.cache
def eval_tet4_finite_force_kernel(orthotropic: bool, beta_damping: bool, bulk_viscosity: bool, energy: bool):
    """Total Lagrangian SVK force kernel for tet4 (constant F), specialised at build time (ARCHITECTURE §2.4)."""
    need_velocity = beta_damping or bulk_viscosity

    @wp.kernel(module="unique", module_options=MODULE_OPTIONS)
    def eval_tet4_finite_force(
        # Model:
        elem_nodes: wp.array2d(dtype=wp.int32),
        elem_shape: wp.array(dtype=wp.int32),
        shape_b: wp.array2d(dtype=wp.vec3),
        shape_volume: wp.array(dtype=wp.float32),
        shape_lame: wp.array(dtype=wp.vec2),
        shape_D: wp.array(dtype=mat66),
        shape_bulk: wp.array(dtype=wp.float32),
        beta: wp.float32,
        # In:
        u_in: wp.array(dtype=wp.vec3),
        u_comp_in: wp.array(dtype=wp.vec3),
        v_half_in: wp.array(dtype=wp.vec3),
        # Out:
        f_int_out: wp.array(dtype=wp.vec3),
        f_damp_out: wp.array(dtype=wp.vec3),
        energy_out: wp.array(dtype=wp.float64),
    ):
        e = wp.tid()
        s = elem_shape[e]
        # H = Σ_I p_I ⊗ b_I in float64 from the compensated relative displacements (Σ_I b_I = 0; PHYSICS §1.16)
        n0 = elem_nodes[e, 0]
        u_ref = compensated_displacement(u_in, u_comp_in, n0)
        H = wp.mat33d()
        for I in range(1, 4):  # p_0 = 0
            p_I = compensated_displacement(u_in, u_comp_in, elem_nodes[e, I]) - u_ref
            H += wp.outer(p_I, wp.vec3d(shape_b[s, I]))
        Hv = wp.mat33(0.0)
        if wp.static(need_velocity):
            for I in range(4):
                Hv += wp.outer(v_half_in[elem_nodes[e, I]], shape_b[s, I])
        F = wp.mat33(wp.identity(n=3, dtype=wp.float64) + H)
        E = green_strain_rounded(H)
        lame = shape_lame[s]
        D = shape_D[s]
        if wp.static(orthotropic):  # St Venant–Kirchhoff PK2: S = 𝔻 E
            S = anisotropic_stress(E, D)
        else:
            S = isotropic_stress(E, lame)
        vol = shape_volume[s]
        P = vol * (F * S)
        if wp.static(energy):
            wp.atomic_add(energy_out, E_STRAIN, wp.float64(vol) * svk_energy_excess(H, S))
        if wp.static(need_velocity):
            P_d = wp.mat33(0.0)
            if wp.static(beta_damping):
                # PHYSICS §1.16: P_d = F β 𝔻 Ė, the material tangent on the objective strain rate
                Edot = green_strain_rate(F, Hv)
                if wp.static(orthotropic):
                    P_d = F * (beta * anisotropic_stress(Edot, D))
                else:
                    P_d = F * (beta * isotropic_stress(Edot, lame))
            if wp.static(bulk_viscosity):
                P_d += bulk_viscous_pk1(shape_bulk[s], F, Hv)
            P_d = vol * P_d
        for I in range(4):
            node = elem_nodes[e, I]
            b_I = shape_b[s, I]
            wp.atomic_add(f_int_out, node, P * b_I)
            if wp.static(need_velocity):
                wp.atomic_add(f_damp_out, node, P_d * b_I)

    return eval_tet4_finite_force
