"""Elements described by a stored element stiffness K_e: hex8 (2×2×2 Gauss, B-bar), hex8I, tet4 (PHYSICS §1.4).

K_e is computed at build time (``warpcrack.elements``; the launcher is ``warpcrack.elements.stored_stiffness``)
once per distinct element shape and indexed per element, so a structured mesh stores a handful of 24×24 matrices.
They are kept in float64: see the matrix-vector product. f_int,e = K_e u_e; Rayleigh β adds β K_e v_e to the damping
force and linear bulk viscosity adds c_b ε̇_vol b_I with the element's mean gradient b.

K_e is stored by columns in blocks of four rows (``warpcrack.elements.stored_stiffness.stiffness_columns``) and the
product is accumulated column by column, f += K_:c u_c, in float64: twelve independent 4-row accumulators (six row
blocks × even/odd columns) instead of one dependency chain per row, so the loop runs at the FMA throughput rather
than its latency (hex8i, 10k elements: 156 → 90 ns per element on this CPU; tet4 37 → 28), and as packed 4-wide
FMAs on the CPU (``stiffness_product``: hex8i 90 → 41 ns).
"""

import functools

import warp as wp

from . import MODULE_OPTIONS

wp.set_module_options(MODULE_OPTIONS)


PRODUCT_SNIPPET = """
#if defined(__clang__) && !defined(__CUDA_ARCH__) && SIMD
    // CPU (Warp's clang): the same sums with clang's 4-wide vector type, so every column step is NB packed FMAs.
    typedef double v4 __attribute__((ext_vector_type(4)));
    v4 even[NB];
    v4 odd[NB];
    for (int j = 0; j < NB; ++j) {
        even[j] = (v4){0.0, 0.0, 0.0, 0.0};
        odd[j] = (v4){0.0, 0.0, 0.0, 0.0};
    }
    #pragma unroll
    for (int c = 0; c < ND; c += 2) {
        const double xe = x.c[c];
        const double xo = x.c[c + 1];
        #pragma unroll
        for (int j = 0; j < NB; ++j) {
            v4 ke;
            v4 ko;
            __builtin_memcpy(&ke, &wp::index(shape_K, s, c, j), sizeof(v4));
            __builtin_memcpy(&ko, &wp::index(shape_K, s, c + 1, j), sizeof(v4));
            even[j] += ke * xe;
            odd[j] += ko * xo;
        }
    }
    wp::vec_t<ND, wp::float64> out;
    for (int j = 0; j < NB; ++j) {
        const v4 sum = even[j] + odd[j];
        __builtin_memcpy(&out.c[4 * j], &sum, sizeof(v4));
    }
    return out;
#else
    // CUDA (one thread per element) and any other compiler: the same sums, component by component.
    wp::vec_t<ND, wp::float64> even;
    wp::vec_t<ND, wp::float64> odd;
    for (int c = 0; c < ND; c += 2) {
        const wp::float64 xe = x.c[c];
        const wp::float64 xo = x.c[c + 1];
        for (int j = 0; j < NB; ++j) {
            const wp::vec4d ke = wp::index(shape_K, s, c, j);
            const wp::vec4d ko = wp::index(shape_K, s, c + 1, j);
            for (int r = 0; r < 4; ++r) {
                even.c[4 * j + r] += ke.c[r] * xe;
                odd.c[4 * j + r] += ko.c[r] * xo;
            }
        }
    }
    return wp::add(even, odd);
#endif
"""


@functools.cache
def stiffness_product(dof_count: int, simd: bool = True):
    """The Warp function K_e x for shape s of a stored K_e with ``dof_count`` rows (``stiffness_columns`` layout):
    ``product(shape_K, s, x) -> vec(dof_count, float64)``, shared by the small and corotational kernels.

    f = Σ_c K_:c x_c column by column in 4-row blocks, even and odd columns in separate partial sums added at the
    end (2 × dof_count/4 independent accumulator chains, so the loop runs at the FMA throughput, not its latency).
    Written as a native function: in Warp's own language the 4-row blocks are ``vec4d`` operations, which the C++
    backend expands into scalar statements that LLVM's SLP vectorizer repacks only in part and differently from
    kernel to kernel (the small hex8I kernel issued 184 of its 576 FMAs packed, the corotational one none). Here
    Warp's CPU compiler (clang) gets the blocks as its 4-wide vector type, so every column step is dof_count/4
    packed FMAs whatever surrounds the call; CUDA (one element per thread, nothing to pack) and other compilers
    get the same sums component by component, in the same order. ``simd=False`` builds that portable branch on
    the CPU too (the tests compare the two)."""
    if dof_count % 4:
        raise ValueError(f"stiffness_product: {dof_count} rows are not a whole number of 4-row blocks")
    vec_e = wp.types.vector(length=dof_count, dtype=wp.float64)
    snippet = (PRODUCT_SNIPPET.replace("ND", str(dof_count)).replace("NB", str(dof_count // 4))
               .replace("SIMD", "1" if simd else "0"))

    @wp.func_native(snippet)
    def product(shape_K: wp.array3d(dtype=wp.vec4d), s: int, x: vec_e) -> vec_e:
        ...

    return product


@functools.cache
def eval_stored_stiffness_force_kernel(node_count: int, beta_damping: bool, bulk_viscosity: bool):
    """Force kernel for elements with ``node_count`` nodes and a stored K_e, specialised at build time."""
    dof_count = 3 * node_count
    vec_e = wp.types.vector(length=dof_count, dtype=wp.float64)
    column_product = stiffness_product(dof_count)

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
