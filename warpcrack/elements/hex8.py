"""hex8: the fully integrated trilinear hexahedron (2×2×2 Gauss), applied through its stored K_e."""

from __future__ import annotations

import numpy as np

from .base import stack_stiffness, strain_displacement
from .hexahedron import GAUSS_2X2X2, Hexahedron, gradients
from .stored_stiffness import StoredStiffnessElement

__all__ = ["Hex8", "HEX8", "gauss_gradients", "element_stiffness"]


def gauss_gradients(X: np.ndarray, where: str, element_ids=None) -> tuple[list, list]:
    """Shape gradients (n, 8, 3) [1/m] and det J (n,) at each of the 2×2×2 Gauss points."""
    grads, dets = [], []
    for xi in GAUSS_2X2X2:
        g, d = gradients(X, xi, where, element_ids)
        grads.append(g)
        dets.append(d)
    return grads, dets


def element_stiffness(X: np.ndarray, D, where: str = "hex8", element_ids=None) -> np.ndarray:
    """K_e = Σ_g Bᵀ D B det J over the 2×2×2 Gauss points [N/m], shape (n, 24, 24)."""
    X = np.asarray(X, dtype=float)
    D = stack_stiffness(D, X.shape[0])
    grads, dets = gauss_gradients(X, where, element_ids)
    K = np.zeros((X.shape[0], 24, 24))
    for g, d in zip(grads, dets):
        B = strain_displacement(g)
        K += np.einsum("nai,nab,nbj->nij", B, D, B) * d[:, None, None]
    return K


class Hex8(Hexahedron, StoredStiffnessElement):
    """Fully integrated hexahedron: exact for linear fields, locks in bending and near incompressibility."""

    name = "hex8"

    def stiffness(self, X, D, *, where=None, element_ids=None):
        return element_stiffness(X, D, where or self.name, element_ids)


HEX8 = Hex8()
