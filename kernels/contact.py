"""Crack-face contact: search, kinematic predictor/corrector with Coulomb friction, penalty (DESIGN §1.7–1.10).

Sign convention (DESIGN E5): for a slave point x_s and its closest point x_m on a master face with the master's
outward normal n (pointing from the master body toward the slave side), the penetration is
    δ = g_N = (x_m − x_s)·n        δ > 0: penetration, δ ≤ 0: open or touching.

A constraint is one slave node against one master face (shape weights N_k on up to 4 master nodes) or against a
rigid plane. Its normal force λ [N] acts on the slave along +n and on the master nodes along −N_k n, so the net
momentum change is zero. With the slave and master lumped masses, the force that closes δ inside the increment is
    λ = δ / (τ w),   w = 1/m_s + Σ_k N_k²/m_k,   τ = Δt_{n+1} · ½(Δt_n + Δt_{n+1})      (DESIGN §1.8 step 3, E8)
which is m_s δ/τ for a rigid master and m_s m_m δ/((m_s + m_m) τ) for one master node. Constraints that share nodes
are iterated (projected Jacobi, λ ≥ 0: no adhesion) until the residual penetration is below tolerance.
"""

import warp as wp

from . import MODULE_OPTIONS
from .energy import E_KINETIC, W_CONTACT, W_FRICTION
from .integrate import CLOCK_DT_NEXT, CLOCK_DT_PREV, CLOCK_STEP

wp.set_module_options(MODULE_OPTIONS)

CANDIDATES_MAX = wp.constant(16)  # candidate master faces per slave node (pair-buffer capacity)

STAT_MAX_GAP = wp.constant(0)  # largest residual (relative to the constraint's tolerance length) this iteration
STAT_MAX_PENETRATION = wp.constant(1)  # largest predicted penetration δ [m]
STAT_STALE = wp.constant(2)  # largest crack-node displacement since the last candidate build [m]
STAT_NORMAL_FORCE = wp.constant(3)  # Σ λ [N]
STAT_FRICTION_FORCE = wp.constant(4)  # Σ |f_T| [N]
STAT_RESIDUAL = wp.constant(5)  # largest residual penetration this iteration [m]
STAT_SLOTS = 8

ISTAT_ACTIVE = wp.constant(0)  # constraints with δ > 0 or λ > 0
ISTAT_OVERFLOW = wp.constant(1)  # slaves whose candidate list overflowed
ISTAT_PAIRED = wp.constant(2)  # slaves with at least one candidate face
ISTAT_SLOTS = 4


@wp.func
def step_factors(clock: wp.array(dtype=wp.float64)) -> wp.vec2:
    """(h, τ) = (½(Δt_n + Δt_{n+1}), Δt_{n+1} h); the first increment is a full one (see integrate)."""
    dt_next = wp.float32(clock[CLOCK_DT_NEXT])
    dt_prev = wp.float32(clock[CLOCK_DT_PREV])
    if dt_prev == wp.float32(0.0):
        dt_prev = dt_next
    h = wp.float32(0.5) * (dt_prev + dt_next)
    return wp.vec2(h, dt_next * h)


@wp.func
def inverse_mass(node: int, mass: wp.array(dtype=wp.float32), bc_mask: wp.array(dtype=wp.int32)) -> wp.vec3:
    """1/m per dof of a node, 0 on prescribed dofs (they do not yield to contact)."""
    inv = wp.float32(1.0) / mass[node]
    mask = bc_mask[node]
    out = wp.vec3(inv, inv, inv)
    for k in range(3):
        if (mask >> k) & 1:
            out[k] = 0.0
    return out


@wp.func
def directional_inverse_mass(node: int, e: wp.vec3, mass: wp.array(dtype=wp.float32),
                             bc_mask: wp.array(dtype=wp.int32)) -> wp.float32:
    """eᵀ M⁻¹ e of one node for a unit direction e."""
    inv = inverse_mass(node, mass, bc_mask)
    return e[0] * e[0] * inv[0] + e[1] * e[1] * inv[1] + e[2] * e[2] * inv[2]


@wp.func
def constraint_inverse_mass(node: int, face: wp.vec4i, w: wp.vec4, e: wp.vec3, mass: wp.array(dtype=wp.float32),
                            bc_mask: wp.array(dtype=wp.int32)) -> wp.float32:
    """w = eᵀ(M_s⁻¹ + Σ_k N_k² M_k⁻¹)e: the inverse effective mass of a slave–face constraint along e."""
    w_eff = directional_inverse_mass(node, e, mass, bc_mask)
    for k in range(4):
        if face[k] >= 0:
            w_eff += w[k] * w[k] * directional_inverse_mass(face[k], e, mass, bc_mask)
    return w_eff


@wp.func
def face_point(face: wp.vec4i, w: wp.vec4, x0: wp.array(dtype=wp.vec3), u: wp.array(dtype=wp.vec3),
               origin: wp.vec3) -> wp.vec3:
    """Σ_k N_k x_k relative to ``origin`` (reference differences first: exact for coincident twins in float32)."""
    p = wp.vec3(0.0)
    for k in range(4):
        node = face[k]
        if node >= 0:
            p += w[k] * ((x0[node] - origin) + u[node])
    return p


@wp.func
def closest_point_triangle(p: wp.vec3, a: wp.vec3, b: wp.vec3, c: wp.vec3) -> wp.vec3:
    """Barycentric weights (w_a, w_b, w_c) of the point of triangle abc closest to p (Ericson 2005, §5.1.5)."""
    ab = b - a
    ac = c - a
    ap = p - a
    d1 = wp.dot(ab, ap)
    d2 = wp.dot(ac, ap)
    if d1 <= 0.0 and d2 <= 0.0:
        return wp.vec3(1.0, 0.0, 0.0)
    bp = p - b
    d3 = wp.dot(ab, bp)
    d4 = wp.dot(ac, bp)
    if d3 >= 0.0 and d4 <= d3:
        return wp.vec3(0.0, 1.0, 0.0)
    vc = d1 * d4 - d3 * d2
    if vc <= 0.0 and d1 >= 0.0 and d3 <= 0.0:
        v = d1 / (d1 - d3)
        return wp.vec3(1.0 - v, v, 0.0)
    cp = p - c
    d5 = wp.dot(ab, cp)
    d6 = wp.dot(ac, cp)
    if d6 >= 0.0 and d5 <= d6:
        return wp.vec3(0.0, 0.0, 1.0)
    vb = d5 * d2 - d1 * d6
    if vb <= 0.0 and d2 >= 0.0 and d6 <= 0.0:
        w = d2 / (d2 - d6)
        return wp.vec3(1.0 - w, 0.0, w)
    va = d3 * d6 - d5 * d4
    if va <= 0.0 and (d4 - d3) >= 0.0 and (d5 - d6) >= 0.0:
        w = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        return wp.vec3(0.0, 1.0 - w, w)
    denom = 1.0 / (va + vb + vc)
    v = vb * denom
    w = vc * denom
    return wp.vec3(1.0 - v - w, v, w)


@wp.func
def project_on_face(p: wp.vec3, x_a: wp.vec3, x_b: wp.vec3, x_c: wp.vec3, x_d: wp.vec3, is_quad: int):
    """Closest point of a face to p: shape weights N (vec4) and the face's unit normal (right-hand rule).

    Triangles exactly; bilinear quads (nodes at ξ, η = (−1,−1), (1,−1), (1,1), (−1,1)) by Gauss–Newton steps on
    (x(ξ,η) − p)·x_,ξ = (x(ξ,η) − p)·x_,η = 0 with (ξ, η) clamped to the face.
    """
    if is_quad == 0:
        bc = closest_point_triangle(p, x_a, x_b, x_c)
        n = wp.normalize(wp.cross(x_b - x_a, x_c - x_a))
        return wp.vec4(bc[0], bc[1], bc[2], 0.0), n
    xi = wp.float32(0.0)
    eta = wp.float32(0.0)
    for it in range(6):
        s = wp.float32(0.25)
        x = s * ((1.0 - xi) * (1.0 - eta) * x_a + (1.0 + xi) * (1.0 - eta) * x_b
                 + (1.0 + xi) * (1.0 + eta) * x_c + (1.0 - xi) * (1.0 + eta) * x_d)
        t_xi = s * ((1.0 - eta) * (x_b - x_a) + (1.0 + eta) * (x_c - x_d))
        t_eta = s * ((1.0 - xi) * (x_d - x_a) + (1.0 + xi) * (x_c - x_b))
        r = x - p
        a11 = wp.dot(t_xi, t_xi)
        a12 = wp.dot(t_xi, t_eta)
        a22 = wp.dot(t_eta, t_eta)
        b1 = -wp.dot(r, t_xi)
        b2 = -wp.dot(r, t_eta)
        det = a11 * a22 - a12 * a12
        if det <= 0.0:
            break
        xi_new = wp.clamp(xi + (b1 * a22 - b2 * a12) / det, -1.0, 1.0)
        eta_new = wp.clamp(eta + (a11 * b2 - a12 * b1) / det, -1.0, 1.0)
        step = wp.abs(xi_new - xi) + wp.abs(eta_new - eta)
        xi = xi_new
        eta = eta_new
        if step < 1.0e-6:
            break
    s = wp.float32(0.25)
    w = wp.vec4(s * (1.0 - xi) * (1.0 - eta), s * (1.0 + xi) * (1.0 - eta), s * (1.0 + xi) * (1.0 + eta),
                s * (1.0 - xi) * (1.0 + eta))
    t_xi = s * ((1.0 - eta) * (x_b - x_a) + (1.0 + eta) * (x_c - x_d))
    t_eta = s * ((1.0 - xi) * (x_d - x_a) + (1.0 + xi) * (x_c - x_b))
    return w, wp.normalize(wp.cross(t_xi, t_eta))


@wp.kernel
def eval_face_centroids(
    # Model:
    faces: wp.array(dtype=wp.vec4i),
    x0: wp.array(dtype=wp.vec3),
    # Data in:
    u: wp.array(dtype=wp.vec3),
    # Out:
    centroids: wp.array(dtype=wp.vec3),
):
    """Current centroid of each master face (the points the hash grid holds)."""
    f = wp.tid()
    face = faces[f]
    c = wp.vec3(0.0)
    count = int(0)
    for k in range(4):
        if face[k] >= 0:
            c += x0[face[k]] + u[face[k]]
            count += 1
    centroids[f] = c / wp.float32(count)


@wp.func
def face_has_node(face: wp.vec4i, node: int) -> bool:
    return face[0] == node or face[1] == node or face[2] == node or face[3] == node


@wp.kernel
def find_contact_candidates(
    # Model:
    grid: wp.uint64,
    slave_nodes: wp.array(dtype=wp.int32),
    faces: wp.array(dtype=wp.vec4i),
    x0: wp.array(dtype=wp.vec3),
    radius: wp.float32,
    # Data in:
    u: wp.array(dtype=wp.vec3),
    centroids: wp.array(dtype=wp.vec3),
    # Out:
    candidates: wp.array2d(dtype=wp.int32),
    candidate_count: wp.array(dtype=wp.int32),
    u_at_build: wp.array(dtype=wp.vec3),
    istats: wp.array(dtype=wp.int32),
):
    """Candidate master faces of each slave: centroids within ``radius`` (hash-grid query, real distance tested),
    in ascending face order so that ties resolve like a brute-force search. Overflow is counted, never dropped
    silently."""
    s = wp.tid()
    node = slave_nodes[s]
    p = x0[node] + u[node]
    u_at_build[s] = u[node]
    count = int(0)
    query = wp.hash_grid_query(grid, p, radius)
    f = int(0)
    while wp.hash_grid_query_next(query, f):
        if f < 0:
            continue
        if wp.length(centroids[f] - p) <= radius and not face_has_node(faces[f], node):
            if count < CANDIDATES_MAX:
                # insertion in ascending face index
                j = count
                while j > 0 and candidates[s, j - 1] > f:
                    candidates[s, j] = candidates[s, j - 1]
                    j -= 1
                candidates[s, j] = f
            count += 1
    if count > CANDIDATES_MAX:
        wp.atomic_add(istats, ISTAT_OVERFLOW, 1)
        count = CANDIDATES_MAX
    candidate_count[s] = count


@wp.kernel
def find_contact_candidates_brute_force(
    slave_nodes: wp.array(dtype=wp.int32),
    faces: wp.array(dtype=wp.vec4i),
    x0: wp.array(dtype=wp.vec3),
    radius: wp.float32,
    u: wp.array(dtype=wp.vec3),
    centroids: wp.array(dtype=wp.vec3),
    face_count: int,
    candidates: wp.array2d(dtype=wp.int32),
    candidate_count: wp.array(dtype=wp.int32),
    istats: wp.array(dtype=wp.int32),
):
    """Reference search over every face (for tests of the hash-grid search, VERIFICATION rung 17)."""
    s = wp.tid()
    node = slave_nodes[s]
    p = x0[node] + u[node]
    count = int(0)
    for f in range(face_count):
        if wp.length(centroids[f] - p) <= radius and not face_has_node(faces[f], node):
            if count < CANDIDATES_MAX:
                candidates[s, count] = f
            count += 1
    if count > CANDIDATES_MAX:
        wp.atomic_add(istats, ISTAT_OVERFLOW, 1)
        count = CANDIDATES_MAX
    candidate_count[s] = count


@wp.func
def overclosure_allowance(s: int, reference_penetration: wp.float32, tolerance_length: wp.array(dtype=wp.float32),
                          overclosure_steps: wp.float32, clock: wp.array(dtype=wp.float64),
                          overclosure: wp.array(dtype=wp.float32)) -> wp.float32:
    """Penetration still tolerated at this step (DESIGN §1.8): the reference configuration's overclosure (u = 0 at
    t = 0, recorded on the first step), removed linearly over ``overclosure_steps`` increments, not in one jolt."""
    step = wp.float32(clock[CLOCK_STEP])
    if step == wp.float32(0.0):
        overclosure[s] = wp.max(reference_penetration - tolerance_length[s] * wp.float32(1e-6), 0.0)
    return overclosure[s] * wp.max(1.0 - step / overclosure_steps, 0.0)


@wp.kernel
def predict_crack_contact(
    # Model:
    slave_nodes: wp.array(dtype=wp.int32),
    faces: wp.array(dtype=wp.vec4i),
    face_is_quad: wp.array(dtype=wp.int32),
    x0: wp.array(dtype=wp.vec3),
    mass: wp.array(dtype=wp.float32),
    bc_mask: wp.array(dtype=wp.int32),
    tolerance_length: wp.array(dtype=wp.float32),
    overclosure_steps: wp.float32,
    clock: wp.array(dtype=wp.float64),
    # Data in:
    u_pred: wp.array(dtype=wp.vec3),
    candidates: wp.array2d(dtype=wp.int32),
    candidate_count: wp.array(dtype=wp.int32),
    u_at_build: wp.array(dtype=wp.vec3),
    centroids: wp.array(dtype=wp.vec3),
    face_reach: wp.array(dtype=wp.float32),
    # Data in/out:
    overclosure: wp.array(dtype=wp.float32),
    c_slot: wp.array(dtype=wp.int32),
    # Out:
    c_face: wp.array(dtype=wp.vec4i),
    c_weight: wp.array(dtype=wp.vec4),
    c_normal: wp.array(dtype=wp.vec3),
    c_gap: wp.array(dtype=wp.float32),
    c_w: wp.array(dtype=wp.float32),
    c_lambda: wp.array(dtype=wp.float32),
    c_friction: wp.array(dtype=wp.vec3),
    stats: wp.array(dtype=wp.float32),
    istats: wp.array(dtype=wp.int32),
):
    """DESIGN §1.8 step 2: pair each slave with its closest candidate face in the predicted configuration.

    Writes the projection (master nodes, N_k, normal), the predicted penetration δ (minus the part of an initial
    overclosure still to be removed), and w = 1/m_s + Σ N_k²/m_k.
    """
    s = wp.tid()
    node = slave_nodes[s]
    origin = x0[node]
    p = u_pred[node]  # slave position relative to its own reference position
    wp.atomic_max(stats, STAT_STALE, wp.length(u_pred[node] - u_at_build[s]))
    count = candidate_count[s]
    best = float(1.0e30)
    best_f = int(-1)
    best_face = wp.vec4i(-1, -1, -1, -1)
    best_w = wp.vec4(0.0)
    best_n = wp.vec3(0.0)
    # the last step's partner first: it is almost always the answer, and then the bound below skips the rest
    first = wp.min(wp.max(c_slot[s], 0), wp.max(count - 1, 0))
    for jj in range(count):
        j = jj
        if jj == 0:
            j = first
        elif jj <= first:
            j = jj - 1
        f = candidates[s, j]
        face = faces[f]
        xa = (x0[face[0]] - origin) + u_pred[face[0]]
        xb = (x0[face[1]] - origin) + u_pred[face[1]]
        xc = (x0[face[2]] - origin) + u_pred[face[2]]
        xd = xc
        centre = (xa + xb + xc) / 3.0
        if face_is_quad[f] != 0:
            xd = (x0[face[3]] - origin) + u_pred[face[3]]
            centre = 0.25 * (xa + xb + xc + xd)
        # |x_face − p| ≥ |centre − p| − reach: a face that cannot be closer is not projected (the reach, centre to
        # farthest node in the reference shape, grows by at most the strain: 5 % margin for small strains)
        if wp.length(centre - p) - face_reach[f] > best:
            continue
        w, n = project_on_face(p, xa, xb, xc, xd, face_is_quad[f])
        x_m = w[0] * xa + w[1] * xb + w[2] * xc + w[3] * xd
        d = wp.length(x_m - p)
        if d < best or (d == best and f < best_f):  # ties go to the lower face index, as in brute force
            best = d
            best_f = f
            c_slot[s] = j
            best_face = face
            if face_is_quad[f] == 0:
                best_face = wp.vec4i(face[0], face[1], face[2], -1)
            best_w = w
            best_n = n
    c_lambda[s] = 0.0
    c_friction[s] = wp.vec3(0.0)
    c_face[s] = best_face
    if best_face[0] < 0:
        c_gap[s] = -1.0e30
        c_w[s] = 0.0
        return
    wp.atomic_add(istats, ISTAT_PAIRED, 1)
    x_m = face_point(best_face, best_w, x0, u_pred, origin)
    delta = wp.dot(x_m - p, best_n)  # E5: > 0 is penetration
    x_ref = wp.vec3(0.0)
    for k in range(4):
        if best_face[k] >= 0:
            x_ref += best_w[k] * (x0[best_face[k]] - origin)
    allowed = overclosure_allowance(s, wp.dot(x_ref, best_n), tolerance_length, overclosure_steps, clock,
                                    overclosure)
    delta = delta - allowed
    w_eff = constraint_inverse_mass(node, best_face, best_w, best_n, mass, bc_mask)
    c_weight[s] = best_w
    c_normal[s] = best_n
    c_gap[s] = allowed  # the allowance is kept here; the iterations measure the gap afresh
    c_w[s] = w_eff
    if delta > 0.0:
        wp.atomic_add(istats, ISTAT_ACTIVE, 1)
        wp.atomic_max(stats, STAT_MAX_PENETRATION, delta)


@wp.func
def corrected_displacement(node: int, u_pred: wp.array(dtype=wp.vec3), force: wp.array(dtype=wp.vec3),
                           mass: wp.array(dtype=wp.float32), bc_mask: wp.array(dtype=wp.int32),
                           tau: wp.float32) -> wp.vec3:
    """u_{n+1} = u*_{n+1} + τ f_c / m (E10 with E3–E4)."""
    return u_pred[node] + tau * wp.cw_mul(inverse_mass(node, mass, bc_mask), force[node])


@wp.kernel
def correct_crack_contact_normal(
    # Model:
    slave_nodes: wp.array(dtype=wp.int32),
    x0: wp.array(dtype=wp.vec3),
    mass: wp.array(dtype=wp.float32),
    bc_mask: wp.array(dtype=wp.int32),
    tolerance_length: wp.array(dtype=wp.float32),
    partition: wp.float32,
    c_partner: wp.array(dtype=wp.int32),
    mirror_lambda: wp.array(dtype=wp.float32),
    clock: wp.array(dtype=wp.float64),
    # Data in:
    u_pred: wp.array(dtype=wp.vec3),
    force_n: wp.array(dtype=wp.vec3),
    c_face: wp.array(dtype=wp.vec4i),
    c_weight: wp.array(dtype=wp.vec4),
    c_normal: wp.array(dtype=wp.vec3),
    c_gap: wp.array(dtype=wp.float32),
    c_w: wp.array(dtype=wp.float32),
    # Data in/out:
    c_lambda: wp.array(dtype=wp.float32),
    # Out:
    dforce: wp.array(dtype=wp.vec3),
    stats: wp.array(dtype=wp.float32),
):
    """DESIGN §1.8 step 3, one projected-Jacobi pass: λ ← max(0, λ + p δ/(τ w)) (p the partition) from the current
    corrected configuration; the change is applied to the slave (+n) and the master nodes (−N_k n)."""
    s = wp.tid()
    face = c_face[s]
    if face[0] == -1 or c_w[s] == 0.0:  # no partner (−2 is a rigid plane: no master nodes)
        return
    tau = step_factors(clock)[1]
    node = slave_nodes[s]
    origin = x0[node]
    w = c_weight[s]
    n = c_normal[s]
    x_s = corrected_displacement(node, u_pred, force_n, mass, bc_mask, tau)
    x_m = wp.vec3(0.0)
    for k in range(4):
        if face[k] >= 0:
            x_m += w[k] * ((x0[face[k]] - origin) + corrected_displacement(face[k], u_pred, force_n, mass, bc_mask,
                                                                           tau))
    delta = wp.dot(x_m - x_s, n) - c_gap[s]
    lam_old = c_lambda[s]
    # residual: penetration, or opening while still pushing (adhesion), relative to the local tolerance length
    residual = wp.max(delta, 0.0)
    if lam_old > 0.0:
        residual = wp.abs(delta)
    wp.atomic_max(stats, STAT_MAX_GAP, residual / tolerance_length[s])
    wp.atomic_max(stats, STAT_RESIDUAL, wp.max(delta, 0.0))
    share = constraint_partition(s, partition, c_partner, mirror_lambda)
    lam = wp.max(lam_old + share * delta / (tau * c_w[s]), 0.0)
    dlam = lam - lam_old
    if dlam == 0.0:
        return
    c_lambda[s] = lam
    f = dlam * n
    wp.atomic_add(dforce, node, f)
    for k in range(4):
        if face[k] >= 0:
            wp.atomic_add(dforce, face[k], -w[k] * f)


@wp.kernel
def correct_crack_contact_friction(
    # Model:
    slave_nodes: wp.array(dtype=wp.int32),
    mass: wp.array(dtype=wp.float32),
    bc_mask: wp.array(dtype=wp.int32),
    mu: wp.float32,
    partition: wp.float32,
    c_partner: wp.array(dtype=wp.int32),
    mirror_lambda: wp.array(dtype=wp.float32),
    clock: wp.array(dtype=wp.float64),
    # Data in:
    v_pred: wp.array(dtype=wp.vec3),
    force_n: wp.array(dtype=wp.vec3),
    force_t: wp.array(dtype=wp.vec3),
    c_face: wp.array(dtype=wp.vec4i),
    c_weight: wp.array(dtype=wp.vec4),
    c_normal: wp.array(dtype=wp.vec3),
    c_w: wp.array(dtype=wp.float32),
    c_lambda: wp.array(dtype=wp.float32),
    # Data in/out:
    c_friction: wp.array(dtype=wp.vec3),
    # Out:
    dforce: wp.array(dtype=wp.vec3),
):
    """DESIGN §1.8 step 4 (E7, E9): the sticking force f_T = −m_eff v_T / h that stops the relative tangential
    velocity, capped at μ λ (slip along −v_T); no friction without a compressive normal force."""
    s = wp.tid()
    face = c_face[s]
    if face[0] == -1 or c_w[s] == 0.0:
        return
    h = step_factors(clock)[0]
    node = slave_nodes[s]
    w = c_weight[s]
    n = c_normal[s]
    v_s = v_pred[node] + h * wp.cw_mul(inverse_mass(node, mass, bc_mask), force_n[node] + force_t[node])
    v_m = wp.vec3(0.0)
    for k in range(4):
        if face[k] >= 0:
            m = face[k]
            v_m += w[k] * (v_pred[m] + h * wp.cw_mul(inverse_mass(m, mass, bc_mask), force_n[m] + force_t[m]))
    v_rel = v_s - v_m
    v_t = v_rel - wp.dot(v_rel, n) * n
    speed = wp.length(v_t)
    f_old = c_friction[s]
    f_new = f_old
    if speed > 0.0:
        e = v_t / speed
        w_t = constraint_inverse_mass(node, face, w, e, mass, bc_mask)
        if w_t > 0.0:
            share = constraint_partition(s, partition, c_partner, mirror_lambda)
            f_new = f_old - (share * speed / (h * w_t)) * e
    cap = mu * c_lambda[s]
    mag = wp.length(f_new)
    if mag > cap:
        if mag > 0.0:
            f_new = f_new * (cap / mag)
    df = f_new - f_old
    c_friction[s] = f_new
    wp.atomic_add(dforce, node, df)
    for k in range(4):
        if face[k] >= 0:
            wp.atomic_add(dforce, face[k], -w[k] * df)


@wp.kernel
def accumulate_contact_force(
    contact_nodes: wp.array(dtype=wp.int32),
    dforce: wp.array(dtype=wp.vec3),
    force: wp.array(dtype=wp.vec3),
):
    """force += dforce (the Jacobi update), dforce = 0."""
    i = contact_nodes[wp.tid()]
    force[i] = force[i] + dforce[i]
    dforce[i] = wp.vec3(0.0)


@wp.kernel
def apply_contact_correction(
    # Model:
    contact_nodes: wp.array(dtype=wp.int32),
    mass: wp.array(dtype=wp.float32),
    bc_mask: wp.array(dtype=wp.int32),
    clock: wp.array(dtype=wp.float64),
    energy_on: int,
    # Data in:
    f_ext_n: wp.array(dtype=wp.vec3),
    f_damp_n: wp.array(dtype=wp.vec3),
    # Data in/out:
    force_n: wp.array(dtype=wp.vec3),
    force_t: wp.array(dtype=wp.vec3),
    a: wp.array(dtype=wp.vec3),
    v_half: wp.array(dtype=wp.vec3),
    u: wp.array(dtype=wp.vec3),
    w_ext: wp.array(dtype=wp.float64),
    w_damp: wp.array(dtype=wp.float64),
    w_contact: wp.array(dtype=wp.float64),
    w_friction: wp.array(dtype=wp.float64),
    energy_out: wp.array(dtype=wp.float64),
):
    """DESIGN §1.8 step 5 (E10): a_n = a*_n + f_c/m, then v_{n+½}, u_{n+1} from E3–E4; contact and friction work
    over ½(u_{n+1} − u_{n−1}) like every other force, and the predictor's energy terms brought up to date."""
    i = contact_nodes[wp.tid()]
    fn = force_n[i]
    ft = force_t[i]
    force_n[i] = wp.vec3(0.0)
    force_t[i] = wp.vec3(0.0)
    inv_m = inverse_mass(i, mass, bc_mask)
    hs = step_factors(clock)
    h = hs[0]
    dt_next = wp.float32(clock[CLOCK_DT_NEXT])
    dt_prev = wp.float32(clock[CLOCK_DT_PREV])
    if dt_prev == wp.float32(0.0):
        dt_prev = dt_next
    da = wp.cw_mul(inv_m, fn + ft)
    v_pred = v_half[i]
    v_old = v_pred - h * a[i]
    dv = h * da
    v_new = v_pred + dv
    a[i] = a[i] + da
    v_half[i] = v_new
    u[i] = u[i] + dt_next * dv
    du_before = wp.float32(0.5) * dt_prev * v_old
    du = du_before + wp.float32(0.5) * dt_next * v_new
    half_ddu = wp.float32(0.5) * dt_next * dv
    if energy_on != 0:
        m = mass[i]
        wp.atomic_add(energy_out, E_KINETIC, wp.float64(wp.float32(0.5) * m * wp.dot(v_old, dv)))
        wp.atomic_add(energy_out, W_CONTACT, -(w_contact[i] + wp.float64(wp.dot(fn, du_before))))
        wp.atomic_add(energy_out, W_FRICTION, -(w_friction[i] + wp.float64(wp.dot(ft, du_before))))
    w_ext[i] = w_ext[i] + wp.float64(wp.dot(f_ext_n[i], half_ddu))
    w_damp[i] = w_damp[i] + wp.float64(wp.dot(f_damp_n[i], half_ddu))
    w_contact[i] = w_contact[i] + wp.float64(wp.dot(fn, du))
    w_friction[i] = w_friction[i] + wp.float64(wp.dot(ft, du))


@wp.kernel
def predict_plane_contact(
    # Model:
    slave_nodes: wp.array(dtype=wp.int32),
    x0: wp.array(dtype=wp.vec3),
    mass: wp.array(dtype=wp.float32),
    bc_mask: wp.array(dtype=wp.int32),
    plane_point: wp.vec3,
    plane_normal: wp.vec3,
    tolerance_length: wp.array(dtype=wp.float32),
    overclosure_steps: wp.float32,
    clock: wp.array(dtype=wp.float64),
    # Data in:
    u_pred: wp.array(dtype=wp.vec3),
    # Data in/out:
    overclosure: wp.array(dtype=wp.float32),
    # Out:
    c_face: wp.array(dtype=wp.vec4i),
    c_weight: wp.array(dtype=wp.vec4),
    c_normal: wp.array(dtype=wp.vec3),
    c_gap: wp.array(dtype=wp.float32),
    c_w: wp.array(dtype=wp.float32),
    c_lambda: wp.array(dtype=wp.float32),
    c_friction: wp.array(dtype=wp.vec3),
    stats: wp.array(dtype=wp.float32),
    istats: wp.array(dtype=wp.int32),
):
    """A rigid analytical plane as master: δ = (x_0 − x_s)·n, n its outward normal; w = 1/m_s (E8).

    The master 'face' has no nodes; the constraint stores the plane offset so that the shared normal pass works:
    c_gap = allowance − (x_0 − X_s)·n, i.e. δ = −(u_s·n) − c_gap.
    """
    s = wp.tid()
    node = slave_nodes[s]
    c_lambda[s] = 0.0
    c_friction[s] = wp.vec3(0.0)
    c_face[s] = wp.vec4i(-2, -1, -1, -1)
    c_weight[s] = wp.vec4(0.0)
    c_normal[s] = plane_normal
    offset = wp.dot(plane_point - x0[node], plane_normal)
    delta = offset - wp.dot(u_pred[node], plane_normal)
    allowed = overclosure_allowance(s, offset, tolerance_length, overclosure_steps, clock, overclosure)
    delta = delta - allowed
    c_gap[s] = allowed - offset
    c_w[s] = directional_inverse_mass(node, plane_normal, mass, bc_mask)
    wp.atomic_add(istats, ISTAT_PAIRED, 1)
    if delta > 0.0:
        wp.atomic_add(istats, ISTAT_ACTIVE, 1)
        wp.atomic_max(stats, STAT_MAX_PENETRATION, delta)


@wp.kernel
def eval_penalty_contact_force(
    # Model:
    slave_nodes: wp.array(dtype=wp.int32),
    x0: wp.array(dtype=wp.vec3),
    penalty: wp.float32,
    partition: wp.float32,
    energy_on: int,
    # Data in:
    u: wp.array(dtype=wp.vec3),
    c_face: wp.array(dtype=wp.vec4i),
    c_weight: wp.array(dtype=wp.vec4),
    c_normal: wp.array(dtype=wp.vec3),
    c_gap: wp.array(dtype=wp.float32),
    # Out:
    f_contact: wp.array(dtype=wp.vec3),
    c_lambda: wp.array(dtype=wp.float32),
    stats: wp.array(dtype=wp.float32),
):
    """DESIGN §1.10 (comparison only): f_N = k_p δ from the current configuration u_n, applied like an external
    force; it adds stiffness, so it lowers the stable step."""
    s = wp.tid()
    face = c_face[s]
    if face[0] == -1:
        return
    node = slave_nodes[s]
    origin = x0[node]
    w = c_weight[s]
    n = c_normal[s]
    x_m = wp.vec3(0.0)
    for k in range(4):
        if face[k] >= 0:
            x_m += w[k] * ((x0[face[k]] - origin) + u[face[k]])
    delta = wp.dot(x_m - u[node], n) - c_gap[s]
    if delta <= 0.0:
        c_lambda[s] = 0.0
        return
    lam = partition * penalty * delta
    c_lambda[s] = lam
    wp.atomic_add(stats, STAT_NORMAL_FORCE, lam)
    f = lam * n
    wp.atomic_add(f_contact, node, f)
    for k in range(4):
        if face[k] >= 0:
            wp.atomic_add(f_contact, face[k], -w[k] * f)


@wp.kernel
def sum_contact_forces(
    c_lambda: wp.array(dtype=wp.float32),
    c_friction: wp.array(dtype=wp.vec3),
    stats: wp.array(dtype=wp.float32),
):
    """Σ λ and Σ |f_T| over the constraints of one direction (outputs on sampling steps)."""
    s = wp.tid()
    wp.atomic_add(stats, STAT_NORMAL_FORCE, c_lambda[s])
    wp.atomic_add(stats, STAT_FRICTION_FORCE, wp.length(c_friction[s]))


@wp.kernel
def gather_crack_opening(
    # Model:
    points: wp.array(dtype=wp.int32),
    slave_nodes: wp.array(dtype=wp.int32),
    x0: wp.array(dtype=wp.vec3),
    # Data in:
    u: wp.array(dtype=wp.vec3),
    c_face: wp.array(dtype=wp.vec4i),
    c_weight: wp.array(dtype=wp.vec4),
    c_normal: wp.array(dtype=wp.vec3),
    c_gap: wp.array(dtype=wp.float32),
    # Out:
    out: wp.array2d(dtype=wp.float32),
):
    """Crack opening −δ (normal gap, > 0 open) and sliding |(u_s − u_m)_T| at chosen slaves [m]."""
    k = wp.tid()
    s = points[k]
    face = c_face[s]
    if face[0] == -1:
        out[k, 0] = wp.nan
        out[k, 1] = wp.nan
        return
    node = slave_nodes[s]
    origin = x0[node]
    w = c_weight[s]
    n = c_normal[s]
    x_m = wp.vec3(0.0)
    u_m = wp.vec3(0.0)
    for j in range(4):
        if face[j] >= 0:
            x_m += w[j] * ((x0[face[j]] - origin) + u[face[j]])
            u_m += w[j] * u[face[j]]
    out[k, 0] = c_gap[s] - wp.dot(x_m - u[node], n)
    rel = u[node] - u_m
    out[k, 1] = wp.length(rel - wp.dot(rel, n) * n)


@wp.kernel
def reset_contact_stats(stats: wp.array(dtype=wp.float32), istats: wp.array(dtype=wp.int32)):
    """Zero the statistics of one phase (one launch instead of two memsets)."""
    i = wp.tid()
    if i < STAT_SLOTS:
        stats[i] = 0.0
    if i < ISTAT_SLOTS:
        istats[i] = 0


@wp.kernel
def reset_contact_residual(stats: wp.array(dtype=wp.float32)):
    """Zero the residual slots before a normal-correction pass."""
    stats[STAT_MAX_GAP] = 0.0
    stats[STAT_RESIDUAL] = 0.0


@wp.kernel
def find_mirror_constraints(
    # Model:
    slave_nodes: wp.array(dtype=wp.int32),
    other_slave_index: wp.array(dtype=wp.int32),
    # Data in:
    c_face: wp.array(dtype=wp.vec4i),
    c_weight: wp.array(dtype=wp.vec4),
    other_face: wp.array(dtype=wp.vec4i),
    # Out:
    c_partner: wp.array(dtype=wp.int32),
):
    """Balanced weighting (DESIGN §1.8 step 3): the mirror of a constraint is the other face's constraint on its
    closest master node, if that one is paired back onto a face holding this slave (−1: none)."""
    s = wp.tid()
    c_partner[s] = -1
    face = c_face[s]
    if face[0] < 0:
        return
    w = c_weight[s]
    k_max = int(0)
    for k in range(1, 4):
        if face[k] >= 0 and w[k] > w[k_max]:
            k_max = k
    partner = other_slave_index[face[k_max]]
    if partner < 0:
        return
    if face_has_node(other_face[partner], slave_nodes[s]):
        c_partner[s] = partner


@wp.func
def constraint_partition(s: int, base: wp.float32, c_partner: wp.array(dtype=wp.int32),
                         mirror_lambda: wp.array(dtype=wp.float32)) -> wp.float32:
    """The share of the correction this constraint applies: ``base`` (½ balanced) while its mirror also pushes,
    all of it otherwise — the average of the two faces' corrections then closes the gap either way."""
    partner = c_partner[s]
    if partner >= 0:
        if mirror_lambda[partner] > 0.0:
            return base
    return wp.float32(1.0)
