"""Elements described by a stored element stiffness K_e: hex8 (2×2×2 Gauss, B-bar), hex8I, tet4 (PHYSICS §1.4).

K_e is computed at build time (``warpcrack.elements``; the launcher is ``warpcrack.elements.stored_stiffness``)
once per distinct element shape and indexed per element, so a structured mesh stores a handful of 24×24 matrices.
They are kept in float64: see the matrix-vector product. f_int,e = K_e u_e; Rayleigh β adds β K_e v_e to the damping
force and linear bulk viscosity adds c_b ε̇_vol b_I with the element's mean gradient b.

K_e is stored by columns in blocks of four rows (``warpcrack.elements.stored_stiffness.stiffness_columns``) and the
product is accumulated column by column, f += K_:c u_c, in float64: twelve independent 4-row accumulators (six row
blocks × even/odd columns) instead of one dependency chain per row, so the loop runs at the FMA throughput rather
than its latency (hex8i, 10k elements: 156 → 90 ns per element on this CPU; tet4 37 → 28).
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
    blocks = dof_count // 4

    @wp.func
    def column_product(shape_K: wp.array3d(dtype=wp.vec4d), s: int, x: vec_e) -> vec_e:
        """K_e x for shape s, column by column (f += K_:c x_c) in six (tet4: three) 4-row blocks, each with two
        partial sums (even and odd columns) added at the end: twelve independent accumulator chains."""
        e0 = wp.vec4d()
        e1 = wp.vec4d()
        e2 = wp.vec4d()
        e3 = wp.vec4d()
        e4 = wp.vec4d()
        e5 = wp.vec4d()
        o0 = wp.vec4d()
        o1 = wp.vec4d()
        o2 = wp.vec4d()
        o3 = wp.vec4d()
        o4 = wp.vec4d()
        o5 = wp.vec4d()
        for h in range(wp.static(dof_count // 2)):
            c = 2 * h
            xe = x[c]
            xo = x[c + 1]
            e0 += shape_K[s, c, 0] * xe
            o0 += shape_K[s, c + 1, 0] * xo
            e1 += shape_K[s, c, 1] * xe
            o1 += shape_K[s, c + 1, 1] * xo
            e2 += shape_K[s, c, 2] * xe
            o2 += shape_K[s, c + 1, 2] * xo
            if wp.static(blocks > 3):
                e3 += shape_K[s, c, 3] * xe
                o3 += shape_K[s, c + 1, 3] * xo
                e4 += shape_K[s, c, 4] * xe
                o4 += shape_K[s, c + 1, 4] * xo
                e5 += shape_K[s, c, 5] * xe
                o5 += shape_K[s, c + 1, 5] * xo
        out = vec_e()
        for j in range(4):
            out[j] = e0[j] + o0[j]
            out[4 + j] = e1[j] + o1[j]
            out[8 + j] = e2[j] + o2[j]
            if wp.static(blocks > 3):
                out[12 + j] = e3[j] + o3[j]
                out[16 + j] = e4[j] + o4[j]
                out[20 + j] = e5[j] + o5[j]
        return out

    @wp.kernel(module="unique", module_options=MODULE_OPTIONS)
    def eval_stored_stiffness_force(
        # Model:
        elem_nodes: wp.array2d(dtype=wp.int32),
        elem_shape: wp.array(dtype=wp.int32),
        shape_K: wp.array3d(dtype=wp.vec4d),
        shape_b: wp.array2d(dtype=wp.vec3),
        shape_bulk: wp.array(dtype=wp.float32),
        beta: wp.float32,
        # In:
        u_in: wp.array(dtype=wp.vec3),
        v_half_in: wp.array(dtype=wp.vec3),
        # Out:
        f_int_out: wp.array(dtype=wp.vec3),
        f_damp_out: wp.array(dtype=wp.vec3),
    ):
        e = wp.tid()
        s = elem_shape[e]
        u_e = vec_e()
        v_e = vec_e()
        # K_e annihilates rigid translations, so use displacements relative to the first node: in float32 this
        # removes the cancellation between large nodal terms when the element mostly translates.
        u_ref = u_in[elem_nodes[e, 0]]
        for I in range(wp.static(node_count)):
            node = elem_nodes[e, I]
            u_I = u_in[node] - u_ref
            u_e[3 * I + 0] = wp.float64(u_I[0])
            u_e[3 * I + 1] = wp.float64(u_I[1])
            u_e[3 * I + 2] = wp.float64(u_I[2])
            if wp.static(beta_damping):
                v_I = beta * v_half_in[node]
                v_e[3 * I + 0] = wp.float64(v_I[0])
                v_e[3 * I + 1] = wp.float64(v_I[1])
                v_e[3 * I + 2] = wp.float64(v_I[2])
        eps_vol_rate = wp.float32(0.0)
        if wp.static(bulk_viscosity):
            for I in range(wp.static(node_count)):
                eps_vol_rate += wp.dot(shape_b[s, I], v_half_in[elem_nodes[e, I]])
        q = shape_bulk[s] * eps_vol_rate
        acc = column_product(shape_K, s, u_e)
        acc_d = vec_e()
        if wp.static(beta_damping):
            acc_d = column_product(shape_K, s, v_e)
        for I in range(wp.static(node_count)):
            f = wp.vec3(wp.float32(acc[3 * I]), wp.float32(acc[3 * I + 1]), wp.float32(acc[3 * I + 2]))
            fd = wp.vec3(0.0)
            if wp.static(beta_damping):
                fd = wp.vec3(wp.float32(acc_d[3 * I]), wp.float32(acc_d[3 * I + 1]), wp.float32(acc_d[3 * I + 2]))
            node = elem_nodes[e, I]
            wp.atomic_add(f_int_out, node, f)
            if wp.static(beta_damping or bulk_viscosity):
                if wp.static(bulk_viscosity):
                    fd += q * shape_b[s, I]
                wp.atomic_add(f_damp_out, node, fd)

    return eval_stored_stiffness_force
