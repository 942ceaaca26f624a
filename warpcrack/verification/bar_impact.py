"""Elastic bar striking a rigid wall (VERIFICATION rung 14), kinematic contact against a rigid plane.

L = 0.2 m, square section 0.02 m, E = 200 GPa, ν = 0.3, ρ = 8000 kg/m³, lateral displacements constrained (so the
wave speed is c_p = √(E(1−ν)/(ρ(1+ν)(1−2ν))) = 5801 m/s), initial gap 2 mm, v₀ = 100 m/s toward the wall.
Analytic: contact starts at gap/v₀ = 20 µs, lasts 2L/c_p = 68.95 µs, contact stress ρ c_p v₀ = 4.64 GPa.
``examples/bar_impact.py`` runs it and plots the contact force; ``examples/compare_methods.py`` and
``benchmarks/stress.py`` reuse the model.
"""

from __future__ import annotations

import numpy as np

from ..materials import Isotropic
from ..mesh import Layer, box_mesh

__all__ = ["L", "A_SIDE", "GAP", "V0", "BAR", "p_wave_speed", "analytic", "build_model"]

L, A_SIDE, GAP, V0 = 0.2, 0.02, 2e-3, 100.0
BAR = Isotropic(2e11, 0.3, 8000.0, name="steel")


def p_wave_speed(mat=BAR) -> float:
    """Dilatational wave speed c_p = √((λ + 2μ)/ρ) of the laterally constrained bar [m/s]."""
    lam, mu = mat.lame
    return float(np.sqrt((lam + 2 * mu) / mat.rho))


def analytic(v0=V0):
    """Onset gap/v₀ [s], duration 2L/c_p [s] and contact stress ρ c_p v₀ [Pa] of the first contact."""
    c = p_wave_speed()
    return {"analytic_onset_s": GAP / v0, "analytic_duration_s": 2 * L / c,
            "analytic_contact_stress_pa": BAR.rho * c * v0}


def build_model(nx=100, element="hex8r", device="cpu", method="kinematic", penalty=0.0, v0=V0):
    """The bar of ``nx`` elements moving at −v₀ along x toward the wall x = −gap (contact ``method``: kinematic or
    penalty with stiffness ``penalty`` [N/m]), finalized on ``device``."""
    mesh = box_mesh(L, A_SIDE, [Layer(A_SIDE, 1, "bar", BAR)], nx, 1)
    builder = mesh.to_builder(element=element)
    builder.fix(np.arange(mesh.points.shape[0]), dofs="yz")  # laterally constrained bar
    builder.set_initial_velocity((-v0, 0.0, 0.0))
    builder.add_rigid_plane("xmin", point=(-GAP, 0.0, 0.0), normal=(1.0, 0.0, 0.0), name="wall", method=method,
                            penalty=penalty)
    return builder.finalize(device)
