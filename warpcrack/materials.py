"""Linear elastic materials: isotropic and orthotropic, with validation.

Voigt order used throughout warpcrack: (xx, yy, zz, yz, zx, xy) with engineering shear strains
(gamma_yz = 2 eps_yz), so that stress = D @ strain and the strain energy density is ½ strainᵀ D strain.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

__all__ = ["Isotropic", "Orthotropic", "MaterialError", "rotate_stiffness", "orientation_matrix"]


class MaterialError(ValueError):
    """Invalid material constants (not positive definite, ν out of range, ρ ≤ 0, non-finite)."""


def _real(where: str, key: str, value) -> float:
    """``value`` as a float, with a MaterialError (not a numpy TypeError) for what is not a real number."""
    if not isinstance(value, (str, bytes, bool, np.bool_)):
        try:
            return float(value)
        except (TypeError, ValueError):
            pass
    raise MaterialError(f"{where}: {key} = {value!r} is not a number; give a real value in SI units (a float, "
                        "not a string).")


def _check_finite_positive(name: str, where: str, **values: float) -> None:
    for key, value in values.items():
        value = _real(where, key, value)
        if not np.isfinite(value):
            raise MaterialError(f"{where}: {key} = {value!r} is not a finite number; give a real value in SI units.")
        if value <= 0.0:
            raise MaterialError(f"{where}: {key} = {value!r} must be > 0 (SI units: Pa for moduli, kg/m³ for density).")


@dataclasses.dataclass(frozen=True)
class Isotropic:
    """Isotropic linear elastic material.

    Attributes:
        E: Young's modulus [Pa].
        nu: Poisson's ratio [-], strictly inside (−1, 0.5).
        rho: Density [kg/m³].
        name: Label used in error messages and reports.
    """

    E: float
    nu: float
    rho: float
    name: str = "isotropic"

    def __post_init__(self):
        where = f"material '{self.name}'"
        _check_finite_positive(self.name, where, E=self.E, rho=self.rho)
        if not np.isfinite(_real(where, "nu", self.nu)) or not (-1.0 < self.nu < 0.5):
            raise MaterialError(
                f"{where}: Poisson's ratio nu = {self.nu!r} is outside (-1, 0.5); an isotropic solid is only "
                "positive definite there (0.5 is incompressible and cannot be run explicitly)."
            )

    @property
    def isotropic(self) -> bool:
        return True

    @property
    def lame(self) -> tuple[float, float]:
        """Lamé constants (λ, μ) [Pa]."""
        lam = self.E * self.nu / ((1.0 + self.nu) * (1.0 - 2.0 * self.nu))
        mu = self.E / (2.0 * (1.0 + self.nu))
        return lam, mu

    def stiffness_matrix(self) -> np.ndarray:
        """6×6 elasticity matrix D [Pa] in Voigt order (xx, yy, zz, yz, zx, xy)."""
        lam, mu = self.lame
        D = np.zeros((6, 6))
        D[:3, :3] = lam
        D[[0, 1, 2], [0, 1, 2]] = lam + 2.0 * mu
        D[[3, 4, 5], [3, 4, 5]] = mu
        return D

    def dilatational_wave_speed(self) -> float:
        """c_d = √((λ+2μ)/ρ) [m/s] (PHYSICS §1.3)."""
        lam, mu = self.lame
        return math.sqrt((lam + 2.0 * mu) / self.rho)

    def bar_wave_speed(self) -> float:
        """c = √(E/ρ) [m/s], the speed of a longitudinal wave in a slender bar."""
        return math.sqrt(self.E / self.rho)


@dataclasses.dataclass(frozen=True)
class Orthotropic:
    """Orthotropic linear elastic material in its own axes (1, 2, 3).

    Attributes:
        E1, E2, E3: Young's moduli along the material axes [Pa].
        nu12, nu13, nu23: Major Poisson's ratios [-] (ν_ij = −ε_j/ε_i under uniaxial σ_i).
        G12, G13, G23: Shear moduli [Pa].
        rho: Density [kg/m³].
        name: Label used in error messages and reports.
    """

    E1: float
    E2: float
    E3: float
    nu12: float
    nu13: float
    nu23: float
    G12: float
    G13: float
    G23: float
    rho: float
    name: str = "orthotropic"

    def __post_init__(self):
        where = f"material '{self.name}'"
        _check_finite_positive(
            self.name, where, E1=self.E1, E2=self.E2, E3=self.E3, G12=self.G12, G13=self.G13, G23=self.G23,
            rho=self.rho,
        )
        for key in ("nu12", "nu13", "nu23"):
            if not np.isfinite(_real(where, key, getattr(self, key))):
                raise MaterialError(f"{where}: {key} = {getattr(self, key)!r} is not a finite number; give the major "
                                    "Poisson's ratio ν_ij = −ε_j/ε_i under uniaxial σ_i.")
        eig = np.linalg.eigvalsh(self.compliance_matrix())
        if eig.min() <= 1e-12 * eig.max():
            raise MaterialError(
                f"{where}: the orthotropic constants are not positive definite (smallest compliance eigenvalue "
                f"{eig.min():.3e} 1/Pa). Check that |ν_ij| < √(E_i/E_j) and "
                "1 − ν12ν21 − ν23ν32 − ν13ν31 − 2ν21ν32ν13 > 0; ν_ij here are the major ratios."
            )

    @property
    def isotropic(self) -> bool:
        return False

    def compliance_matrix(self) -> np.ndarray:
        """6×6 compliance S [1/Pa], Voigt order (11, 22, 33, 23, 31, 12)."""
        S = np.zeros((6, 6))
        S[0, 0], S[1, 1], S[2, 2] = 1.0 / self.E1, 1.0 / self.E2, 1.0 / self.E3
        S[0, 1] = S[1, 0] = -self.nu12 / self.E1
        S[0, 2] = S[2, 0] = -self.nu13 / self.E1
        S[1, 2] = S[2, 1] = -self.nu23 / self.E2
        S[3, 3], S[4, 4], S[5, 5] = 1.0 / self.G23, 1.0 / self.G13, 1.0 / self.G12
        return S

    def stiffness_matrix(self) -> np.ndarray:
        """6×6 elasticity matrix D [Pa] in the material axes."""
        return np.linalg.inv(self.compliance_matrix())


def orientation_matrix(axis1=(1.0, 0.0, 0.0), axis2=(0.0, 1.0, 0.0)) -> np.ndarray:
    """Rotation R whose columns are the material axes 1, 2, 3 expressed in global coordinates.

    ``axis2`` is made orthogonal to ``axis1``; axis 3 = axis1 × axis2.
    """
    a1 = np.asarray(axis1, dtype=float)
    a2 = np.asarray(axis2, dtype=float)
    n1 = np.linalg.norm(a1)
    if not np.isfinite(n1) or n1 == 0.0:
        raise MaterialError(f"orientation axis1 = {axis1!r} must be a finite non-zero vector.")
    a1 = a1 / n1
    a2 = a2 - a1 * (a1 @ a2)
    n2 = np.linalg.norm(a2)
    if not np.isfinite(n2) or n2 < 1e-8:
        raise MaterialError(f"orientation axis2 = {axis2!r} must be finite and not parallel to axis1 = {axis1!r}.")
    a2 = a2 / n2
    return np.column_stack([a1, a2, np.cross(a1, a2)])


_VOIGT = ((0, 0), (1, 1), (2, 2), (1, 2), (2, 0), (0, 1))


def rotate_stiffness(D: np.ndarray, R: np.ndarray) -> np.ndarray:
    """Rotate a 6×6 Voigt stiffness from material axes to global axes.

    ``R[:, k]`` is material axis k in global coordinates, so a global tensor is σ = R σ' Rᵀ. The Bond matrix T
    maps material stress (Voigt) to global stress; for stiffness with engineering strains, D_global = T D Tᵀ.
    """
    T = np.zeros((6, 6))
    for I, (i, j) in enumerate(_VOIGT):
        for J, (k, l) in enumerate(_VOIGT):
            if J < 3:
                T[I, J] = R[i, k] * R[j, l]
            else:
                T[I, J] = R[i, k] * R[j, l] + R[i, l] * R[j, k]
    return T @ D @ T.T


def max_wave_speed(D: np.ndarray, rho: float, directions: int = 2000) -> float:
    """Largest phase speed √(λ_max(Γ(n))/ρ) over propagation directions n [m/s] (PHYSICS §1.3, orthotropic).

    Γ_ik = C_ijkl n_j n_l is the acoustic tensor; it is sampled over a Fibonacci sphere and the result is raised by
    0.5 % to stay an upper bound between samples.
    """
    k = np.arange(directions) + 0.5
    phi = np.arccos(1.0 - 2.0 * k / directions)
    theta = math.pi * (1.0 + 5.0**0.5) * k
    n = np.stack([np.cos(theta) * np.sin(phi), np.sin(theta) * np.sin(phi), np.cos(phi)], axis=1)
    C = np.zeros((3, 3, 3, 3))
    for I, (i, j) in enumerate(_VOIGT):
        for J, (k_, l) in enumerate(_VOIGT):
            for a, b in {(i, j), (j, i)}:
                for c, d in {(k_, l), (l, k_)}:
                    C[a, b, c, d] = D[I, J]
    gamma = np.einsum("ijkl,nj,nl->nik", C, n, n)
    lam_max = np.linalg.eigvalsh(gamma)[:, -1].max()
    return 1.005 * math.sqrt(lam_max / rho)


def _transversely_isotropic(name, E1, E2, nu12, G12, nu23, rho) -> Orthotropic:
    """A unidirectional ply: axis 1 along the fibres, isotropic in the 2–3 plane (G23 = E2 / (2(1 + ν23)))."""
    return Orthotropic(E1, E2, E2, nu12, nu12, nu23, G12, G12, E2 / (2.0 * (1.0 + nu23)), rho, name=name)


# Named materials (SI units). Sources:
#   steel            — EN 1993-1-1 §3.2.6 (E = 210 GPa, ν = 0.3), ρ = 7850 kg/m³.
#   aluminium_6061   — ASM Handbook vol. 2, 6061-T6: E = 68.9 GPa, ν = 0.33, ρ = 2700 kg/m³.
#   carbon_epoxy     — T300/5208 unidirectional ply, Tsai & Hahn, Introduction to Composite Materials (1980),
#                      Table 1.1: E1 = 181 GPa, E2 = 10.3 GPa, ν12 = 0.28, G12 = 7.17 GPa, ρ = 1600 kg/m³;
#                      ν23 = 0.49 assumed (typical matrix-dominated value), transversely isotropic.
#   glass_epoxy      — Scotchply 1002 E-glass/epoxy ply, Tsai & Hahn (1980), Table 1.1: E1 = 38.6 GPa,
#                      E2 = 8.27 GPa, ν12 = 0.26, G12 = 4.14 GPa, ρ = 1800 kg/m³; ν23 = 0.40 assumed.
#   epoxy            — neat epoxy resin, typical values: E = 3.5 GPa, ν = 0.35, ρ = 1200 kg/m³.
#   pvc_foam         — Divinycell H100 core (DIAB datasheet: shear modulus 35 MPa, density 100 kg/m³) taken as
#                      isotropic with ν = 0.3 and E = 2G(1+ν) = 91 MPa, so that the core shear stiffness, which
#                      governs a sandwich beam, is the datasheet's.
MATERIALS = {
    "steel": Isotropic(210e9, 0.3, 7850.0, name="steel"),
    "aluminium_6061": Isotropic(68.9e9, 0.33, 2700.0, name="aluminium_6061"),
    "carbon_epoxy": _transversely_isotropic("carbon_epoxy", 181e9, 10.3e9, 0.28, 7.17e9, 0.49, 1600.0),
    "glass_epoxy": _transversely_isotropic("glass_epoxy", 38.6e9, 8.27e9, 0.26, 4.14e9, 0.40, 1800.0),
    "epoxy": Isotropic(3.5e9, 0.35, 1200.0, name="epoxy"),
    "pvc_foam": Isotropic(91e6, 0.3, 100.0, name="pvc_foam"),
}


def material(name: str):
    """A named material from ``MATERIALS`` (see the sources there), with a clear error for unknown names."""
    if name not in MATERIALS:
        raise MaterialError(f"unknown material '{name}'; the library has {sorted(MATERIALS)} — or define your own "
                            "(Isotropic(E, nu, rho) / Orthotropic(...)).")
    return MATERIALS[name]


def axial_modulus(mat) -> float:
    """Modulus along material axis 1 [Pa] (E for isotropic), as used for a ply in beam theory."""
    return mat.E if isinstance(mat, Isotropic) else mat.E1
