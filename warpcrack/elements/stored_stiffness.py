"""Elements applied through a stored element stiffness K_e (hex8, hex8_bbar, hex8i, tet4): their device arrays and
the launcher of ``warpcrack.kernels.stored_stiffness``.

K_e is computed once per distinct element shape (translations of one shape share it), so a structured mesh stores a
handful of matrices; f_int,e = K_e u_e, Rayleigh β adds β K_e v_e and linear bulk viscosity c_b ε̇_vol b_I to the
damping force.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import warp as wp

from ..kernels.stored_stiffness import eval_stored_stiffness_force_kernel
from .base import ElementFormulation

__all__ = ["StoredStiffnessShapes", "StoredStiffnessArrays", "StoredStiffnessElement", "stiffness_columns", "eval_stored_stiffness_force"]


@dataclasses.dataclass
class StoredStiffnessShapes:
    """Host data of a block's S distinct shapes (k nodes per element) that ``upload`` puts on the device."""

    volume: np.ndarray
    """Volume V [m³], shape (S,)."""
    mean_gradient: np.ndarray
    """Mean shape gradient b_I [1/m], shape (S, k, 3)."""
    stiffness: np.ndarray
    """K_e [N/m], shape (S, 3k, 3k), float64."""
    wave_speed: float
    """Largest wave speed c_d of the material [m/s]."""


@dataclasses.dataclass
class StoredStiffnessArrays:
    """Device arrays of a block with stored K_e (S distinct shapes, k nodes per element)."""

    elem_nodes: wp.array2d
    """Global node ids of each element in VTK order, shape [element_count, k], int32."""
    elem_shape: wp.array
    """Distinct shape of each element, shape [element_count], int32."""
    shape_K: wp.array3d
    """K_e [N/m] by columns in blocks of four rows (``stiffness_columns``), shape [S, 3k, 3k/4], vec4d."""
    shape_b: wp.array2d
    """Mean shape gradient b_I = (1/V)∫∇N_I dV [1/m], shape [S, k], vec3."""
    shape_bulk: wp.array
    """Bulk-viscosity coefficient b1 ρ c_d L_e V [Pa·s·m³] (0 without bulk viscosity), shape [S], float32."""


def stiffness_columns(K, device=None) -> wp.array:
    """Device layout of stored K_e (S, n, n) for ``kernels.stored_stiffness``: (S, n, n/4) vec4d, column c of each
    K_e as n/4 consecutive 4-vectors, on ``device`` (None: Warp's current device)."""
    K = np.asarray(K, dtype=np.float64)
    columns = np.ascontiguousarray(np.swapaxes(K, 1, 2)).reshape(K.shape[0], K.shape[1], K.shape[2] // 4, 4)
    return wp.array(columns, dtype=wp.vec4d, device=device)


def eval_stored_stiffness_force(model, block, state_in, f_int_out, f_damp_out) -> wp.Launch:
    """Recorded launch of f_int += K_e u_e and f_damp += β K_e v_e + bulk viscosity for one block."""
    a = block.arrays
    kernel = eval_stored_stiffness_force_kernel(block.formulation.node_count, model.beta > 0.0,
                                                model.bulk_viscosity > 0.0)
    return wp.launch(kernel, dim=block.element_count,
                     inputs=[a.elem_nodes, a.elem_shape, a.shape_K, a.shape_b, a.shape_bulk, float(model.beta),
                             state_in.u, state_in.v_half],
                     outputs=[f_int_out, f_damp_out], device=model.device, record_cmd=True)


class StoredStiffnessElement(ElementFormulation):
    """A formulation whose force is K_e u_e: it provides ``stiffness`` and the geometry; the rest is shared."""

    def shape_data(self, block, X, V, b, K, c_d) -> StoredStiffnessShapes:
        return StoredStiffnessShapes(volume=V, mean_gradient=b, stiffness=K, wave_speed=c_d)

    def upload(self, model, block, data: StoredStiffnessShapes) -> StoredStiffnessArrays:
        f32 = np.float32
        V = data.volume
        bulk = model.bulk_viscosity * block.material.rho * data.wave_speed * np.cbrt(V)  # b1 ρ c_d L_e [Pa·s]
        return StoredStiffnessArrays(
            elem_nodes=wp.array(block.connectivity.astype(np.int32), dtype=wp.int32, device=model.device),
            elem_shape=wp.array(block.elem_shape, dtype=wp.int32, device=model.device),
            shape_K=stiffness_columns(data.stiffness, model.device),
            shape_b=wp.array(data.mean_gradient.astype(f32), dtype=wp.vec3, device=model.device),
            shape_bulk=wp.array((bulk * V).astype(f32), dtype=wp.float32, device=model.device),
        )

    def eval_internal_force(self, model, block, state_in, f_int_out, f_damp_out, energy_out=None):
        return eval_stored_stiffness_force(model, block, state_in, f_int_out, f_damp_out)
