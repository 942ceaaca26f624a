"""Launcher of the penalty contact kernel (``kernels/contact_penalty.py``, PHYSICS §1.10, comparison only)."""

from __future__ import annotations

import warp as wp

from ..kernels import contact_penalty as kp


def eval_penalty_contact_force(system, direction, state, record: bool = False):
    """f_N = k_p δ(u_n) of one direction's constraints, added to ``state.f_contact``."""
    s = system
    return wp.launch(kp.eval_penalty_contact_force, dim=direction.count,
                     inputs=[direction.first, float(direction.settings.penalty), direction.partition, s.slave_node,
                             s.model.x0, state.u, s.c_face, s.c_weight, s.c_normal, s.c_gap],
                     outputs=[state.f_contact, s.c_lambda, s.stats], device=s.model.device, record_cmd=record)
