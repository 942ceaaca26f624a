"""The corotational variants of the stored-stiffness elements (hex8, hex8_bbar, hex8i, tet4), PHYSICS §1.15: large
rotations with small strains, f_e = R Pᵀ K_e (Rᵀx − X) per element with the stored K_e of the ``small`` element.

A ``CorotationalElement`` wraps the element's small formulation: geometry, lumped mass, K_e, stable step and modal
stiffness are that formulation's (the tangent at the reference configuration is K_e), the force is the kernel of
``warpcrack.kernels.corotational``. hex8i's incompatible modes are condensed into its K_e, so the corotated frame
applies to the condensed K_e. Also here: ``RotationMonitor``, the largest element rotation of the small-kinematics
blocks of a run, behind the warning that a run needs ``kinematics = "corotational"``.
"""

from __future__ import annotations

import dataclasses
import logging

import numpy as np
import warp as wp

from ..kernels.corotational import eval_corotational_force_kernel, max_element_rotation_kernel
from .base import ElementFormulation
from .hex8 import HEX8
from .hex8_bbar import HEX8_BBAR
from .hex8i import HEX8I
from .stored_stiffness import StoredStiffnessArrays, StoredStiffnessElement, StoredStiffnessShapes
from .tet4 import TET4

__all__ = ["CorotationalElement", "CorotationalShapes", "CorotationalArrays", "eval_corotational_force",
           "fit_vectors", "RotationMonitor", "ROTATION_WARNING_DEGREES", "HEX8_COROTATIONAL",
           "HEX8_BBAR_COROTATIONAL", "HEX8I_COROTATIONAL", "TET4_COROTATIONAL"]

log = logging.getLogger(__name__)

ROTATION_WARNING_DEGREES = 2.0
"""A small-kinematics run whose largest element rotation passes this [°] warns that it needs corotational kinematics:
at 2° the spurious stretch of a linear element, 1 − cos θ ≈ 6e-4, is well above the strains of a typical impact."""


def fit_vectors(X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Reference coordinates about the centroid X̃_I and the fit vectors Y_I = Q⁻¹ X̃_I with Q = Σ_I X̃_I ⊗ X̃_I, of
    shapes X (S, k, 3) [m]: (S, k, 3) [m], (S, k, 3) [1/m]. F = Σ_I x_I ⊗ Y_I is the least-squares deformation
    gradient (exact for tet4 and for parallelepiped hexahedra, whose trilinear modes are orthogonal to X̃)."""
    Xc = X - X.mean(axis=1, keepdims=True)
    Q = np.einsum("nIi,nIj->nij", Xc, Xc)
    return Xc, np.einsum("nij,nIj->nIi", np.linalg.inv(Q), Xc)


@dataclasses.dataclass
class CorotationalShapes(StoredStiffnessShapes):
    """The stored-stiffness host data plus the reference shape the corotated frame is fitted to."""

    reference: np.ndarray = None
    """Reference node coordinates about the centroid X̃_I [m], shape (S, k, 3), float64."""
    fit: np.ndarray = None
    """Fit vectors Y_I = Q⁻¹ X̃_I [1/m], shape (S, k, 3), float64 (``fit_vectors``)."""


@dataclasses.dataclass
class CorotationalArrays(StoredStiffnessArrays):
    """The stored-stiffness device arrays plus the reference shapes of the corotated frame."""

    shape_X: wp.array2d = None
    """Reference node coordinates about the centroid X̃_I [m], shape [S, k], vec3d."""
    shape_Y: wp.array2d = None
    """Fit vectors Y_I = Q⁻¹ X̃_I [1/m], shape [S, k], vec3d."""


def eval_corotational_force(model, block, state_in, f_int_out, f_damp_out, energy_out=None) -> wp.Launch:
    """Recorded launch of the corotational f_int and damping force of one block; with ``energy_out`` also the
    block's strain energy ½ d̄ᵀ K_e d̄ in place of the integrator's ½ u·f_int (PHYSICS §1.15)."""
    a = block.arrays
    kernel = eval_corotational_force_kernel(block.formulation.node_count, model.beta > 0.0,
                                            model.bulk_viscosity > 0.0, energy_out is not None)
    return wp.launch(kernel, dim=block.element_count,
                     inputs=[a.elem_nodes, a.elem_shape, a.shape_K, a.shape_X, a.shape_Y, a.shape_b, a.shape_bulk,
                             float(model.beta), state_in.u, state_in.u_comp, state_in.v_half],
                     outputs=[f_int_out, f_damp_out, energy_out if energy_out is not None else state_in.energy],
                     device=model.device, record_cmd=True)


class CorotationalElement(ElementFormulation):
    """The corotational variant of a stored-stiffness element: its small formulation's matrices, rotated per element.

    Args:
        small: The element's ``small`` formulation (a ``StoredStiffnessElement``).
    """

    kinematics = "corotational"

    def __init__(self, small: StoredStiffnessElement):
        self.small = small
        self.name = small.name
        self.node_count = small.node_count
        self.meshio_cell = small.meshio_cell
        self.reference_nodes = small.reference_nodes
        self.reference_length = small.reference_length
        self.edges_at_node0 = small.edges_at_node0

    def geometry(self, X, where=None, element_ids=None):
        return self.small.geometry(X, where, element_ids)

    def lumped_mass(self, X, rho, where=None, element_ids=None):
        return self.small.lumped_mass(X, rho, where, element_ids)

    def stiffness(self, X, D, *, where=None, element_ids=None):
        return self.small.stiffness(X, D, where=where, element_ids=element_ids)

    def centre_strain(self, block, X):
        return self.small.centre_strain(block, X)

    def jacobian_determinants(self, X):
        return self.small.jacobian_determinants(X)

    def block_stiffness(self, block, X, where, element_ids):
        return self.small.block_stiffness(block, X, where, element_ids)

    def max_frequency(self, block, K, m, b, c_d):
        return self.small.max_frequency(block, K, m, b, c_d)

    def shape_data(self, block, X, V, b, K, c_d) -> CorotationalShapes:
        Xc, Y = fit_vectors(np.asarray(X, dtype=float))
        return CorotationalShapes(volume=V, mean_gradient=b, stiffness=K, wave_speed=c_d, reference=Xc, fit=Y)

    def upload(self, model, block, data: CorotationalShapes) -> CorotationalArrays:
        arrays = self.small.upload(model, block, data)
        return CorotationalArrays(**{f.name: getattr(arrays, f.name) for f in dataclasses.fields(arrays)},
                                  shape_X=wp.array(data.reference, dtype=wp.vec3d, device=model.device),
                                  shape_Y=wp.array(data.fit, dtype=wp.vec3d, device=model.device))

    def eval_internal_force(self, model, block, state_in, f_int_out, f_damp_out, energy_out=None):
        return eval_corotational_force(model, block, state_in, f_int_out, f_damp_out, energy_out)


HEX8_COROTATIONAL = CorotationalElement(HEX8)
HEX8_BBAR_COROTATIONAL = CorotationalElement(HEX8_BBAR)
HEX8I_COROTATIONAL = CorotationalElement(HEX8I)
TET4_COROTATIONAL = CorotationalElement(TET4)


class RotationMonitor:
    """The largest element rotation of a model's small-kinematics blocks, accumulated on the device on the steps it
    is asked for (every tenth check step of a run and its last step) and read back once, at the end of a run.

    sin θ_e = |axial(skew H_e)| with the mean displacement gradient H_e = Σ_I (u_I − u_0) ⊗ b_I: one gather of the
    element's nodes per sampled step, no host synchronisation. Blocks of other kinematics are left out.

    Args:
        model: The finalized model.
        state: The state whose displacements are sampled.
    """

    def __init__(self, model, state):
        self.model = model
        self.blocks = [b for b in model.blocks if b.kinematics == "small"]
        self.sin_rotation = wp.zeros(1, dtype=wp.float32, device=model.device)
        self._launches = []
        for b in self.blocks:
            X = model.coords[b.connectivity]
            first = np.unique(b.elem_shape, return_index=True)[1]
            _, grad = b.formulation.geometry(X[first], f"element block '{b.name}' ({b.kind})")
            shape_b = wp.array(grad.astype(np.float32), dtype=wp.vec3, device=model.device)
            nodes = wp.array(b.connectivity.astype(np.int32), dtype=wp.int32, device=model.device)
            shapes = wp.array(b.elem_shape, dtype=wp.int32, device=model.device)
            self._launches.append(wp.launch(max_element_rotation_kernel(b.formulation.node_count),
                                            dim=b.element_count, inputs=[nodes, shapes, shape_b, state.u],
                                            outputs=[self.sin_rotation], device=model.device, record_cmd=True))
        self._warned = False

    def sample(self) -> None:
        """Fold the current element rotations into the running maximum (device only)."""
        for cmd in self._launches:
            cmd.launch()

    def max_rotation_degrees(self) -> float:
        """The largest element rotation sampled so far [°] (reads the device back)."""
        s = float(self.sin_rotation.numpy()[0]) if self._launches else 0.0
        return float(np.degrees(np.arcsin(min(s, 1.0))))

    def warn(self) -> float:
        """Log the warning (once) when the largest sampled rotation passed ``ROTATION_WARNING_DEGREES``; returns the
        largest rotation [°]."""
        theta = self.max_rotation_degrees()
        if theta > ROTATION_WARNING_DEGREES and not self._warned:
            self._warned = True
            from . import supported_kinematics  # the registry imports this module

            def remedy(block):
                """The large-rotation kinematics this block's element has (hex8r: finite; the others: corotational)."""
                large = [k for k in supported_kinematics(block.kind) if k != "small"]
                return f"{large[0]} for '{block.name}' ({block.kind})" if large else \
                    f"an element with large-rotation kinematics for '{block.name}' ({block.kind} has none)"
            advice = "; ".join(remedy(b) for b in self.blocks)
            log.warning("an element rotated by %.3g° (more than %g°) in a block with kinematics = \"small\": "
                        "a linear element strains spuriously under rotation; results need kinematics = %s "
                        "(PHYSICS §1.15).", theta, ROTATION_WARNING_DEGREES, advice)
        return theta
