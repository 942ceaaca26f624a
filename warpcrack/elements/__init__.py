"""Element formulations, one per file, and the registry that names them (PHYSICS §1.4).

* ``hex8r`` — one-point hexahedron with Flanagan–Belytschko hourglass control, a force kernel of its own;
* ``hex8`` (2×2×2 Gauss), ``hex8_bbar`` (B-bar), ``hex8i`` (incompatible modes), ``tet4`` — a stored element
  stiffness K_e per distinct shape, applied by one kernel (``stored_stiffness``).

Each formulation is an ``ElementFormulation`` (``base``): preparation per distinct shape, lumped mass, stable step,
typed device arrays, the force launch and K_e for modal analysis and the implicit solver. The hexahedra share
``hexahedron``. Adding an element is adding its file and its line in ``ELEMENT_TYPES``.
"""

from __future__ import annotations

from .base import ElementError, ElementFormulation
from .hex8 import HEX8
from .hex8_bbar import HEX8_BBAR
from .hex8i import HEX8I
from .hex8r import HEX8R
from .tet4 import TET4

__all__ = ["ElementError", "ElementFormulation", "ELEMENT_TYPES", "element_type"]

ELEMENT_TYPES: dict[str, ElementFormulation] = {f.name: f for f in (HEX8R, HEX8, HEX8_BBAR, HEX8I, TET4)}
"""Every formulation by name: what ``ModelBuilder.add_elements``, ``Mesh.to_builder`` and scene files accept."""


def element_type(name: str) -> ElementFormulation:
    """Look up an element formulation by name (case-insensitive), with a clear error for unknown names."""
    key = str(name).lower()
    if key not in ELEMENT_TYPES:
        raise ElementError(f"unknown element type '{name}'; choose one of {sorted(ELEMENT_TYPES)}.")
    return ELEMENT_TYPES[key]
