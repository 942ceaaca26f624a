"""Face geometry on the host: area vectors, normals and sizes of triangles and bilinear quads.

A face set is given by its node coordinates ``X`` of shape (F, nv, 3), nv = 3 (triangles) or 4 (quads, nodes in
the order of the face's boundary), or by ``points`` and an (F, nv) array of node ids. Normals follow the
right-hand rule of the node order.

The vector area of a bilinear quad, ∫ x_,ξ × x_,η dξ dη, is ½ (x_c − x_a) × (x_d − x_b) exactly, warped or not
(the ξη terms integrate to zero); for a planar quad its length is the area.
"""

from __future__ import annotations

import numpy as np

__all__ = ["area_vectors", "sizes", "longest_edges", "nodal_areas", "node_normals", "node_sizes"]

_GAUSS = 1.0 / np.sqrt(3.0)
_QUAD_REF = np.array([[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]])


def area_vectors(X: np.ndarray) -> np.ndarray:
    """Right-hand-rule vector area of each face [m²], X of shape (F, 4, 3) or (F, 3, 3); shape (F, 3)."""
    if X.shape[1] == 4:
        return 0.5 * np.cross(X[:, 2] - X[:, 0], X[:, 3] - X[:, 1])
    return 0.5 * np.cross(X[:, 1] - X[:, 0], X[:, 2] - X[:, 0])


def sizes(X: np.ndarray) -> np.ndarray:
    """√(area) of each face [m] (the length of its vector area), shape (F,)."""
    return np.sqrt(np.linalg.norm(area_vectors(X), axis=1))


def longest_edges(X: np.ndarray) -> np.ndarray:
    """Longest edge of each face [m], X of shape (F, nv, 3); shape (F,)."""
    return np.linalg.norm(np.roll(X, -1, axis=1) - X, axis=2).max(axis=1)


def nodal_areas(X: np.ndarray) -> np.ndarray:
    """Tributary area ∫ N_I dA of each face node [m²], shape (F, nv).

    Quads: bilinear shape functions, 2×2 Gauss; triangles: a third of the area each.
    """
    if X.shape[1] == 3:
        area = np.linalg.norm(area_vectors(X), axis=1)
        return np.repeat(area[:, None] / 3.0, 3, axis=1)
    weights = np.zeros(X.shape[:2])
    for xi in (-_GAUSS, _GAUSS):
        for eta in (-_GAUSS, _GAUSS):
            N = 0.25 * (1.0 + _QUAD_REF[:, 0] * xi) * (1.0 + _QUAD_REF[:, 1] * eta)
            dN_dxi = 0.25 * _QUAD_REF[:, 0] * (1.0 + _QUAD_REF[:, 1] * eta)
            dN_deta = 0.25 * _QUAD_REF[:, 1] * (1.0 + _QUAD_REF[:, 0] * xi)
            jac = np.linalg.norm(np.cross(np.einsum("I,fIj->fj", dN_dxi, X), np.einsum("I,fIj->fj", dN_deta, X)),
                                 axis=1)
            weights += jac[:, None] * N[None, :]  # Gauss weights are 1
    return weights


def _at_nodes(faces: np.ndarray, values: np.ndarray, node_count: int) -> tuple[np.ndarray, np.ndarray]:
    """(Σ over the faces at each node of ``values``, number of those faces), for nodes 0 … node_count − 1."""
    total = np.zeros((node_count,) + values.shape[1:])
    count = np.zeros(node_count)
    for k in range(faces.shape[1]):
        np.add.at(total, faces[:, k], values)
        np.add.at(count, faces[:, k], 1)
    return total, count


def node_normals(points: np.ndarray, faces, nodes) -> np.ndarray:
    """Unit normal of a face set at each of ``nodes``: the sum of the vector areas of the faces that use the node,
    normalised (area weighted); shape (len(nodes), 3)."""
    faces = np.asarray(faces)
    total, _ = _at_nodes(faces, area_vectors(points[faces]), points.shape[0])
    out = total[nodes]
    return out / np.linalg.norm(out, axis=1, keepdims=True)


def node_sizes(points: np.ndarray, faces, nodes) -> np.ndarray:
    """Local element size at each of ``nodes`` [m]: the mean √area of the faces that use it (the mean over all
    faces for a node no face uses); shape (len(nodes),)."""
    faces = np.asarray(faces)
    size = sizes(points[faces])
    total, count = _at_nodes(faces, size, points.shape[0])
    out = total[nodes] / np.maximum(count[nodes], 1)
    return np.where(out > 0, out, size.mean())
