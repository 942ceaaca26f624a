"""Element formulations (host side, numpy): shape gradients, stiffness, lumped mass, stable step.

Everything here runs once, when a model is built; it is vectorised over elements. The time loop uses the results
through the Warp kernels in ``warpcrack.kernels``:

* ``hex8r`` — one-point (uniform strain) hexahedron with Flanagan–Belytschko hourglass control, evaluated as a force
  kernel from its mean gradient ``b`` and hourglass vectors ``γ`` (DESIGN §1.4);
* ``hex8`` (2×2×2 Gauss, optional B-bar), ``hex8i`` (incompatible modes, condensed), ``tet4`` — stored element
  stiffness K_e, deduplicated per distinct element shape.

Node order is VTK's (hexahedron: bottom face 0-1-2-3 counter-clockwise seen from +z, top face 4-5-6-7 above it;
tetra: 0-1-2 counter-clockwise seen from 3). DOFs are node-major: dof = 3 * local_node + component.
Voigt order: (xx, yy, zz, yz, zx, xy), engineering shear strains (see ``materials``).
"""

from __future__ import annotations

import dataclasses

import numpy as np

__all__ = [
    "ElementError",
    "ElementType",
    "ELEMENT_TYPES",
    "element_type",
    "hex8_reference_nodes",
    "hex8_gradients",
    "strain_displacement",
    "hourglass_vectors",
    "element_stiffness",
    "lumped_mass",
    "element_max_frequency",
    "hex8r_stable_dt",
    "hex8_volume_and_mean_gradient",
    "tet4_geometry",
    "hex8r_hourglass_stiffness",
    "hex8r_hourglass_viscosity",
]


class ElementError(ValueError):
    """Invalid element geometry (inverted, degenerate) or an unknown element type."""


HEX8_XI = np.array(
    [[-1, -1, -1], [1, -1, -1], [1, 1, -1], [-1, 1, -1], [-1, -1, 1], [1, -1, 1], [1, 1, 1], [-1, 1, 1]], dtype=float
)
_G = 1.0 / np.sqrt(3.0)
GAUSS_2X2X2 = HEX8_XI * _G  # 8 points, weight 1 each

# Hourglass base vectors Γ_α (F&B 1981): ηζ, ζξ, ξη, ξηζ evaluated at the nodes.
HOURGLASS_BASE = np.stack(
    [
        HEX8_XI[:, 1] * HEX8_XI[:, 2],
        HEX8_XI[:, 2] * HEX8_XI[:, 0],
        HEX8_XI[:, 0] * HEX8_XI[:, 1],
        HEX8_XI[:, 0] * HEX8_XI[:, 1] * HEX8_XI[:, 2],
    ],
    axis=1,
)  # (8, 4)


def hex8_reference_nodes() -> np.ndarray:
    """Reference coordinates (ξ, η, ζ) of the 8 hex nodes in VTK order, shape (8, 3)."""
    return HEX8_XI.copy()


def _hex8_shape(xi: np.ndarray) -> np.ndarray:
    """Trilinear shape functions at one reference point, shape (8,)."""
    return 0.125 * np.prod(1.0 + HEX8_XI * xi, axis=1)


def _hex8_dshape(xi: np.ndarray) -> np.ndarray:
    """∂N_I/∂ξ_i at one reference point, shape (8, 3)."""
    f = 1.0 + HEX8_XI * xi  # (8, 3)
    d = np.empty((8, 3))
    d[:, 0] = HEX8_XI[:, 0] * f[:, 1] * f[:, 2]
    d[:, 1] = HEX8_XI[:, 1] * f[:, 0] * f[:, 2]
    d[:, 2] = HEX8_XI[:, 2] * f[:, 0] * f[:, 1]
    return 0.125 * d


def _jacobian(dN: np.ndarray, X: np.ndarray) -> np.ndarray:
    """J[n, i, j] = ∂x_j/∂ξ_i for reference derivatives dN (8, 3) and coordinates X (n, 8, 3)."""
    return np.einsum("Ii,nIj->nij", dN, X)


def _check_jacobian(detJ: np.ndarray, where: str, element_ids=None) -> None:
    bad = np.flatnonzero(~(detJ > 0.0))
    if bad.size:
        ids = bad if element_ids is None else np.asarray(element_ids)[bad]
        raise ElementError(
            f"{where}: {bad.size} element(s) have a non-positive Jacobian (inverted, degenerate or with the wrong "
            f"node order), first ids {ids[:8].tolist()} with det J = {detJ[bad[:3]].tolist()}. Fix the mesh or the "
            "node order (VTK order: bottom face counter-clockwise seen from the top face)."
        )


def hex8_gradients(X: np.ndarray, xi: np.ndarray, where: str = "hex8", element_ids=None):
    """Physical shape-function gradients of trilinear hexes at one reference point.

    Args:
        X: Node coordinates [m], shape (n, 8, 3).
        xi: Reference point (ξ, η, ζ), shape (3,).

    Returns:
        (grad, detJ): grad[n, I, j] = ∂N_I/∂x_j [1/m], shape (n, 8, 3); detJ shape (n,).
    """
    dN = _hex8_dshape(np.asarray(xi, dtype=float))
    J = _jacobian(dN, X)
    detJ = np.linalg.det(J)
    _check_jacobian(detJ, where, element_ids)
    Jinv = np.linalg.inv(J)
    # ∂N/∂x_j = Σ_i (J⁻¹)_ji ∂N/∂ξ_i
    grad = np.einsum("nji,Ii->nIj", Jinv, dN)
    return grad, detJ


def strain_displacement(grad: np.ndarray) -> np.ndarray:
    """Voigt strain-displacement matrices from gradients (n, k, 3) → (n, 6, 3k)."""
    n, k, _ = grad.shape
    B = np.zeros((n, 6, 3 * k))
    gx, gy, gz = grad[..., 0], grad[..., 1], grad[..., 2]
    B[:, 0, 0::3] = gx
    B[:, 1, 1::3] = gy
    B[:, 2, 2::3] = gz
    B[:, 3, 1::3] = gz
    B[:, 3, 2::3] = gy
    B[:, 4, 0::3] = gz
    B[:, 4, 2::3] = gx
    B[:, 5, 0::3] = gy
    B[:, 5, 1::3] = gx
    return B


def _as_stack(D: np.ndarray, n: int) -> np.ndarray:
    D = np.asarray(D, dtype=float)
    return np.broadcast_to(D, (n, 6, 6)) if D.ndim == 2 else D


def hex8_volume_and_mean_gradient(X: np.ndarray, where: str = "hex8", element_ids=None):
    """Volume V [m³] and mean gradient b = (1/V)∫∇N dV [1/m] (exact by 2×2×2 Gauss), shapes (n,), (n, 8, 3)."""
    V = np.zeros(X.shape[0])
    b = np.zeros(X.shape)
    for xi in GAUSS_2X2X2:
        grad, detJ = hex8_gradients(X, xi, where, element_ids)
        V += detJ
        b += grad * detJ[:, None, None]
    return V, b / V[:, None, None]


def hourglass_vectors(X: np.ndarray, b: np.ndarray) -> np.ndarray:
    """F&B hourglass shape vectors γ_Iα = Γ_Iα − b_Ij (x_Kj Γ_Kα), shape (n, 8, 4).

    γ is orthogonal to every linear displacement field, so hourglass forces never touch the 12 rigid and
    constant-strain modes (VERIFICATION rung 2).
    """
    xG = np.einsum("nKj,Ka->nja", X, HOURGLASS_BASE)  # (n, 3, 4)
    return HOURGLASS_BASE[None] - np.einsum("nIj,nja->nIa", b, xG)


def hourglass_modulus(D: np.ndarray) -> np.ndarray:
    """Modulus that scales hourglass stiffness: λ+2μ (isotropic), max diagonal of D otherwise [Pa]."""
    D = np.asarray(D)
    return np.max(D[..., [0, 1, 2], [0, 1, 2]], axis=-1)


def hex8r_hourglass_stiffness(V, b, D, kappa: float) -> np.ndarray:
    """Stiffness-form hourglass coefficient C_hg [N/m] per element (F&B 1981 scaling).

    C_hg = κ (λ+2μ) V (b_Ij b_Ij) / 8; with this normalisation κ ≈ 0.14 reproduces the fully integrated stiffness
    of a cube's bending hourglass mode (ν = 0.3), so the default κ = 0.05 stiffens hourglass modes to about a third
    of that.
    """
    return kappa * hourglass_modulus(D) * V * np.einsum("nIj,nIj->n", b, b) / 8.0


def hex8r_hourglass_viscosity(V, rho, c_d, kappa: float) -> np.ndarray:
    """Viscous-form hourglass coefficient C_v = κ ρ c_d V^{2/3} / 4 [kg/s] per element (F&B 1981)."""
    return kappa * rho * c_d * np.cbrt(V) ** 2 / 4.0


def _hex8_full_stiffness(X, D, where, element_ids, bbar: bool):
    n = X.shape[0]
    D = _as_stack(D, n)
    grads, dets = [], []
    for xi in GAUSS_2X2X2:
        g, d = hex8_gradients(X, xi, where, element_ids)
        grads.append(g)
        dets.append(d)
    K = np.zeros((n, 24, 24))
    if bbar:
        V = sum(dets)
        gmean = sum(g * d[:, None, None] for g, d in zip(grads, dets)) / V[:, None, None]
        Bvol_mean = _volumetric_rows(strain_displacement(gmean))
    for g, d in zip(grads, dets):
        B = strain_displacement(g)
        if bbar:
            B = B - _volumetric_rows(B) + Bvol_mean
        K += np.einsum("nai,nab,nbj->nij", B, D, B) * d[:, None, None]
    return K


def _volumetric_rows(B: np.ndarray) -> np.ndarray:
    """Volumetric part (1/3) m mᵀ B of a Voigt B matrix, m = (1, 1, 1, 0, 0, 0)."""
    vol = B[:, :3, :].sum(axis=1) / 3.0
    out = np.zeros_like(B)
    out[:, :3, :] = vol[:, None, :]
    return out


def _hex8_incompatible_stiffness(X, D, where, element_ids):
    """Wilson's incompatible modes with Taylor's correction (Taylor, Beresford & Wilson 1976), condensed.

    Three internal modes 1−ξ², 1−η², 1−ζ² per component; their gradients use the centre Jacobian J0 and the
    factor det J0 / det J so that ∫B_a dV = 0 and the element passes the patch test.
    """
    n = X.shape[0]
    D = _as_stack(D, n)
    J0 = _jacobian(_hex8_dshape(np.zeros(3)), X)
    detJ0 = np.linalg.det(J0)
    _check_jacobian(detJ0, where, element_ids)
    J0inv = np.linalg.inv(J0)
    K = np.zeros((n, 33, 33))
    for xi in GAUSS_2X2X2:
        g, d = hex8_gradients(X, xi, where, element_ids)
        dNa = np.diag(-2.0 * xi)  # ∂(1−ξ_a²)/∂ξ_i, rows a
        ga = np.einsum("nji,ai->naj", J0inv, dNa) * (detJ0 / d)[:, None, None]
        B = strain_displacement(np.concatenate([g, ga], axis=1))
        K += np.einsum("nai,nab,nbj->nij", B, D, B) * d[:, None, None]
    Kuu, Kua, Kaa = K[:, :24, :24], K[:, :24, 24:], K[:, 24:, 24:]
    return Kuu - Kua @ np.linalg.solve(Kaa, np.transpose(Kua, (0, 2, 1)))


def tet4_geometry(X: np.ndarray, where: str = "tet4", element_ids=None):
    """Volume [m³] and constant gradients [1/m] of linear tetrahedra, shapes (n,), (n, 4, 3)."""
    E = X[:, 1:, :] - X[:, :1, :]  # rows: x1-x0, x2-x0, x3-x0
    det = np.linalg.det(E)
    _check_jacobian(det, where, element_ids)
    Einv = np.linalg.inv(E)  # columns give ∇N_1..3
    grad = np.zeros((X.shape[0], 4, 3))
    grad[:, 1:, :] = np.transpose(Einv, (0, 2, 1))
    grad[:, 0, :] = -grad[:, 1:, :].sum(axis=1)
    return det / 6.0, grad


def element_stiffness(kind: str, X: np.ndarray, D, *, hourglass_kappa: float = 0.05, where: str | None = None,
                      element_ids=None) -> np.ndarray:
    """Element stiffness matrices K_e [N/m], shape (n, 3k, 3k).

    For ``hex8r`` this is the one-point stiffness plus the stiffness-form hourglass term C_hg Σ_α γ_α γ_αᵀ ⊗ I₃,
    the same operator the force kernel applies (used by modal analysis and the stable step).
    """
    X = np.asarray(X, dtype=float)
    where = where or kind
    n = X.shape[0]
    D = _as_stack(D, n)
    if kind == "hex8":
        return _hex8_full_stiffness(X, D, where, element_ids, bbar=False)
    if kind == "hex8_bbar":
        return _hex8_full_stiffness(X, D, where, element_ids, bbar=True)
    if kind == "hex8i":
        return _hex8_incompatible_stiffness(X, D, where, element_ids)
    if kind == "tet4":
        V, g = tet4_geometry(X, where, element_ids)
        B = strain_displacement(g)
        return np.einsum("nai,nab,nbj->nij", B, D, B) * V[:, None, None]
    if kind == "hex8r":
        V, b = hex8_volume_and_mean_gradient(X, where, element_ids)
        B = strain_displacement(b)
        K = np.einsum("nai,nab,nbj->nij", B, D, B) * V[:, None, None]
        gam = hourglass_vectors(X, b)
        C = hex8r_hourglass_stiffness(V, b, D, hourglass_kappa)
        Ghg = np.einsum("nIa,nJa->nIJ", gam, gam) * C[:, None, None]
        K += np.einsum("nIJ,ij->nIiJj", Ghg, np.eye(3)).reshape(n, 24, 24)
        return K
    raise ElementError(f"unknown element type '{kind}'; choose one of {sorted(ELEMENT_TYPES)}.")


def lumped_mass(kind: str, X: np.ndarray, rho, where: str | None = None, element_ids=None) -> np.ndarray:
    """Row-sum lumped nodal masses m_I = ∫ρ N_I dV [kg], shape (n, k)."""
    X = np.asarray(X, dtype=float)
    rho = np.broadcast_to(np.asarray(rho, dtype=float), (X.shape[0],))
    where = where or kind
    if kind == "tet4":
        V, _ = tet4_geometry(X, where, element_ids)
        return np.repeat((rho * V / 4.0)[:, None], 4, axis=1)
    m = np.zeros(X.shape[:2])
    for xi in GAUSS_2X2X2:
        dN = _hex8_dshape(xi)
        detJ = np.linalg.det(_jacobian(dN, X))
        _check_jacobian(detJ, where, element_ids)
        m += _hex8_shape(xi)[None, :] * detJ[:, None]
    return m * rho[:, None]


def element_max_frequency(K: np.ndarray, m: np.ndarray) -> np.ndarray:
    """ω_e,max = √λ_max(M_e⁻¹ K_e) [rad/s] with lumped element mass m (n, k) (DESIGN §1.3)."""
    s = 1.0 / np.sqrt(np.repeat(m, 3, axis=1))
    A = K * s[:, :, None] * s[:, None, :]
    A = 0.5 * (A + np.transpose(A, (0, 2, 1)))
    return np.sqrt(np.maximum(np.linalg.eigvalsh(A)[:, -1], 0.0))


def hex8r_stable_dt(b: np.ndarray, c_d) -> np.ndarray:
    """Flanagan–Belytschko element step Δt_e = 1 / (c_d √(2 b_Ij b_Ij)) [s] (DESIGN §1.3).

    With b the mean gradient (F&B's B divided by V); a cube of side h gives h/(√3 c_d).
    """
    return 1.0 / (np.asarray(c_d) * np.sqrt(2.0 * np.einsum("nIj,nIj->n", b, b)))


@dataclasses.dataclass(frozen=True)
class ElementType:
    """What the solver needs to know about an element type.

    Attributes:
        name: Identifier used in the API and scene files.
        node_count: Nodes per element.
        family: ``"hex8r"`` (force kernel from b, γ) or ``"stored"`` (stored K_e).
        meshio_cell: The meshio / VTK cell type of the element's connectivity.
    """

    name: str
    node_count: int
    family: str
    meshio_cell: str


ELEMENT_TYPES = {
    "hex8r": ElementType("hex8r", 8, "hex8r", "hexahedron"),
    "hex8": ElementType("hex8", 8, "stored", "hexahedron"),
    "hex8_bbar": ElementType("hex8_bbar", 8, "stored", "hexahedron"),
    "hex8i": ElementType("hex8i", 8, "stored", "hexahedron"),
    "tet4": ElementType("tet4", 4, "stored", "tetra"),
}


def element_type(name: str) -> ElementType:
    """Look up an element type by name (case-insensitive), with a clear error for unknown names."""
    key = str(name).lower()
    if key not in ELEMENT_TYPES:
        raise ElementError(f"unknown element type '{name}'; choose one of {sorted(ELEMENT_TYPES)}.")
    return ELEMENT_TYPES[key]
