"""Elements described by a stored element stiffness K_e: hex8 (2×2×2 Gauss, B-bar), hex8I, tet4 (DESIGN §1.4).

K_e is computed at build time (``warpcrack.elements``) once per distinct element shape and indexed per element,
so a structured mesh stores a handful of 24×24 matrices. They are kept in float64: see the matrix-vector product. f_int,e = K_e u_e; Rayleigh β adds β K_e v_e to the
damping force and linear bulk viscosity adds c_b ε̇_vol b_I with the element's mean gradient b.
"""

import functools

import warp as wp

from . import MODULE_OPTIONS

wp.set_module_options(MODULE_OPTIONS)


@functools.cache
def eval_stored_stiffness_force_kernel(node_count: int, beta_damping: bool, bulk_viscosity: bool):
    """Force kernel for elements with ``node_count`` nodes and a stored K_e, specialised at build time."""
    dof_count = 3 * node_count
    vec_e = wp.types.vector(length=dof_count, dtype=wp.float64)

    @wp.kernel(module="unique", module_options=MODULE_OPTIONS)
    def eval_stored_stiffness_force(
        # Model:
        elem_nodes: wp.array2d(dtype=wp.int32),
        elem_shape: wp.array(dtype=wp.int32),
        shape_K: wp.array3d(dtype=wp.float64),
        shape_b: wp.array2d(dtype=wp.vec3),
        shape_bulk: wp.array(dtype=wp.float32),
        beta: wp.float32,
        # Data in:
        u: wp.array(dtype=wp.vec3),
        v_half: wp.array(dtype=wp.vec3),
        # Out:
        f_int: wp.array(dtype=wp.vec3),
        f_damp: wp.array(dtype=wp.vec3),
    ):
        e = wp.tid()
        s = elem_shape[e]
        u_e = vec_e()
        v_e = vec_e()
        # K_e annihilates rigid translations, so use displacements relative to the first node: in float32 this
        # removes the cancellation between large nodal terms when the element mostly translates.
        u_ref = u[elem_nodes[e, 0]]
        for I in range(wp.static(node_count)):
            node = elem_nodes[e, I]
            u_I = u[node] - u_ref
            u_e[3 * I + 0] = wp.float64(u_I[0])
            u_e[3 * I + 1] = wp.float64(u_I[1])
            u_e[3 * I + 2] = wp.float64(u_I[2])
            if wp.static(beta_damping):
                v_I = beta * v_half[node]
                v_e[3 * I + 0] = wp.float64(v_I[0])
                v_e[3 * I + 1] = wp.float64(v_I[1])
                v_e[3 * I + 2] = wp.float64(v_I[2])
        eps_vol_rate = wp.float32(0.0)
        if wp.static(bulk_viscosity):
            for I in range(wp.static(node_count)):
                eps_vol_rate += wp.dot(shape_b[s, I], v_half[elem_nodes[e, I]])
        q = shape_bulk[s] * eps_vol_rate
        for I in range(wp.static(node_count)):
            f = wp.vec3(0.0)
            fd = wp.vec3(0.0)
            for k in range(3):
                row = 3 * I + k
                # float64 entries and sums: a bending-accurate K_e (hex8i) has entries far larger than its
                # bending stiffness, and one float32 rounding shared by every element of a shape would bias it
                acc = wp.float64(0.0)
                acc_d = wp.float64(0.0)
                for c in range(wp.static(dof_count)):
                    K_rc = shape_K[s, row, c]
                    acc += K_rc * u_e[c]
                    if wp.static(beta_damping):
                        acc_d += K_rc * v_e[c]
                f[k] = wp.float32(acc)
                fd[k] = wp.float32(acc_d)
            node = elem_nodes[e, I]
            wp.atomic_add(f_int, node, f)
            if wp.static(beta_damping or bulk_viscosity):
                if wp.static(bulk_viscosity):
                    fd += q * shape_b[s, I]
                wp.atomic_add(f_damp, node, fd)

    return eval_stored_stiffness_force
