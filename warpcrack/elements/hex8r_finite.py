"""hex8r, kinematics ``finite``: the one-point hexahedron in total Lagrangian St Venant–Kirchhoff form with the
Flanagan–Belytschko hourglass control of the reference shape (PHYSICS §1.16), evaluated by
``warpcrack.kernels.finite_strain``; its launcher is here.

Everything the builder, modal analysis and the stable step need is hex8r's: the same shape data (mean gradient,
hourglass vectors and coefficient, Lamé constants or D, bulk-viscosity coefficient) on the same device arrays, and
K_e is the small-strain stiffness, the tangent of the finite-strain force about the reference (modal analysis and the
implicit solver are linearised there).
"""

from __future__ import annotations

import warp as wp

from ..kernels.finite_strain import eval_hex8r_finite_force_kernel
from .hex8r import Hex8R, eval_hex8r_internal_force

__all__ = ["Hex8RFinite", "HEX8R_FINITE", "eval_hex8r_finite_force"]


def eval_hex8r_finite_force(model, block, state_in, f_int_out, f_damp_out, energy_out=None) -> wp.Launch:
    """Recorded launch of the finite-strain hex8r force of one block: f_int(u_n) into ``f_int_out``; β 𝔻 Ė, bulk
    viscosity and a viscous hourglass force into ``f_damp_out``; with ``energy_out`` the finite-strain remainder of
    the strain energy and the hourglass energy (``kernels.finite_strain``); hex8r's launcher with the finite kernels."""
    return eval_hex8r_internal_force(model, block, state_in, f_int_out, f_damp_out, energy_out,
                                     kernel_factory=eval_hex8r_finite_force_kernel, compensated=True)


class Hex8RFinite(Hex8R):
    """hex8r for large rotations and moderate strains: F from the reference mean gradient, P = F S(E)."""

    kinematics = "finite"

    def eval_internal_force(self, model, block, state_in, f_int_out, f_damp_out, energy_out=None):
        return eval_hex8r_finite_force(model, block, state_in, f_int_out, f_damp_out, energy_out)


HEX8R_FINITE = Hex8RFinite()
