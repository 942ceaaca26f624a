"""hex8R: uniform-strain hexahedron with Flanagan–Belytschko hourglass control (F&B 1981; DESIGN §1.4).

Per element, from its distinct shape s (geometry + material, deduplicated at build time):
    H = Σ_I u_I ⊗ b_I                 displacement gradient from the mean gradient b = (1/V)∫∇N dV
    f_I = V σ(H) b_I                  uniform-strain force
    q_α = Σ_I γ_Iα u_I,  f_I += C_hg Σ_α γ_Iα q_α      hourglass (stiffness form)
With the viscous form the hourglass force is C_v Σ_α γ_Iα q̇_α and goes to the damping force.
"""

import functools

import warp as wp

from .energy import E_HOURGLASS

wp.set_module_options({"enable_backward": False})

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


@functools.cache
def eval_hex8r_internal_force_kernel(orthotropic: bool, viscous_hourglass: bool, beta_damping: bool,
                                     bulk_viscosity: bool, energy: bool):
    """Force kernel for hex8R, specialised at build time (DESIGN §2.4).

    Args:
        orthotropic: Stress from a stored 6×6 D (already rotated to global axes) instead of (λ, μ).
        viscous_hourglass: Hourglass resistance from velocities (damping force) instead of displacements.
        beta_damping: Add the stiffness-proportional Rayleigh force β K v to the damping force.
        bulk_viscosity: Add the linear bulk-viscosity pressure to the damping force.
        energy: Add the stiffness-form hourglass energy into the energy array.
    """
    need_velocity = viscous_hourglass or beta_damping or bulk_viscosity

    @wp.kernel(module="unique")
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
