"""Corotational force of the stored-stiffness elements (hex8, hex8_bbar, hex8i, tet4), PHYSICS §1.15; and the
largest element rotation of a small-kinematics block (the warning that a run needs corotational kinematics).

The launchers are in ``warpcrack.elements.corotational``. Per element, in float64 (the symbols of PHYSICS §1.15):

* q_I = (X̃_I − X̃_0) + (u_I − u_0): deformed positions relative to the first node (the reference part per shape,
  so no float32 cancellation of coordinates against the element size), u read with its compensation, u + u_comp
  in float64 (PHYSICS §1.9): in a rotation u grows to the body's size, and the float32 u alone is rounded at
  ~6e-8 of that every step, a deformation the element would feed back as vibration;
* F = Σ_I q_I ⊗ Y_I with Y_I = Q⁻¹ X̃_I, Q = Σ_I X̃_I ⊗ X̃_I: the least-squares (centroid) deformation gradient;
* R = polar(F) by Newton's iteration R ← ½(R + R⁻ᵀ) (quadratic: 3–4 iterations at small strain), U = Rᵀ F;
* x̄_I = Rᵀ q_I, d̄_I = x̄_I − (X̃_I − X̃_0), f̄ = K_e d̄ (K_e stored once per shape, and the product, as for
  ``small``: ``kernels.stored_stiffness.stiffness_product``);
* the projection that makes f the exact gradient of W = ½ d̄ᵀ K_e d̄ with this R (E13):
  f_I = R (f̄_I − w × Y_I), w = A⁻¹ Σ_I x̄_I × f̄_I, A = tr(U) I − U.

Damping acts on the corotated deformation rate ḋ_I = Rᵀ(v_I − v_0) − ω̄ × x̄_I with ω̄ = A⁻¹ Σ_I Y_I × Rᵀ(v_I − v_0)
(zero for any rigid motion) and is projected the same way; the energy variant adds ½ d̄ᵀ K_e d̄ − ½ u_e·f_e to the
strain-energy slot (the integrator adds ½ u·f_int per node, the strain energy of a linear element only).
"""

import functools

import warp as wp

from . import MODULE_OPTIONS
from .energy import E_STRAIN
from .integrate import compensated_displacement
from .stored_stiffness import stiffness_product

wp.set_module_options(MODULE_OPTIONS)

POLAR_ITERATIONS = 12  # Newton steps at most; from F = R(I + ε) the error goes ε → ε²/2, so 4 reach 1e-16 at ε ≤ 1e-2
POLAR_TOLERANCE = 1.0e-16  # ‖R_{k+1} − R_k‖² = δ²: the step after would change R by ≈ δ²/2 < 1e-16 (quadratic)


@wp.func
def inverse_transpose(M: wp.mat33d) -> wp.mat33d:
    """M⁻ᵀ = cof(M) / det M: the columns of the cofactor matrix are c1 × c2, c2 × c0, c0 × c1 of M's columns."""
    c0 = wp.vec3d(M[0, 0], M[1, 0], M[2, 0])
    c1 = wp.vec3d(M[0, 1], M[1, 1], M[2, 1])
    c2 = wp.vec3d(M[0, 2], M[1, 2], M[2, 2])
    a = wp.cross(c1, c2)
    b = wp.cross(c2, c0)
    c = wp.cross(c0, c1)
    s = wp.float64(1.0) / wp.dot(c0, a)
    return wp.mat33d(a[0] * s, b[0] * s, c[0] * s, a[1] * s, b[1] * s, c[1] * s, a[2] * s, b[2] * s, c[2] * s)


@wp.func
def polar_rotation(F: wp.mat33d) -> wp.mat33d:
    """Rotation R of the polar decomposition F = R U (det F > 0), by Newton's iteration R ← ½(R + R⁻ᵀ) [Hig86].

    Two steps always (at the strains of an impact, ε ≤ 1e-3, they reach ε⁴/8 ≤ 1e-13 of round-off), more until the
    last step is below the tolerance."""
    R_prev = wp.float64(0.5) * (F + inverse_transpose(F))
    R = wp.float64(0.5) * (R_prev + inverse_transpose(R_prev))
    d = R - R_prev
    k = int(2)
    while k < POLAR_ITERATIONS and wp.ddot(d, d) >= wp.float64(POLAR_TOLERANCE):
        R_prev = R
        R = wp.float64(0.5) * (R_prev + inverse_transpose(R_prev))
        d = R - R_prev
        k += 1
    return R


@wp.func
def spin_matrix(R: wp.mat33d, F: wp.mat33d) -> wp.mat33d:
    """A = tr(U) I − U with U = sym(Rᵀ F): maps the rotation's variation to the moment it balances (E13)."""
    U = wp.transpose(R) * F
    U = wp.float64(0.5) * (U + wp.transpose(U))
    t = U[0, 0] + U[1, 1] + U[2, 2]
    return wp.mat33d(t, wp.float64(0.0), wp.float64(0.0), wp.float64(0.0), t, wp.float64(0.0), wp.float64(0.0),
                     wp.float64(0.0), t) - U


@functools.cache
def eval_corotational_force_kernel(node_count: int, beta_damping: bool, bulk_viscosity: bool, energy: bool):
    """Corotational force kernel for elements with ``node_count`` nodes and a stored K_e, specialised at build time."""
    dof_count = 3 * node_count
    vec_e = wp.types.vector(length=dof_count, dtype=wp.float64)

    column_product = stiffness_product(dof_count)
    mat_e = wp.types.matrix(shape=(node_count, 3), dtype=wp.float64)

    @wp.kernel(module="unique", module_options=MODULE_OPTIONS)
    def eval_corotational_force(
        # Model:
        elem_nodes: wp.array2d(dtype=wp.int32),
        elem_shape: wp.array(dtype=wp.int32),
        shape_K: wp.array3d(dtype=wp.vec4d),
        shape_X: wp.array2d(dtype=wp.vec3d),
        shape_Y: wp.array2d(dtype=wp.vec3d),
        shape_b: wp.array2d(dtype=wp.vec3),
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
        n0 = elem_nodes[e, 0]
        u_ref = compensated_displacement(u_in, u_comp_in, n0)
        X_ref = shape_X[s, 0]
        # deformed positions q_I relative to node 0 and the least-squares deformation gradient F = Σ q_I ⊗ Y_I
        q = mat_e()
        F = wp.mat33d()
        for I in range(wp.static(node_count)):
            q_I = (shape_X[s, I] - X_ref) + (compensated_displacement(u_in, u_comp_in, elem_nodes[e, I]) - u_ref)
            q[I] = q_I
            F += wp.outer(q_I, shape_Y[s, I])
        R = polar_rotation(F)
        Rt = wp.transpose(R)
        A_inv = inverse_transpose(spin_matrix(R, F))  # A is symmetric: A⁻ᵀ = A⁻¹
        # deformational displacements d̄_I = Rᵀ q_I − (X̃_I − X̃_0)
        d = vec_e()
        for I in range(wp.static(node_count)):
            d_I = Rt * q[I] - (shape_X[s, I] - X_ref)
            d[3 * I + 0] = d_I[0]
            d[3 * I + 1] = d_I[1]
            d[3 * I + 2] = d_I[2]
        f_bar = column_product(shape_K, s, d)
        # E13: w = A⁻¹ Σ x̄_I × f̄_I with x̄_I = X̃_I − X̃_0 + d̄_I; K_e f̄ has no moment about the reference shape
        # (Σ X̃_I × f̄_I = 0: K_e annihilates the infinitesimal rotations), so only Σ d̄_I × f̄_I is left
        moment = wp.vec3d()
        for I in range(wp.static(node_count)):
            moment += wp.cross(wp.vec3d(d[3 * I], d[3 * I + 1], d[3 * I + 2]),
                               wp.vec3d(f_bar[3 * I], f_bar[3 * I + 1], f_bar[3 * I + 2]))
        w = A_inv * moment
        # damping in the corotated frame: ḋ = Rᵀ(v − v_0) − ω̄ × x̄, β K_e ḋ and the bulk viscosity's p b_I
        fd_bar = vec_e()
        w_d = wp.vec3d()
        if wp.static(beta_damping or bulk_viscosity):
            v_ref = wp.vec3d(v_half_in[n0])
            r = mat_e()
            spin = wp.vec3d()
            for I in range(wp.static(node_count)):
                r_I = Rt * (wp.vec3d(v_half_in[elem_nodes[e, I]]) - v_ref)
                spin += wp.cross(shape_Y[s, I], r_I)
                r[I] = r_I
            omega = A_inv * spin
            rate = vec_e()
            for I in range(wp.static(node_count)):
                x_I = (shape_X[s, I] - X_ref) + wp.vec3d(d[3 * I], d[3 * I + 1], d[3 * I + 2])
                r_I = r[I] - wp.cross(omega, x_I)
                rate[3 * I + 0] = r_I[0]
                rate[3 * I + 1] = r_I[1]
                rate[3 * I + 2] = r_I[2]
            if wp.static(beta_damping):
                fd_bar = wp.float64(beta) * column_product(shape_K, s, rate)
            if wp.static(bulk_viscosity):
                eps_vol_rate = wp.float64(0.0)
                for I in range(wp.static(node_count)):
                    eps_vol_rate += wp.dot(wp.vec3d(shape_b[s, I]),
                                           wp.vec3d(rate[3 * I], rate[3 * I + 1], rate[3 * I + 2]))
                p = wp.float64(shape_bulk[s]) * eps_vol_rate
                for I in range(wp.static(node_count)):
                    b_I = wp.vec3d(shape_b[s, I])
                    fd_bar[3 * I + 0] = fd_bar[3 * I + 0] + p * b_I[0]
                    fd_bar[3 * I + 1] = fd_bar[3 * I + 1] + p * b_I[1]
                    fd_bar[3 * I + 2] = fd_bar[3 * I + 2] + p * b_I[2]
            # the damping force's moment about x̄ (its part about the reference shape no longer vanishes: the bulk
            # term and ω̄ × x̄ are not of K_e's range), removed the same way
            moment_d = wp.vec3d()
            for I in range(wp.static(node_count)):
                x_I = (shape_X[s, I] - X_ref) + wp.vec3d(d[3 * I], d[3 * I + 1], d[3 * I + 2])
                moment_d += wp.cross(x_I, wp.vec3d(fd_bar[3 * I], fd_bar[3 * I + 1], fd_bar[3 * I + 2]))
            w_d = A_inv * moment_d
        work = wp.float64(0.0)
        for I in range(wp.static(node_count)):
            node = elem_nodes[e, I]
            Y_I = shape_Y[s, I]
            f = wp.vec3(R * (wp.vec3d(f_bar[3 * I], f_bar[3 * I + 1], f_bar[3 * I + 2]) - wp.cross(w, Y_I)))
            wp.atomic_add(f_int_out, node, f)
            if wp.static(energy):
                work += wp.dot(wp.vec3d(u_in[node]), wp.vec3d(f))
            if wp.static(beta_damping or bulk_viscosity):
                fd_I = wp.vec3d(fd_bar[3 * I], fd_bar[3 * I + 1], fd_bar[3 * I + 2]) - wp.cross(w_d, Y_I)
                wp.atomic_add(f_damp_out, node, wp.vec3(R * fd_I))
        if wp.static(energy):
            # the slot holds Σ ½ d̄ᵀ K_e d̄ here, where the integrator adds ½ u·f_int for every node
            wp.atomic_add(energy_out, E_STRAIN, wp.float64(0.5) * (wp.dot(d, f_bar) - work))

    return eval_corotational_force


@functools.cache
def max_element_rotation_kernel(node_count: int):
    """Largest sin θ of the elements' rotations θ from their displacements, specialised by node count."""

    @wp.kernel(module="unique", module_options=MODULE_OPTIONS)
    def max_element_rotation(
        # Model:
        elem_nodes: wp.array2d(dtype=wp.int32),
        elem_shape: wp.array(dtype=wp.int32),
        shape_b: wp.array2d(dtype=wp.vec3),
        # In:
        u_in: wp.array(dtype=wp.vec3),
        # Out:
        sin_rotation_out: wp.array(dtype=wp.float32),
    ):
        """sin θ = |axial(skew H)| with H = Σ_I (u_I − u_0) ⊗ b_I the mean displacement gradient: for a rigid
        rotation by θ, H = R − I and its skew part is sin θ about the axis (PHYSICS §1.15)."""
        e = wp.tid()
        s = elem_shape[e]
        u_ref = u_in[elem_nodes[e, 0]]
        H = wp.mat33()
        for I in range(wp.static(node_count)):
            H += wp.outer(u_in[elem_nodes[e, I]] - u_ref, shape_b[s, I])
        axial = wp.float32(0.5) * wp.vec3(H[2, 1] - H[1, 2], H[0, 2] - H[2, 0], H[1, 0] - H[0, 1])
        wp.atomic_max(sin_rotation_out, 0, wp.length(axial))

    return max_element_rotation
