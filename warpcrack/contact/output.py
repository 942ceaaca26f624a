"""Launchers of the contact output kernels (``kernels/contact_output.py``): force resultants and crack gaps."""

from __future__ import annotations

import warp as wp

from ..kernels import contact_output as ko


def sum_contact_forces(system, sums_out, record: bool = False):
    """Σ λ and Σ |f_T| over all constraints into ``sums_out`` (statistics slots, zeroed by the caller)."""
    return wp.launch(ko.sum_contact_forces, dim=system.constraint_count, inputs=[system.c_lambda, system.c_friction],
                     outputs=[sums_out], device=system.model.device, record_cmd=record)


def gather_crack_opening(system, state, points, gaps_out) -> None:
    """(opening, sliding) [m] of the constraints ``points`` into ``gaps_out`` (shape [len(points), 2])."""
    s = system
    wp.launch(ko.gather_crack_opening, dim=points.shape[0],
              inputs=[points, s.slave_node, s.model.x0, state.u, s.c_face, s.c_weight, s.c_normal, s.c_gap],
              outputs=[gaps_out], device=s.model.device)
