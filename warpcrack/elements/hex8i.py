"""hex8i: the hexahedron with Wilson's incompatible modes and Taylor's correction (Taylor, Beresford & Wilson 1976),
condensed to a 24×24 stiffness; free of shear locking in bending."""

from __future__ import annotations

import numpy as np

from .base import check_jacobian, stack_stiffness, strain_displacement
from .hexahedron import GAUSS_2X2X2, Hexahedron, gradients, jacobian, shape_derivatives
from .stored_stiffness import StoredStiffnessElement

__all__ = ["Hex8I", "HEX8I", "element_stiffness"]


def element_stiffness(X: np.ndarray, D, where: str = "hex8i", element_ids=None) -> np.ndarray:
    """Condensed K_e = K_uu − K_ua K_aa⁻¹ K_au [N/m], shape (n, 24, 24).

    Three internal modes 1−ξ², 1−η², 1−ζ² per component; their gradients use the centre Jacobian J0 and the factor
    det J0 / det J so that ∫B_a dV = 0 and the element passes the patch test.
    """
    X = np.asarray(X, dtype=float)
    n = X.shape[0]
    D = stack_stiffness(D, n)
    J0 = jacobian(shape_derivatives(np.zeros(3)), X)
    detJ0 = np.linalg.det(J0)
    check_jacobian(detJ0, where, element_ids)
    J0inv = np.linalg.inv(J0)
    K = np.zeros((n, 33, 33))
    for xi in GAUSS_2X2X2:
        g, d = gradients(X, xi, where, element_ids)
        dNa = np.diag(-2.0 * xi)  # ∂(1−ξ_a²)/∂ξ_i, rows a
        ga = np.einsum("nji,ai->naj", J0inv, dNa) * (detJ0 / d)[:, None, None]
        B = strain_displacement(np.concatenate([g, ga], axis=1))
        K += np.einsum("nai,nab,nbj->nij", B, D, B) * d[:, None, None]
    Kuu, Kua, Kaa = K[:, :24, :24], K[:, :24, 24:], K[:, 24:, 24:]
    return Kuu - Kua @ np.linalg.solve(Kaa, np.transpose(Kua, (0, 2, 1)))


class Hex8I(Hexahedron, StoredStiffnessElement):
    """Incompatible-modes hexahedron: bending exact on parallelepipeds, the default for hexahedron meshes."""

    name = "hex8i"

    def stiffness(self, X, D, *, where=None, element_ids=None):
        return element_stiffness(X, D, where or self.name, element_ids)


HEX8I = Hex8I()
