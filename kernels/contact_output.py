"""Contact outputs on sampling steps: force resultants, crack opening and sliding at chosen slaves."""

import warp as wp

from . import MODULE_OPTIONS
from .contact_kinematic import STAT_FRICTION_FORCE, STAT_NORMAL_FORCE
from .faces import face_point, face_values, interpolate

wp.set_module_options(MODULE_OPTIONS)


@wp.kernel
def sum_contact_forces(
    # In:
    c_lambda_in: wp.array(dtype=wp.float32),
    c_friction_in: wp.array(dtype=wp.vec3),
    # Out:
    sums_out: wp.array(dtype=wp.float32),
):
    """Σ λ and Σ |f_T| over the constraints (dim = constraint count), into the STAT_NORMAL_FORCE and
    STAT_FRICTION_FORCE slots."""
    c = wp.tid()
    wp.atomic_add(sums_out, STAT_NORMAL_FORCE, c_lambda_in[c])
    wp.atomic_add(sums_out, STAT_FRICTION_FORCE, wp.length(c_friction_in[c]))


@wp.kernel
def gather_crack_opening(
    # Model:
    points: wp.array(dtype=wp.int32),
    slave_node: wp.array(dtype=wp.int32),
    x0: wp.array(dtype=wp.vec3),
    # In:
    u_in: wp.array(dtype=wp.vec3),
    c_face_in: wp.array(dtype=wp.vec4i),
    c_weight_in: wp.array(dtype=wp.vec4),
    c_normal_in: wp.array(dtype=wp.vec3),
    c_gap_in: wp.array(dtype=wp.float32),
    # Out:
    gaps_out: wp.array2d(dtype=wp.float32),
):
    """Crack opening −δ (normal gap, > 0 open) and sliding |(u_s − u_m)_T| [m] at chosen constraints ``points``."""
    k = wp.tid()
    c = points[k]
    face = c_face_in[c]
    if face[0] == -1:
        gaps_out[k, 0] = wp.nan
        gaps_out[k, 1] = wp.nan
        return
    node = slave_node[c]
    w = c_weight_in[c]
    n = c_normal_in[c]
    x_m = face_point(face, w, x0[node], x0, u_in)
    u_m = wp.vec3(0.0)
    if face[0] >= 0:  # a rigid plane does not move
        ua, ub, uc, ud = face_values(face, u_in)
        u_m = interpolate(face, w, ua, ub, uc, ud)
    gaps_out[k, 0] = c_gap_in[c] - wp.dot(x_m - u_in[node], n)
    rel = u_in[node] - u_m
    gaps_out[k, 1] = wp.length(rel - wp.dot(rel, n) * n)
