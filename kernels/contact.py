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
STAT_STEP_SLOTS = 6  # the slots above are reset every increment; the ones below only by the host (captured runs)
STAT_STALE_RUN = wp.constant(6)  # largest STAT_STALE over a captured run of increments [m]
STAT_RESIDUAL_RUN = wp.constant(7)  # largest residual penetration over a captured run [m]
STAT_SLOTS = 8

ISTAT_ACTIVE = wp.constant(0)  # constraints with δ > 0 or λ > 0
ISTAT_OVERFLOW = wp.constant(1)  # slaves whose candidate list overflowed
ISTAT_PAIRED = wp.constant(2)  # slaves with at least one candidate face
ISTAT_REBUILD = wp.constant(3)  # the one-launch increment stopped: the candidates are stale (see contact_increment)
ISTAT_ITERATIONS = wp.constant(4)  # normal passes the one-launch increment used
ISTAT_NONCONVERGED = wp.constant(5)  # 1: the one-launch increment stopped at the iteration cap
ISTAT_STEP_SLOTS = 6
ISTAT_NONCONVERGED_RUN = wp.constant(6)  # increments of a captured run that stopped at the iteration cap
ISTAT_SLID = wp.constant(7)  # small sliding: slaves found farther than SMALL_SLIDING_LIMIT from their anchor
ISTAT_SLOTS = 8

SMALL_SLIDING_LIMIT = wp.constant(0.2)  # tangential offset from the anchor, relative to the local face size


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
def directional_inverse_mass(node: int, e: wp.vec3, inv_mass: wp.array(dtype=wp.vec3)) -> wp.float32:
    """eᵀ M⁻¹ e of one node for a unit direction e (``inv_mass``: 1/m per dof, 0 on prescribed dofs)."""
    inv = inv_mass[node]
    return e[0] * e[0] * inv[0] + e[1] * e[1] * inv[1] + e[2] * e[2] * inv[2]


@wp.func
def constraint_inverse_mass(node: int, face: wp.vec4i, w: wp.vec4, e: wp.vec3,
                            inv_mass: wp.array(dtype=wp.vec3)) -> wp.float32:
    """w = eᵀ(M_s⁻¹ + Σ_k N_k² M_k⁻¹)e: the inverse effective mass of a slave–face constraint along e."""
    w_eff = directional_inverse_mass(node, e, inv_mass)
    for k in range(4):
        if face[k] >= 0:
            w_eff += w[k] * w[k] * directional_inverse_mass(face[k], e, inv_mass)
    return w_eff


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
    # x(ξ, η) = c0 + c1 ξ + c2 η + c3 ξη, so x_,ξ = c1 + c3 η and x_,η = c2 + c3 ξ
    s = wp.float32(0.25)
    c1 = s * ((x_b - x_a) + (x_c - x_d))
    c2 = s * ((x_d - x_a) + (x_c - x_b))
    c3 = s * ((x_a - x_b) + (x_c - x_d))
    c0 = s * ((x_a + x_b) + (x_c + x_d))
    # start at the face node closest to p: a slave on a node of the master face (conforming cracks: the twin
    # node) is then found in one step, others in two or three
    xi = wp.float32(-1.0)
    eta = wp.float32(-1.0)
    d_best = wp.length_sq(x_a - p)
    dd = wp.length_sq(x_b - p)
    if dd < d_best:
        d_best = dd
        xi = 1.0
        eta = -1.0
    dd = wp.length_sq(x_c - p)
    if dd < d_best:
        d_best = dd
        xi = 1.0
        eta = 1.0
    dd = wp.length_sq(x_d - p)
    if dd < d_best:
        xi = -1.0
        eta = 1.0
    t_xi = c1 + c3 * eta
    t_eta = c2 + c3 * xi
    for it in range(8):
        r = (c0 - p) + c1 * xi + c2 * eta + c3 * (xi * eta)
        a11 = wp.dot(t_xi, t_xi)
        a12 = wp.dot(t_xi, t_eta)
        a22 = wp.dot(t_eta, t_eta)
        b1 = -wp.dot(r, t_xi)
        b2 = -wp.dot(r, t_eta)
        det = a11 * a22 - a12 * a12
        if det <= 0.0:
            break
        inv_det = 1.0 / det
        xi_new = wp.clamp(xi + (b1 * a22 - b2 * a12) * inv_det, -1.0, 1.0)
        eta_new = wp.clamp(eta + (a11 * b2 - a12 * b1) * inv_det, -1.0, 1.0)
        step = wp.abs(xi_new - xi) + wp.abs(eta_new - eta)
        xi = xi_new
        eta = eta_new
        t_xi = c1 + c3 * eta
        t_eta = c2 + c3 * xi
        if step < 1.0e-6:
            break
    w = wp.vec4(s * (1.0 - xi) * (1.0 - eta), s * (1.0 + xi) * (1.0 - eta), s * (1.0 + xi) * (1.0 + eta),
                s * (1.0 - xi) * (1.0 + eta))
    return w, wp.normalize(wp.cross(t_xi, t_eta))


@wp.func
def face_centroid(face: wp.vec4i, x0: wp.array(dtype=wp.vec3), u: wp.array(dtype=wp.vec3)) -> wp.vec3:
    """Current centroid of a face (−1 padded: triangles average three nodes)."""
    c = wp.vec3(0.0)
    count = int(0)
    for k in range(4):
        if face[k] >= 0:
            c += x0[face[k]] + u[face[k]]
            count += 1
    return c / wp.float32(count)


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
    centroids[f] = face_centroid(faces[f], x0, u)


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


DIRECTION_FACES = wp.constant(0)  # master: a face set (a crack face)
DIRECTION_PLANE = wp.constant(1)  # master: a rigid analytical plane


@wp.struct
class ContactDirection:
    """One slave set against one master (DESIGN §2.2 'Contacts'): its fixed data and per-step constraint buffers.

    A constraint s is slave node ``slaves[s]`` against face ``c_face[s]`` (master nodes, −1 padded; −2 marks a rigid
    plane) with shape weights ``c_weight``, unit normal ``c_normal``, gap offset ``c_gap`` (the overclosure still
    tolerated, minus the plane offset for planes), inverse effective mass ``c_w``, normal force ``c_lambda`` [N],
    friction force ``c_friction`` [N] and ``c_partner``, its mirror constraint in the other direction of a
    balanced pair (−1: none).
    """

    kind: int  # DIRECTION_FACES or DIRECTION_PLANE
    small_sliding: int  # 1: pairs fixed after the first increment (ContactSettings.sliding = "small")
    count: int  # slave nodes
    mirror: int  # index of the other direction of a balanced pair in the system's direction array, −1 none
    partition: wp.float32  # ½ balanced, 1 master–slave
    mu: wp.float32
    overclosure_steps: wp.float32
    plane_point: wp.vec3
    plane_normal: wp.vec3
    slaves: wp.array(dtype=wp.int32)
    slave_index: wp.array(dtype=wp.int32)  # node → slave (−1)
    tolerance_length: wp.array(dtype=wp.float32)
    overclosure: wp.array(dtype=wp.float32)
    faces: wp.array(dtype=wp.vec4i)
    face_is_quad: wp.array(dtype=wp.int32)
    face_reach: wp.array(dtype=wp.float32)
    centroids: wp.array(dtype=wp.vec3)  # face centroids at the candidate build (the points of the hash grid)
    face_centre: wp.array(dtype=wp.vec3)  # face centroids in the predicted configuration (this step)
    candidates: wp.array2d(dtype=wp.int32)
    candidate_count: wp.array(dtype=wp.int32)
    u_at_build: wp.array(dtype=wp.vec3)
    c_slot: wp.array(dtype=wp.int32)
    c_face: wp.array(dtype=wp.vec4i)
    c_weight: wp.array(dtype=wp.vec4)
    c_normal: wp.array(dtype=wp.vec3)
    c_gap: wp.array(dtype=wp.float32)
    c_w: wp.array(dtype=wp.float32)
    c_lambda: wp.array(dtype=wp.float32)
    c_friction: wp.array(dtype=wp.vec3)
    c_partner: wp.array(dtype=wp.int32)


@wp.struct
class ContactNodes:
    """The model and state arrays the contact phases read and write, and the system's contact-force buffers.

    ``u``, ``v_half`` and ``a`` hold the predictor's u*, v*, a* until the corrector; ``force_n``, ``force_t`` are the
    normal and friction forces accumulated over the passes, ``dforce`` one pass's change (the Jacobi update);
    ``nodes`` are the nodes any constraint touches.
    """

    x0: wp.array(dtype=wp.vec3)
    mass: wp.array(dtype=wp.float32)
    inv_mass: wp.array(dtype=wp.vec3)  # 1/m per dof, 0 on prescribed dofs (they do not yield to contact)
    clock: wp.array(dtype=wp.float64)
    u: wp.array(dtype=wp.vec3)
    v_half: wp.array(dtype=wp.vec3)
    a: wp.array(dtype=wp.vec3)
    f_ext_n: wp.array(dtype=wp.vec3)
    f_damp_n: wp.array(dtype=wp.vec3)
    w_ext: wp.array(dtype=wp.float64)
    w_damp: wp.array(dtype=wp.float64)
    w_contact: wp.array(dtype=wp.float64)
    w_friction: wp.array(dtype=wp.float64)
    energy: wp.array(dtype=wp.float64)
    nodes: wp.array(dtype=wp.int32)
    force_n: wp.array(dtype=wp.vec3)
    force_t: wp.array(dtype=wp.vec3)
    dforce: wp.array(dtype=wp.vec3)
    stats: wp.array(dtype=wp.float32)
    istats: wp.array(dtype=wp.int32)


@wp.func
def face_nodes(face: wp.vec4i, origin: wp.vec3, g: ContactNodes):
    """Current positions of a face's nodes relative to ``origin`` (reference differences first: exact for coincident
    twins in float32); a triangle repeats its third node."""
    xa = (g.x0[face[0]] - origin) + g.u[face[0]]
    xb = (g.x0[face[1]] - origin) + g.u[face[1]]
    xc = (g.x0[face[2]] - origin) + g.u[face[2]]
    xd = xc
    if face[3] >= 0:
        xd = (g.x0[face[3]] - origin) + g.u[face[3]]
    return xa, xb, xc, xd


@wp.func
def finish_prediction(d: ContactDirection, s: int, g: ContactNodes, node: int, face: wp.vec4i, w: wp.vec4,
                      n: wp.vec3, delta: wp.float32, allowed: wp.float32):
    """Store a paired constraint: N_k, normal, allowance, w = 1/m_s + Σ N_k²/m_k; count it and its penetration."""
    d.c_weight[s] = w
    d.c_normal[s] = n
    d.c_gap[s] = allowed  # the allowance is kept here; the passes measure the gap afresh
    d.c_w[s] = constraint_inverse_mass(node, face, w, n, g.inv_mass)
    wp.atomic_add(g.istats, ISTAT_PAIRED, 1)
    if delta > 0.0:
        wp.atomic_add(g.istats, ISTAT_ACTIVE, 1)
        wp.atomic_max(g.stats, STAT_MAX_PENETRATION, delta)


@wp.func
def predict_anchored_slave(d: ContactDirection, s: int, g: ContactNodes):
    """Small sliding (ABAQUS's SMALL SLIDING contact pairs): slave s keeps the face and the point (N_k) it was
    paired with in the first increment; the gap is measured along that face's current normal at that point.
    A slave found farther than SMALL_SLIDING_LIMIT of its face size from the point is counted in ISTAT_SLID."""
    d.c_lambda[s] = 0.0
    d.c_friction[s] = wp.vec3(0.0)
    face = d.c_face[s]
    if face[0] < 0:
        return  # unpaired in the first increment: stays so
    node = d.slaves[s]
    origin = g.x0[node]
    p = g.u[node]
    w = d.c_weight[s]
    xa, xb, xc, xd = face_nodes(face, origin, g)
    n = wp.vec3(0.0)
    x_m = w[0] * xa + w[1] * xb + w[2] * xc + w[3] * xd
    if face[3] >= 0:
        xi = wp.float32(2.0) * (w[1] + w[2]) - wp.float32(1.0)  # N_k = ¼(1 ± ξ)(1 ± η) → (ξ, η)
        eta = wp.float32(2.0) * (w[2] + w[3]) - wp.float32(1.0)
        q = wp.float32(0.25)
        t_xi = q * ((wp.float32(1.0) - eta) * (xb - xa) + (wp.float32(1.0) + eta) * (xc - xd))
        t_eta = q * ((wp.float32(1.0) - xi) * (xd - xa) + (wp.float32(1.0) + xi) * (xc - xb))
        n = wp.normalize(wp.cross(t_xi, t_eta))
    else:
        n = wp.normalize(wp.cross(xb - xa, xc - xa))
    r = p - x_m
    if wp.length(r - wp.dot(r, n) * n) > SMALL_SLIDING_LIMIT * d.tolerance_length[s]:
        wp.atomic_add(g.istats, ISTAT_SLID, 1)
    allowed = overclosure_allowance(s, wp.float32(0.0), d.tolerance_length, d.overclosure_steps, g.clock,
                                    d.overclosure)
    finish_prediction(d, s, g, node, face, w, n, wp.dot(x_m - p, n) - allowed, allowed)


@wp.func
def predict_face_slave(d: ContactDirection, s: int, g: ContactNodes):
    """DESIGN §1.8 step 2: pair slave s with its closest candidate face in the predicted configuration.

    Writes the projection (master nodes, N_k, normal), the predicted penetration δ (minus the part of an initial
    overclosure still to be removed), and w = 1/m_s + Σ N_k²/m_k. With small sliding only in the first
    increment (later: predict_anchored_slave).
    """
    if d.small_sliding != 0 and g.clock[CLOCK_STEP] > wp.float64(0.0):
        predict_anchored_slave(d, s, g)
        return
    node = d.slaves[s]
    origin = g.x0[node]
    p = g.u[node]  # slave position relative to its own reference position
    wp.atomic_max(g.stats, STAT_STALE, wp.length(g.u[node] - d.u_at_build[s]))
    count = d.candidate_count[s]
    best = float(1.0e30)
    best_f = int(-1)
    best_face = wp.vec4i(-1, -1, -1, -1)
    best_w = wp.vec4(0.0)
    best_n = wp.vec3(0.0)
    best_xm = wp.vec3(0.0)
    # the last step's partner first: it is almost always the answer, and then the bound below skips the rest
    first = wp.min(wp.max(d.c_slot[s], 0), wp.max(count - 1, 0))
    for jj in range(count):
        j = jj
        if jj == 0:
            j = first
        elif jj <= first:
            j = jj - 1
        f = d.candidates[s, j]
        # |x_face − p| ≥ |centre − p| − reach: a face that cannot be closer is not projected (the reach, centre to
        # farthest node in the reference shape, grows by at most the strain: 5 % margin for small strains)
        bound = best + d.face_reach[f]
        if wp.length_sq(d.face_centre[f] - (origin + p)) > bound * bound:  # |centre − p| > best + reach, no sqrt
            continue
        face = d.faces[f]
        quad = d.face_is_quad[f]
        xa, xb, xc, xd = face_nodes(face, origin, g)
        w, n = project_on_face(p, xa, xb, xc, xd, quad)
        x_m = w[0] * xa + w[1] * xb + w[2] * xc + w[3] * xd
        dist = wp.length(x_m - p)
        if dist < best or (dist == best and f < best_f):  # ties go to the lower face index, as in brute force
            best = dist
            best_f = f
            d.c_slot[s] = j
            best_face = face
            if quad == 0:
                best_face = wp.vec4i(face[0], face[1], face[2], -1)
            best_w = w
            best_n = n
            best_xm = x_m
    d.c_lambda[s] = 0.0
    d.c_friction[s] = wp.vec3(0.0)
    d.c_face[s] = best_face
    if best_face[0] < 0:
        d.c_gap[s] = -1.0e30
        d.c_w[s] = 0.0
        return
    delta = wp.dot(best_xm - p, best_n)  # E5: > 0 is penetration
    reference_penetration = wp.float32(0.0)
    if g.clock[CLOCK_STEP] == wp.float64(0.0):  # the overclosure of the reference configuration (u = 0)
        x_ref = wp.vec3(0.0)
        for k in range(4):
            if best_face[k] >= 0:
                x_ref += best_w[k] * (g.x0[best_face[k]] - origin)
        reference_penetration = wp.dot(x_ref, best_n)
    allowed = overclosure_allowance(s, reference_penetration, d.tolerance_length, d.overclosure_steps, g.clock,
                                    d.overclosure)
    delta = delta - allowed
    finish_prediction(d, s, g, node, best_face, best_w, best_n, delta, allowed)


@wp.func
def update_face_centre(d: ContactDirection, f: int, g: ContactNodes):
    """Centroid of master face f in the predicted configuration (for the projection bound of predict_face_slave)."""
    d.face_centre[f] = face_centroid(d.faces[f], g.x0, g.u)


@wp.func
def predict_plane_slave(d: ContactDirection, s: int, g: ContactNodes):
    """A rigid analytical plane as master: δ = (x_0 − x_s)·n, n its outward normal; w = 1/m_s (E8).

    The master 'face' has no nodes; the constraint stores the plane offset so that the shared normal pass works:
    c_gap = allowance − (x_0 − X_s)·n, i.e. δ = −(u_s·n) − c_gap.
    """
    node = d.slaves[s]
    n = d.plane_normal
    d.c_lambda[s] = 0.0
    d.c_friction[s] = wp.vec3(0.0)
    d.c_face[s] = wp.vec4i(-2, -1, -1, -1)
    d.c_weight[s] = wp.vec4(0.0)
    d.c_normal[s] = n
    offset = wp.dot(d.plane_point - g.x0[node], n)
    delta = offset - wp.dot(g.u[node], n)
    allowed = overclosure_allowance(s, offset, d.tolerance_length, d.overclosure_steps, g.clock, d.overclosure)
    delta = delta - allowed
    d.c_gap[s] = allowed - offset
    d.c_w[s] = directional_inverse_mass(node, n, g.inv_mass)
    wp.atomic_add(g.istats, ISTAT_PAIRED, 1)
    if delta > 0.0:
        wp.atomic_add(g.istats, ISTAT_ACTIVE, 1)
        wp.atomic_max(g.stats, STAT_MAX_PENETRATION, delta)


@wp.func
def predict_slave(d: ContactDirection, s: int, g: ContactNodes):
    if d.kind == DIRECTION_PLANE:
        predict_plane_slave(d, s, g)
    else:
        predict_face_slave(d, s, g)


@wp.func
def find_mirror_slave(d: ContactDirection, m: ContactDirection, s: int):
    """Balanced weighting (DESIGN §1.8 step 3): the mirror of a constraint is the other face's constraint on its
    closest master node, if that one is paired back onto a face holding this slave (−1: none)."""
    d.c_partner[s] = -1
    face = d.c_face[s]
    if face[0] < 0:
        return
    w = d.c_weight[s]
    k_max = int(0)
    for k in range(1, 4):
        if face[k] >= 0 and w[k] > w[k_max]:
            k_max = k
    partner = m.slave_index[face[k_max]]
    if partner < 0:
        return
    if face_has_node(m.c_face[partner], d.slaves[s]):
        d.c_partner[s] = partner


@wp.func
def pair_mirror_normals(d: ContactDirection, m: ContactDirection, s: int, g: ContactNodes):
    """Balanced weighting: constraint s and its mirror (when each is the other's) describe the same gap from the two
    faces; they take one normal, the mean of their faces' (n_s − n_p normalised, −n for the mirror). Two faces'
    normals differ by the curvature over an element (0.1° in a bending beam), and two constraints on one node pair
    at such an angle make the Jacobi passes all but stall; with one normal they act as one constraint."""
    p = d.c_partner[s]
    if p < 0:
        return
    if m.c_partner[p] != s:
        return
    n = wp.normalize(d.c_normal[s] - m.c_normal[p])
    d.c_normal[s] = n
    m.c_normal[p] = -n
    node = d.slaves[s]
    d.c_w[s] = constraint_inverse_mass(node, d.c_face[s], d.c_weight[s], n, g.inv_mass)
    m.c_w[p] = constraint_inverse_mass(m.slaves[p], m.c_face[p], m.c_weight[p], -n, g.inv_mass)
    # the predicted gap along the new normal: make sure the passes run if it penetrates now
    face = d.c_face[s]
    origin = g.x0[node]
    xa, xb, xc, xd = face_nodes(face, origin, g)
    w = d.c_weight[s]
    delta = wp.dot(w[0] * xa + w[1] * xb + w[2] * xc + w[3] * xd - g.u[node], n) - d.c_gap[s]
    if delta > 0.0 and g.istats[ISTAT_ACTIVE] == 0:
        g.istats[ISTAT_ACTIVE] = 1


@wp.func
def constraint_partition(d: ContactDirection, m: ContactDirection, s: int) -> wp.float32:
    """The share of the correction this constraint applies: the direction's partition (½ balanced) while its mirror
    also pushes, all of it otherwise — the average of the two faces' corrections then closes the gap either way."""
    partner = d.c_partner[s]
    if partner >= 0:
        if m.c_lambda[partner] > 0.0:
            return d.partition
    return wp.float32(1.0)


@wp.func
def corrected_displacement(node: int, g: ContactNodes, tau: wp.float32) -> wp.vec3:
    """u_{n+1} = u*_{n+1} + τ f_c / m (E10 with E3–E4)."""
    return g.u[node] + tau * wp.cw_mul(g.inv_mass[node], g.force_n[node])


@wp.func
def normal_pass_slave(d: ContactDirection, m: ContactDirection, s: int, g: ContactNodes):
    """DESIGN §1.8 step 3, one projected-Jacobi pass on constraint s: λ ← max(0, λ + p δ/(τ w)) (p the partition)
    from the current corrected configuration; the change goes to the slave (+n) and the master nodes (−N_k n)."""
    face = d.c_face[s]
    if face[0] == -1 or d.c_w[s] == 0.0:  # no partner (−2 is a rigid plane: no master nodes)
        return
    tau = step_factors(g.clock)[1]
    node = d.slaves[s]
    origin = g.x0[node]
    w = d.c_weight[s]
    n = d.c_normal[s]
    x_s = corrected_displacement(node, g, tau)
    x_m = wp.vec3(0.0)
    for k in range(4):
        if face[k] >= 0:
            x_m += w[k] * ((g.x0[face[k]] - origin) + corrected_displacement(face[k], g, tau))
    delta = wp.dot(x_m - x_s, n) - d.c_gap[s]
    lam_old = d.c_lambda[s]
    # residual: penetration, or opening while still pushing (adhesion), relative to the local tolerance length
    residual = wp.max(delta, 0.0)
    if lam_old > 0.0:
        residual = wp.abs(delta)
    wp.atomic_max(g.stats, STAT_MAX_GAP, residual / d.tolerance_length[s])
    wp.atomic_max(g.stats, STAT_RESIDUAL, wp.max(delta, 0.0))
    share = constraint_partition(d, m, s)
    lam = wp.max(lam_old + share * delta / (tau * d.c_w[s]), 0.0)
    dlam = lam - lam_old
    if dlam == 0.0:
        return
    d.c_lambda[s] = lam
    f = dlam * n
    wp.atomic_add(g.dforce, node, f)
    for k in range(4):
        if face[k] >= 0:
            wp.atomic_add(g.dforce, face[k], -w[k] * f)


@wp.func
def friction_pass_slave(d: ContactDirection, m: ContactDirection, s: int, g: ContactNodes):
    """DESIGN §1.8 step 4 (E7, E9): the sticking force f_T = −m_eff v_T / h that stops the relative tangential
    velocity, capped at μ λ (slip along −v_T); no friction without a compressive normal force."""
    face = d.c_face[s]
    if face[0] == -1 or d.c_w[s] == 0.0:
        return
    f_old = d.c_friction[s]
    if d.c_lambda[s] == 0.0 and f_old[0] == 0.0 and f_old[1] == 0.0 and f_old[2] == 0.0:
        return  # no normal force, no friction force: the cap μλ = 0 keeps it so
    h = step_factors(g.clock)[0]
    node = d.slaves[s]
    w = d.c_weight[s]
    n = d.c_normal[s]
    v_s = g.v_half[node] + h * wp.cw_mul(g.inv_mass[node], g.force_n[node] + g.force_t[node])
    v_m = wp.vec3(0.0)
    for k in range(4):
        if face[k] >= 0:
            j = face[k]
            v_m += w[k] * (g.v_half[j] + h * wp.cw_mul(g.inv_mass[j], g.force_n[j] + g.force_t[j]))
    v_rel = v_s - v_m
    v_t = v_rel - wp.dot(v_rel, n) * n
    speed = wp.length(v_t)
    f_new = f_old
    if speed > 0.0:
        e = v_t / speed
        w_t = constraint_inverse_mass(node, face, w, e, g.inv_mass)
        if w_t > 0.0:
            share = constraint_partition(d, m, s)
            f_new = f_old - (share * speed / (h * w_t)) * e
    cap = d.mu * d.c_lambda[s]
    mag = wp.length(f_new)
    if mag > cap:
        if mag > 0.0:
            f_new = f_new * (cap / mag)
    df = f_new - f_old
    d.c_friction[s] = f_new
    wp.atomic_add(g.dforce, node, df)
    for k in range(4):
        if face[k] >= 0:
            wp.atomic_add(g.dforce, face[k], -w[k] * df)


@wp.func
def accumulate_node(i: int, dforce: wp.array(dtype=wp.vec3), force: wp.array(dtype=wp.vec3)):
    """force += dforce (the Jacobi update), dforce = 0."""
    force[i] = force[i] + dforce[i]
    dforce[i] = wp.vec3(0.0)


@wp.func
def apply_node(i: int, g: ContactNodes, energy_on: int):
    """DESIGN §1.8 step 5 (E10): a_n = a*_n + f_c/m, then v_{n+½}, u_{n+1} from E3–E4; contact and friction work
    over ½(u_{n+1} − u_{n−1}) like every other force, and the predictor's energy terms brought up to date."""
    fn = g.force_n[i]
    ft = g.force_t[i]
    if energy_on == 0 and wp.length_sq(fn) == 0.0 and wp.length_sq(ft) == 0.0:
        return  # nothing to correct, and the work terms would add zeros
    g.force_n[i] = wp.vec3(0.0)
    g.force_t[i] = wp.vec3(0.0)
    inv_m = g.inv_mass[i]
    h = step_factors(g.clock)[0]
    dt_next = wp.float32(g.clock[CLOCK_DT_NEXT])
    dt_prev = wp.float32(g.clock[CLOCK_DT_PREV])
    if dt_prev == wp.float32(0.0):
        dt_prev = dt_next
    da = wp.cw_mul(inv_m, fn + ft)
    v_pred = g.v_half[i]
    v_old = v_pred - h * g.a[i]
    dv = h * da
    v_new = v_pred + dv
    g.a[i] = g.a[i] + da
    g.v_half[i] = v_new
    g.u[i] = g.u[i] + dt_next * dv
    du_before = wp.float32(0.5) * dt_prev * v_old
    du = du_before + wp.float32(0.5) * dt_next * v_new
    half_ddu = wp.float32(0.5) * dt_next * dv
    if energy_on != 0:
        m = g.mass[i]
        wp.atomic_add(g.energy, E_KINETIC, wp.float64(wp.float32(0.5) * m * wp.dot(v_old, dv)))
        wp.atomic_add(g.energy, W_CONTACT, -(g.w_contact[i] + wp.float64(wp.dot(fn, du_before))))
        wp.atomic_add(g.energy, W_FRICTION, -(g.w_friction[i] + wp.float64(wp.dot(ft, du_before))))
    g.w_ext[i] = g.w_ext[i] + wp.float64(wp.dot(g.f_ext_n[i], half_ddu))
    g.w_damp[i] = g.w_damp[i] + wp.float64(wp.dot(g.f_damp_n[i], half_ddu))
    g.w_contact[i] = g.w_contact[i] + wp.float64(wp.dot(fn, du))
    g.w_friction[i] = g.w_friction[i] + wp.float64(wp.dot(ft, du))


@wp.func
def reset_stats(g: ContactNodes, i: int):
    """Zero the per-increment statistics (not the captured-run ones)."""
    if i < STAT_STEP_SLOTS:
        g.stats[i] = 0.0
    if i < ISTAT_STEP_SLOTS:
        g.istats[i] = 0


# --- one launch per phase (the device path: each pass is a parallel launch over the constraints) -------------------
@wp.kernel
def reset_contact_stats(g: ContactNodes):
    """Zero the statistics of one phase (one launch instead of two memsets); dim = max(STAT_STEP_SLOTS,
    ISTAT_STEP_SLOTS)."""
    reset_stats(g, wp.tid())


@wp.kernel
def reset_contact_residual(g: ContactNodes):
    """Zero the residual slots before a normal-correction pass."""
    g.stats[STAT_MAX_GAP] = 0.0
    g.stats[STAT_RESIDUAL] = 0.0


@wp.kernel
def eval_contact_face_centres(d: ContactDirection, g: ContactNodes):
    update_face_centre(d, wp.tid(), g)


@wp.kernel
def predict_contact(d: ContactDirection, g: ContactNodes):
    predict_slave(d, wp.tid(), g)


@wp.kernel
def find_mirror_constraints(d: ContactDirection, m: ContactDirection):
    find_mirror_slave(d, m, wp.tid())


@wp.kernel
def pair_contact_normals(d: ContactDirection, m: ContactDirection, g: ContactNodes):
    pair_mirror_normals(d, m, wp.tid(), g)


@wp.kernel
def correct_contact_normal(d: ContactDirection, m: ContactDirection, g: ContactNodes):
    normal_pass_slave(d, m, wp.tid(), g)


@wp.kernel
def correct_contact_friction(d: ContactDirection, m: ContactDirection, g: ContactNodes):
    friction_pass_slave(d, m, wp.tid(), g)


@wp.kernel
def accumulate_contact_force(g: ContactNodes, tangential: int):
    """Jacobi update of the normal (``tangential`` = 0) or friction force on every contact node."""
    i = g.nodes[wp.tid()]
    if tangential != 0:
        accumulate_node(i, g.dforce, g.force_t)
    else:
        accumulate_node(i, g.dforce, g.force_n)


@wp.kernel
def apply_contact_correction(g: ContactNodes, energy_on: int):
    apply_node(g.nodes[wp.tid()], g, energy_on)


# --- the whole increment in one launch (the CPU path: Warp runs a CPU kernel as one serial loop anyway) ------------
@wp.func
def mirror_of(dirs: wp.array(dtype=ContactDirection), k: int) -> ContactDirection:
    m = dirs[k].mirror
    if m < 0:
        m = k
    return dirs[m]


@wp.kernel
def contact_increment(
    dirs: wp.array(dtype=ContactDirection),
    g: ContactNodes,
    half_skin: wp.float32,
    tolerance: wp.float32,
    max_iterations: int,
    friction_passes: int,
    energy_on: int,
    captured: int,
):
    """DESIGN §1.8 steps 2–5 in one launch (dim = 1): the same per-constraint functions, passes and convergence
    test as the launch-per-phase path, in the same order. Stops after the projection with ISTAT_REBUILD set when a
    crack node has moved more than half the search skin since the candidate build (the caller rebuilds the hash
    grid and launches again). Leaves the passes used in ISTAT_ITERATIONS and 1 in ISTAT_NONCONVERGED at the cap.

    ``captured`` = 1 (a run of increments replayed from a graph, no host between them): past half the skin the
    increment goes on with the candidates it has — complete until a node has moved a full skin, the margin the
    rebuild rule keeps — and the run's largest displacement, largest residual and non-converged increments are
    kept in the *_RUN slots for the host to act on after the run."""
    for i in range(wp.max(STAT_STEP_SLOTS, ISTAT_STEP_SLOTS)):
        reset_stats(g, i)
    n_dirs = dirs.shape[0]
    for k in range(n_dirs):
        d = dirs[k]
        if d.kind == DIRECTION_FACES:
            for f in range(d.faces.shape[0]):
                update_face_centre(d, f, g)
        for s in range(d.count):
            predict_slave(d, s, g)
    if captured != 0:
        g.stats[STAT_STALE_RUN] = wp.max(g.stats[STAT_STALE_RUN], g.stats[STAT_STALE])
    elif g.stats[STAT_STALE] > half_skin:
        g.istats[ISTAT_REBUILD] = 1
        return
    for k in range(n_dirs):
        d = dirs[k]
        if d.mirror >= 0:
            m = dirs[d.mirror]
            for s in range(d.count):
                find_mirror_slave(d, m, s)
    for k in range(n_dirs):
        d = dirs[k]
        if d.mirror > k:
            m = dirs[d.mirror]
            for s in range(d.count):
                pair_mirror_normals(d, m, s, g)
    n_nodes = g.nodes.shape[0]
    if g.istats[ISTAT_ACTIVE] == 0:
        if energy_on != 0:  # the work done by contact so far still belongs in the balance
            for j in range(n_nodes):
                apply_node(g.nodes[j], g, energy_on)
        return
    iterations = int(0)
    converged = int(0)
    for it in range(max_iterations + 1):
        g.stats[STAT_MAX_GAP] = 0.0
        g.stats[STAT_RESIDUAL] = 0.0
        for k in range(n_dirs):
            d = dirs[k]
            m = mirror_of(dirs, k)
            for s in range(d.count):
                normal_pass_slave(d, m, s, g)
        for j in range(n_nodes):
            accumulate_node(g.nodes[j], g.dforce, g.force_n)
        if it > 0 and g.stats[STAT_MAX_GAP] <= tolerance:
            converged = 1
            break
        iterations = it + 1
    g.istats[ISTAT_ITERATIONS] = iterations
    g.istats[ISTAT_NONCONVERGED] = 1 - converged
    if captured != 0:
        g.istats[ISTAT_NONCONVERGED_RUN] = g.istats[ISTAT_NONCONVERGED_RUN] + 1 - converged
        g.stats[STAT_RESIDUAL_RUN] = wp.max(g.stats[STAT_RESIDUAL_RUN], g.stats[STAT_RESIDUAL])
    for p in range(friction_passes):
        for k in range(n_dirs):
            d = dirs[k]
            if d.mu > 0.0:
                m = mirror_of(dirs, k)
                for s in range(d.count):
                    friction_pass_slave(d, m, s, g)
        for j in range(n_nodes):
            accumulate_node(g.nodes[j], g.dforce, g.force_t)
    for j in range(n_nodes):
        apply_node(g.nodes[j], g, energy_on)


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
