"""Penalty contact (PHYSICS §1.10, kept for comparison only): f_N = k_p δ from the current configuration u_n."""

import warp as wp

from . import MODULE_OPTIONS
from .contact_kinematic import STAT_NORMAL_FORCE
from .faces import face_point, scatter

wp.set_module_options(MODULE_OPTIONS)


@wp.kernel
def eval_penalty_contact_force(
    # Model:
    first: int,
    penalty: wp.float32,
    partition: wp.float32,
    slave_node: wp.array(dtype=wp.int32),
    x0: wp.array(dtype=wp.vec3),
    # In:
    u_in: wp.array(dtype=wp.vec3),
    c_face_in: wp.array(dtype=wp.vec4i),
    c_weight_in: wp.array(dtype=wp.vec4),
    c_normal_in: wp.array(dtype=wp.vec3),
    c_gap_in: wp.array(dtype=wp.float32),
    # Out:
    f_contact_out: wp.array(dtype=wp.vec3),
    c_lambda_out: wp.array(dtype=wp.float32),
    stats_out: wp.array(dtype=wp.float32),
):
    """The penalty force of the constraints first … of one direction (dim = its count), added to f_contact and
    applied like an external force; it adds stiffness, so it lowers the stable step."""
    c = first + wp.tid()
    face = c_face_in[c]
    if face[0] == -1:
        return
    node = slave_node[c]
    n = c_normal_in[c]
    x_m = face_point(face, c_weight_in[c], x0[node], x0, u_in)
    delta = wp.dot(x_m - u_in[node], n) - c_gap_in[c]
    if delta <= 0.0:
        c_lambda_out[c] = 0.0
        return
    lam = partition * penalty * delta
    c_lambda_out[c] = lam
    wp.atomic_add(stats_out, STAT_NORMAL_FORCE, lam)
    scatter(node, face, c_weight_in[c], lam * n, f_contact_out)
