"""hex8r: the one-point (uniform strain) hexahedron with Flanagan–Belytschko hourglass control (F&B 1981;
PHYSICS §1.4), evaluated by the force kernel of ``warpcrack.kernels.hex8r`` from its mean gradient b and hourglass
vectors γ; its launcher is here.

K_e (for modal analysis, the implicit solver and the stable step) is the one-point stiffness plus the
stiffness-form hourglass term C_hg Σ_α γ_α γ_αᵀ ⊗ I₃: the operator the force kernel applies.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import warp as wp

from ..kernels.hex8r import eval_hex8r_internal_force_kernel, mat66
from ..materials import Isotropic
from .base import stack_stiffness, strain_displacement
from .hexahedron import REFERENCE_NODES, Hexahedron, volume_and_mean_gradient

__all__ = ["Hex8R", "HEX8R", "Hex8RShapes", "Hex8RArrays", "HOURGLASS_BASE", "hourglass_vectors", "hourglass_modulus",
           "hourglass_stiffness", "hourglass_viscosity", "element_stiffness", "stable_dt",
           "eval_hex8r_internal_force"]

# largest |γ_Iα − Γ_Iα| (|Γ| = 1) for a shape to count as a parallelepiped (the butterfly kernel, where γ = Γ
# exactly): the float32 resolution of the stored γ
PARALLELEPIPED_TOLERANCE = 1e-7

HOURGLASS_BASE = np.stack(
    [
        REFERENCE_NODES[:, 1] * REFERENCE_NODES[:, 2],
        REFERENCE_NODES[:, 2] * REFERENCE_NODES[:, 0],
        REFERENCE_NODES[:, 0] * REFERENCE_NODES[:, 1],
        REFERENCE_NODES[:, 0] * REFERENCE_NODES[:, 1] * REFERENCE_NODES[:, 2],
    ],
    axis=1,
)
"""Hourglass base vectors Γ_α (F&B 1981): ηζ, ζξ, ξη, ξηζ at the nodes, shape (8, 4)."""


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


def hourglass_stiffness(V, b, D, kappa: float) -> np.ndarray:
    """Stiffness-form hourglass coefficient C_hg [N/m] per element (F&B 1981 scaling).

    C_hg = κ (λ+2μ) V (b_Ij b_Ij) / 8; with this normalisation κ ≈ 0.14 reproduces the fully integrated stiffness
    of a cube's bending hourglass mode (ν = 0.3), so the default κ = 0.05 stiffens hourglass modes to about a third
    of that.
    """
    return kappa * hourglass_modulus(D) * V * np.einsum("nIj,nIj->n", b, b) / 8.0


def hourglass_viscosity(V, rho, c_d, kappa: float) -> np.ndarray:
    """Viscous-form hourglass coefficient C_v = κ ρ c_d V^{2/3} / 4 [kg/s] per element (F&B 1981)."""
    return kappa * rho * c_d * np.cbrt(V) ** 2 / 4.0


def element_stiffness(X: np.ndarray, D, hourglass_kappa: float = 0.05, where: str = "hex8r",
                      element_ids=None) -> np.ndarray:
    """One-point stiffness Bᵀ D B V plus the stiffness-form hourglass term [N/m], shape (n, 24, 24)."""
    X = np.asarray(X, dtype=float)
    n = X.shape[0]
    D = stack_stiffness(D, n)
    V, b = volume_and_mean_gradient(X, where, element_ids)
    B = strain_displacement(b)
    K = np.einsum("nai,nab,nbj->nij", B, D, B) * V[:, None, None]
    gam = hourglass_vectors(X, b)
    C = hourglass_stiffness(V, b, D, hourglass_kappa)
    Ghg = np.einsum("nIa,nJa->nIJ", gam, gam) * C[:, None, None]
    K += np.einsum("nIJ,ij->nIiJj", Ghg, np.eye(3)).reshape(n, 24, 24)
    return K


def stable_dt(b: np.ndarray, c_d) -> np.ndarray:
    """Flanagan–Belytschko element step Δt_e = 1 / (c_d √(2 b_Ij b_Ij)) [s] (PHYSICS §1.3).

    With b the mean gradient (F&B's B divided by V); a cube of side h gives h/(√3 c_d).
    """
    return 1.0 / (np.asarray(c_d) * np.sqrt(2.0 * np.einsum("nIj,nIj->n", b, b)))


@dataclasses.dataclass
class Hex8RShapes:
    """Host data of a hex8r block's S distinct shapes that ``upload`` puts on the device."""

    volume: np.ndarray
    """Volume V [m³], shape (S,)."""
    mean_gradient: np.ndarray
    """Mean gradient b_I [1/m], shape (S, 8, 3)."""
    hourglass_vectors: np.ndarray
    """F&B hourglass vectors γ_Iα [-], shape (S, 8, 4)."""
    hourglass: np.ndarray
    """Hourglass coefficient C_hg [N/m] (stiffness form) or C_v [kg/s] (viscous form), shape (S,)."""
    wave_speed: float
    """Largest wave speed c_d of the material [m/s]."""
    parallelepiped: bool
    """Every shape is a parallelepiped (γ = Γ to float32 resolution)."""


@dataclasses.dataclass
class Hex8RArrays:
    """Device arrays of a hex8r block (S distinct shapes), and which kernel path their layout is for."""

    elem_nodes: wp.array2d
    """Global node ids of each element in VTK order, shape [element_count, 8], int32."""
    elem_shape: wp.array
    """Distinct shape of each element, shape [element_count], int32."""
    shape_b: wp.array2d
    """Mean gradient b_I [1/m], shape [S, 8], vec3; on the parallelepiped path the rows of B = J⁻¹/8 instead, shape
    [S, 3], vec3 (b_I = Bᵀ g_I)."""
    shape_gamma: wp.array2d
    """Hourglass vectors γ_Iα [-], shape [S, 8], vec4 (not read on the parallelepiped path, where γ = Γ)."""
    shape_volume: wp.array
    """Volume V [m³], shape [S], float32."""
    shape_hourglass: wp.array
    """Hourglass coefficient: C_hg [N/m] (stiffness form) or C_v [kg/s] (viscous form), shape [S], float32."""
    shape_lame: wp.array
    """Lamé constants (λ, μ) [Pa] (isotropic; zeros otherwise), shape [S], vec2."""
    shape_D: wp.array
    """Material stiffness D in global axes [Pa], Voigt order, shape [S], mat66 (orthotropic path)."""
    shape_bulk: wp.array
    """Bulk-viscosity coefficient b1 ρ c_d L_e [Pa·s] (0 without bulk viscosity), shape [S], float32."""
    parallelepiped: bool = False
    """Every shape is a parallelepiped: the butterfly path (ARCHITECTURE §2.4), ``shape_b`` holds B's rows."""
    axis_aligned: bool = False
    """... with edges along x, y, z (B diagonal): the axis-aligned butterfly path."""


def eval_hex8r_internal_force(model, block, state_in, f_int_out, f_damp_out, energy_out=None, *,
                              kernel_factory=eval_hex8r_internal_force_kernel, compensated=False) -> wp.Launch:
    """Recorded launch of the hex8r force of one block: f_int(u_n) into ``f_int_out``; β K v, bulk viscosity and a
    viscous hourglass force into ``f_damp_out``; with ``energy_out`` also the stiffness-form hourglass energy.
    ``kernel_factory``: the kernel family (same specialisations and arguments), e.g. the finite-strain one;
    ``compensated``: its kernels also read u's compensation ``state_in.u_comp`` (after u; PHYSICS §1.9)."""
    a = block.arrays
    kernel = kernel_factory(
        orthotropic=not block.material.isotropic, viscous_hourglass=block.hourglass == "viscous",
        beta_damping=model.beta > 0.0, bulk_viscosity=model.bulk_viscosity > 0.0, energy=energy_out is not None,
        parallelepiped=a.parallelepiped, axis_aligned=a.axis_aligned)
    energy = energy_out if energy_out is not None else state_in.energy
    return wp.launch(kernel, dim=block.element_count,
                     inputs=[a.elem_nodes, a.elem_shape, a.shape_b, a.shape_gamma, a.shape_volume, a.shape_hourglass,
                             a.shape_lame, a.shape_D, a.shape_bulk, float(model.beta), state_in.u]
                     + ([state_in.u_comp] if compensated else []) + [state_in.v_half],
                     outputs=[f_int_out, f_damp_out, energy], device=model.device, record_cmd=True)


class Hex8R(Hexahedron):
    """One-point hexahedron with hourglass control: the cheapest element per update, the explicit workhorse."""

    name = "hex8r"
    hourglass_control = True

    def stiffness(self, X, D, *, hourglass_kappa: float = 0.05, where=None, element_ids=None):
        return element_stiffness(X, D, hourglass_kappa, where or self.name, element_ids)

    def block_stiffness(self, block, X, where, element_ids):
        kappa = block.hourglass_kappa if block.hourglass == "stiffness" else 0.0
        return self.stiffness(X, block.D, hourglass_kappa=kappa, where=where, element_ids=element_ids)

    def max_frequency(self, block, K, m, b, c_d):
        # F&B bound; the exact element eigenvalue (hourglass stiffness included) is used if it is stricter
        return np.maximum(super().max_frequency(block, K, m, b, c_d), 2.0 / stable_dt(b, c_d))

    def centre_strain(self, block, X):
        """B of the mean gradient b: the uniform strain the element carries (the hourglass modes carry none)."""
        _, b = volume_and_mean_gradient(np.asarray(X, dtype=float), f"element block '{block.name}' ({self.name})")
        return strain_displacement(b)

    def modal_warning(self, block):
        if block.hourglass == "viscous":
            return ("hex8r with viscous hourglass control has no hourglass stiffness; its 12 hourglass modes per "
                    "element appear as zero-frequency modes.")
        return None

    def has_damping_force(self, block):
        return block.hourglass == "viscous"

    def shape_data(self, block, X, V, b, K, c_d) -> Hex8RShapes:
        gamma = hourglass_vectors(X, b)
        if block.hourglass == "stiffness":
            C_hg = hourglass_stiffness(V, b, block.D, block.hourglass_kappa)
        else:
            C_hg = hourglass_viscosity(V, block.material.rho, c_d, block.hourglass_kappa)
        parallelepiped = bool(np.abs(gamma - HOURGLASS_BASE).max() <= PARALLELEPIPED_TOLERANCE)
        return Hex8RShapes(volume=V, mean_gradient=b, hourglass_vectors=gamma, hourglass=C_hg, wave_speed=c_d,
                           parallelepiped=parallelepiped)

    def upload(self, model, block, data: Hex8RShapes) -> Hex8RArrays:
        f32 = np.float32
        V = data.volume
        S = V.size
        bulk = model.bulk_viscosity * block.material.rho * data.wave_speed * np.cbrt(V)  # b1 ρ c_d L_e [Pa·s]
        grad = data.mean_gradient
        axis_aligned = False
        if data.parallelepiped:
            # b_I = Bᵀ g_I with B = (1/8) Σ_I g_I ⊗ b_I = J⁻¹/8: three rows per shape instead of eight b_I
            grad = np.einsum("Ik,nIj->nkj", REFERENCE_NODES, grad) / 8.0
            off_diagonal = grad * (1.0 - np.eye(3))
            axis_aligned = bool(np.abs(off_diagonal).max() <= PARALLELEPIPED_TOLERANCE * np.abs(grad).max())
        lam_mu = block.material.lame if isinstance(block.material, Isotropic) else (0.0, 0.0)
        return Hex8RArrays(
            elem_nodes=wp.array(block.connectivity.astype(np.int32), dtype=wp.int32, device=model.device),
            elem_shape=wp.array(block.elem_shape, dtype=wp.int32, device=model.device),
            shape_b=wp.array(grad.astype(f32), dtype=wp.vec3, device=model.device),
            shape_gamma=wp.array(data.hourglass_vectors.astype(f32), dtype=wp.vec4, device=model.device),
            shape_volume=wp.array(V.astype(f32), dtype=wp.float32, device=model.device),
            shape_hourglass=wp.array(data.hourglass.astype(f32), dtype=wp.float32, device=model.device),
            shape_lame=wp.array(np.tile(np.asarray(lam_mu, dtype=f32), (S, 1)), dtype=wp.vec2,
                                device=model.device),
            shape_D=wp.array(np.broadcast_to(block.D.astype(f32), (S, 6, 6)).copy(), dtype=mat66,
                             device=model.device),
            shape_bulk=wp.array(bulk.astype(f32), dtype=wp.float32, device=model.device),
            parallelepiped=data.parallelepiped,
            axis_aligned=axis_aligned,
        )

    def eval_internal_force(self, model, block, state_in, f_int_out, f_damp_out, energy_out=None):
        return eval_hex8r_internal_force(model, block, state_in, f_int_out, f_damp_out, energy_out)


HEX8R = Hex8R()
