"""tet4, kinematics ``finite``: the constant-strain tetrahedron in total Lagrangian St Venant–Kirchhoff form
(constant F; PHYSICS §1.16), evaluated by ``warpcrack.kernels.finite_strain``; its launcher is here.

K_e (modal analysis, the implicit solver, the stable step) is the small-strain Bᵀ D B V, the tangent about the
reference; the force kernel reads the reference gradients, the volume and the material instead of K_e.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import warp as wp

from ..kernels.finite_strain import eval_tet4_finite_force_kernel
from ..kernels.hex8r import mat66
from ..materials import Isotropic
from .tet4 import Tet4

__all__ = ["Tet4Finite", "TET4_FINITE", "Tet4FiniteShapes", "Tet4FiniteArrays", "eval_tet4_finite_force"]


@dataclasses.dataclass
class Tet4FiniteShapes:
    """Host data of a finite-strain tet4 block's S distinct shapes that ``upload`` puts on the device."""

    volume: np.ndarray
    """Reference volume V₀ [m³], shape (S,)."""
    gradient: np.ndarray
    """Reference shape gradients b_I [1/m], shape (S, 4, 3)."""
    wave_speed: float
    """Largest wave speed c_d of the material [m/s]."""


@dataclasses.dataclass
class Tet4FiniteArrays:
    """Device arrays of a finite-strain tet4 block (S distinct shapes)."""

    elem_nodes: wp.array2d
    """Global node ids of each element in VTK order, shape [element_count, 4], int32."""
    elem_shape: wp.array
    """Distinct shape of each element, shape [element_count], int32."""
    shape_b: wp.array2d
    """Reference shape gradients b_I [1/m], shape [S, 4], vec3."""
    shape_volume: wp.array
    """Reference volume V₀ [m³], shape [S], float32."""
    shape_lame: wp.array
    """Lamé constants (λ, μ) [Pa] (isotropic; zeros otherwise), shape [S], vec2."""
    shape_D: wp.array
    """Material stiffness D in global (reference) axes [Pa], Voigt order, shape [S], mat66."""
    shape_bulk: wp.array
    """Bulk-viscosity coefficient b1 ρ c_d L_e [Pa·s] (0 without bulk viscosity), shape [S], float32."""


def eval_tet4_finite_force(model, block, state_in, f_int_out, f_damp_out, energy_out=None) -> wp.Launch:
    """Recorded launch of the finite-strain tet4 force of one block: f_int(u_n), the damping force (β 𝔻 Ė, bulk
    viscosity) and, with ``energy_out``, the finite-strain remainder of the strain energy."""
    a = block.arrays
    kernel = eval_tet4_finite_force_kernel(orthotropic=not block.material.isotropic, beta_damping=model.beta > 0.0,
                                           bulk_viscosity=model.bulk_viscosity > 0.0, energy=energy_out is not None)
    energy = energy_out if energy_out is not None else state_in.energy
    return wp.launch(kernel, dim=block.element_count,
                     inputs=[a.elem_nodes, a.elem_shape, a.shape_b, a.shape_volume, a.shape_lame, a.shape_D,
                             a.shape_bulk, float(model.beta), state_in.u, state_in.u_comp, state_in.v_half],
                     outputs=[f_int_out, f_damp_out, energy], device=model.device, record_cmd=True)


class Tet4Finite(Tet4):
    """tet4 for large rotations and moderate strains: constant F, P = F S(E)."""

    kinematics = "finite"

    def shape_data(self, block, X, V, b, K, c_d) -> Tet4FiniteShapes:
        return Tet4FiniteShapes(volume=V, gradient=b, wave_speed=c_d)

    def upload(self, model, block, data: Tet4FiniteShapes) -> Tet4FiniteArrays:
        f32 = np.float32
        V = data.volume
        S = V.size
        bulk = model.bulk_viscosity * block.material.rho * data.wave_speed * np.cbrt(V)  # b1 ρ c_d L_e [Pa·s]
        lam_mu = block.material.lame if isinstance(block.material, Isotropic) else (0.0, 0.0)
        return Tet4FiniteArrays(
            elem_nodes=wp.array(block.connectivity.astype(np.int32), dtype=wp.int32, device=model.device),
            elem_shape=wp.array(block.elem_shape, dtype=wp.int32, device=model.device),
            shape_b=wp.array(data.gradient.astype(f32), dtype=wp.vec3, device=model.device),
            shape_volume=wp.array(V.astype(f32), dtype=wp.float32, device=model.device),
            shape_lame=wp.array(np.tile(np.asarray(lam_mu, dtype=f32), (S, 1)), dtype=wp.vec2,
                                device=model.device),
            shape_D=wp.array(np.broadcast_to(block.D.astype(f32), (S, 6, 6)).copy(), dtype=mat66,
                             device=model.device),
            shape_bulk=wp.array(bulk.astype(f32), dtype=wp.float32, device=model.device),
        )

    def eval_internal_force(self, model, block, state_in, f_int_out, f_damp_out, energy_out=None):
        return eval_tet4_finite_force(model, block, state_in, f_int_out, f_damp_out, energy_out)


TET4_FINITE = Tet4Finite()
