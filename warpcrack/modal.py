"""Modal analysis with the solver's own element matrices and lumped mass (PHYSICS §1.11).

K is assembled from the same per-shape element matrices the explicit kernels apply (for hex8r: the one-point
stiffness plus the stiffness-form hourglass term), M is the same lumped mass, and prescribed dofs are removed.
"""

from __future__ import annotations

import dataclasses
import logging
import warnings

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

__all__ = ["assemble_stiffness", "lumped_mass_vector", "free_dofs", "modal_analysis", "ModalResult",
           "max_frequency", "critical_time_step", "tie_matrix", "bending_modes"]

log = logging.getLogger(__name__)


def assemble_stiffness(model) -> sp.csr_matrix:
    """Global stiffness K [N/m], shape (3n, 3n), dof = 3 * node + component."""
    rows, cols, vals = [], [], []
    for b in model.blocks:
        note = b.formulation.modal_warning(b)
        if note:
            warnings.warn(f"block '{b.name}': {note}", stacklevel=2)
        k = b.formulation.node_count
        dofs = (3 * b.connectivity[:, :, None] + np.arange(3)).reshape(-1, 3 * k)
        Ke = b.shape_K[b.elem_shape]
        rows.append(np.repeat(dofs, 3 * k, axis=1).ravel())
        cols.append(np.tile(dofs, (1, 3 * k)).ravel())
        vals.append(Ke.ravel())
    n = 3 * model.node_count
    K = sp.coo_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(n, n)).tocsr()
    K.sum_duplicates()
    return K


def lumped_mass_vector(model) -> np.ndarray:
    """Diagonal of the lumped mass matrix [kg], shape (3n,)."""
    return np.repeat(model.mass_host, 3)


def free_dofs(model) -> np.ndarray:
    """Dofs not prescribed by a boundary condition."""
    mask = model.bc_mask_host
    fixed = np.stack([(mask >> c) & 1 for c in range(3)], axis=1).astype(bool).ravel()
    return np.flatnonzero(~fixed)


@dataclasses.dataclass
class ModalResult:
    """Eigenpairs of (K, M).

    Attributes:
        frequencies_hz: Natural frequencies f = ω/2π [Hz], ascending.
        omega: Circular frequencies [rad/s].
        shapes: Mass-normalised mode shapes, shape (modes, node_count, 3).
    """

    frequencies_hz: np.ndarray
    omega: np.ndarray
    shapes: np.ndarray
    coords: np.ndarray | None = None


def tie_matrix(node_count: int, pairs) -> tuple[sp.csr_matrix, np.ndarray]:
    """P (3n × 3n_r) that gives node b the displacement of node a for every pair (a, b), and the node map."""
    node_map = np.arange(node_count)
    pairs = np.asarray(pairs, dtype=np.int64).reshape(-1, 2)
    node_map[pairs[:, 1]] = pairs[:, 0]
    kept, reduced = np.unique(node_map, return_inverse=True)
    rows = (3 * np.arange(node_count)[:, None] + np.arange(3)).ravel()
    cols = (3 * reduced[:, None] + np.arange(3)).ravel()
    P = sp.csr_matrix((np.ones(rows.size), (rows, cols)), shape=(3 * node_count, 3 * kept.size))
    return P, reduced


def modal_analysis(model, modes: int = 6, sigma: float | None = None, K=None, tie=None) -> ModalResult:
    """Lowest ``modes`` eigenpairs by shift-invert Lanczos (scipy eigsh) on the free dofs.

    Args:
        model: The finalized model.
        modes: Number of modes.
        sigma: Shift [rad²/s²]; default −1, which also handles unconstrained (free-floating) models.
        K: Optional pre-assembled stiffness.
        tie: Node pairs (a, b) moving together, e.g. ``crack.twins`` for the crack closed (faces tied); without
            it crack faces are free (crack open).
    """
    K = assemble_stiffness(model) if K is None else K
    m = lumped_mass_vector(model)
    fixed = np.ones(3 * model.node_count, dtype=bool)
    fixed[free_dofs(model)] = False
    if tie is not None and len(tie):
        P, _ = tie_matrix(model.node_count, tie)
        K = (P.T @ K @ P).tocsr()
        m = P.T @ m
        fixed = (P.T @ fixed.astype(float)) > 0
    else:
        P = None
    free = np.flatnonzero(~fixed)
    Kf = K[free][:, free].tocsc()
    Mf = sp.diags(m[free]).tocsc()
    k = min(modes, free.size - 1)
    vals, vecs = spla.eigsh(Kf, k=k, M=Mf, sigma=-1.0 if sigma is None else sigma, which="LM")
    order = np.argsort(vals)
    vals, vecs = np.maximum(vals[order], 0.0), vecs[:, order]
    full = np.zeros((k, K.shape[0]))
    full[:, free] = vecs.T
    if P is not None:
        full = (P @ full.T).T
    omega = np.sqrt(vals)
    return ModalResult(omega / (2 * np.pi), omega, full.reshape(k, model.node_count, 3), model.coords)


def bending_modes(result: ModalResult, axis: int = 2, share: float = 0.6, along: int = 0, across: int = 1,
                  torsion_share: float = 0.5) -> np.ndarray:
    """Frequencies [Hz] of the bending modes in the plane (along, axis): motion mostly along ``axis`` (z), and not
    a torsion mode about ``along`` (x), whose ``axis`` motion is odd across the width (``across``, y).

    The torsion test needs the node coordinates (``ModalResult.coords``): per cross-section (nodes at the same
    ``along`` coordinate) the part of u_axis linear in the ``across`` coordinate is the torsion; a mode with more
    than ``torsion_share`` of its u_axis² there is left out.
    """
    u = result.shapes[..., axis]
    s = (u**2).sum(axis=1) / np.maximum((result.shapes**2).sum(axis=(1, 2)), 1e-300)
    keep = s > share
    if result.coords is not None:
        x = result.coords[:, along]
        y = result.coords[:, across]
        scale = max(float(np.ptp(result.coords)), 1e-300)
        _, section = np.unique(np.round(x / (1e-9 * scale)), return_inverse=True)
        count = np.bincount(section)
        dy = y - (np.bincount(section, y) / count)[section]
        norm = np.bincount(section, dy * dy)
        for k in np.flatnonzero(keep):
            moment = np.bincount(section, u[k] * dy)
            odd = np.sum(np.divide(moment**2, norm, out=np.zeros_like(norm), where=norm > 0))
            if odd > torsion_share * np.sum(u[k] ** 2):
                keep[k] = False
    return result.frequencies_hz[keep]


def max_frequency(model, K=None) -> float:
    """ω_max of the assembled system [rad/s] (largest eigenvalue of M^{-½} K M^{-½} on the free dofs)."""
    K = assemble_stiffness(model) if K is None else K
    free = free_dofs(model)
    s = sp.diags(1.0 / np.sqrt(lumped_mass_vector(model)[free]))
    A = s @ K[free][:, free] @ s
    lam = spla.eigsh(A, k=1, which="LA", return_eigenvectors=False, tol=1e-8)[0]
    return float(np.sqrt(lam))


def critical_time_step(model) -> float:
    """True critical step 2/ω_max of the undamped assembled system [s] (the element estimate bounds it below)."""
    return 2.0 / max_frequency(model)
