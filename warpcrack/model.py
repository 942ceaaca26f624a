"""Model (time-invariant, on one device) and State (per step), built by ``ModelBuilder``; Control is in loads.

DESIGN §2.2: a builder turns numpy arrays (from gmsh/meshio or by hand) into a Model with a single
``finalize(device)``, the one place where data moves to the device.
"""

from __future__ import annotations

import dataclasses
import logging
import warnings

import numpy as np
import warp as wp

from . import elements as el
from .loads import Amplitude, Constant, Control, LoadError, build_control
from .materials import Isotropic, MaterialError, Orthotropic, max_wave_speed, rotate_stiffness

__all__ = ["ModelBuilder", "Model", "State", "Control", "ElementBlock", "ModelError"]

log = logging.getLogger(__name__)

_DOF_BITS = {"x": 1, "y": 2, "z": 4}
_SHAPE_TOLERANCE = 1e-7  # relative to an element's size: elements closer than this share one stored shape
# largest |γ_Iα − Γ_Iα| (|Γ| = 1) for a hex8R shape to count as a parallelepiped (the butterfly kernel, where
# γ = Γ exactly): the float32 resolution of the stored γ
_PARALLELEPIPED_TOLERANCE = 1e-7
_DEGENERATE = 1e-10  # det J ≤ this × (hex: (size/2)³, tet: size³) is a flat or collapsed element, not a real one
_COINCIDENT = 1e-6  # relative to the smallest element size: nodes closer than this lie at the same place
_OVERCLOSURE = 1e-3  # relative to the local face size: an initial crack-face overlap deeper than this is reported
_LISTED = 8  # how many ids a message lists


class ModelError(ValueError):
    """Invalid model input: what is wrong, where, and what to do."""


def _dof_mask(dofs: str, where: str) -> int:
    dofs = str(dofs).lower()
    if not dofs or any(c not in _DOF_BITS for c in dofs):
        raise ModelError(f"{where}: dofs = {dofs!r}; give a combination of 'x', 'y', 'z' such as 'xyz' or 'z'.")
    mask = 0
    for c in dofs:
        mask |= _DOF_BITS[c]
    return mask


def _is_real(value) -> bool:
    """Whether value is a real number (not a string, bool or None), so that np.isfinite can take it."""
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, (bool, np.bool_))


def _vector3(value, where: str, key: str, unit: str, error=LoadError) -> np.ndarray:
    """A finite 3-vector from value, with a clear error for another shape, non-numbers or NaN/Inf."""
    try:
        v = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise error(f"{where}: {key} = {value!r} is not numbers; give three components {unit}.") from None
    if v.size != 3:
        raise error(f"{where}: {key} must have 3 components (x, y, z) {unit}, got {v.tolist()!r} of shape "
                    f"{v.shape}.")
    v = v.reshape(3)
    if not np.all(np.isfinite(v)):
        raise error(f"{where}: {key} {v.tolist()!r} is not finite; give real components {unit}.")
    return v


@dataclasses.dataclass
class ElementBlock:
    """Elements of one type and one material (host side, before and after finalize).

    Attributes:
        name: Block name (element set), used in messages.
        kind: Element type name (see ``warpcrack.elements.ELEMENT_TYPES``).
        connectivity: Global node ids, shape [element_count, node_count], VTK order.
        material: Isotropic or Orthotropic material.
        orientation: 3×3 matrix whose columns are the material axes in global coordinates (orthotropic only).
        hourglass: ``"stiffness"`` or ``"viscous"`` (hex8r only).
        hourglass_kappa: Hourglass coefficient κ (hex8r only).
        first_element: Global id of the block's first element.
    """

    name: str
    kind: str
    connectivity: np.ndarray
    material: Isotropic | Orthotropic
    orientation: np.ndarray | None = None
    hourglass: str = "stiffness"
    hourglass_kappa: float = 0.05
    first_element: int = 0
    # filled by finalize
    D: np.ndarray | None = None
    elem_shape: np.ndarray | None = None
    shape_K: np.ndarray | None = None
    shape_dt: np.ndarray | None = None
    parallelepiped: bool = False  # hex8R: every shape is a parallelepiped (butterfly force kernel, DESIGN §2.4)
    axis_aligned: bool = False  # hex8R: ... with edges along x, y, z (B = J⁻¹/8 diagonal)
    device_arrays: dict = dataclasses.field(default_factory=dict)

    @property
    def element_count(self) -> int:
        return self.connectivity.shape[0]

    @property
    def type(self) -> el.ElementType:
        return el.element_type(self.kind)


class State:
    """Per-step state of the explicit solver (DESIGN §2.2).

    Attributes:
        u: Displacement u_n [m], shape [node_count], vec3.
        v_half: Half-step velocity v_{n−½} (v_{n+½} after the update) [m/s], shape [node_count], vec3.
        a: Acceleration a_n [m/s²], shape [node_count], vec3.
        f_int: Internal force f_int(u_n) [N], accumulated by the element kernels and consumed by the update.
        f_damp: Damping force (Rayleigh β, bulk viscosity, viscous hourglass) [N], consumed by the update.
        w_ext: Work of external forces per node so far [J], float64.
        w_damp: Energy dissipated by damping per node so far [J], float64.
        energy: Energy slots of ``warpcrack.kernels.energy`` [J], float64.
        clock: ``[t_n, Δt_n, Δt_{n+1}, n]`` (float64).
    """

    def __init__(self, model: "Model"):
        n = model.node_count
        d = model.device
        self.u = wp.zeros(n, dtype=wp.vec3, device=d)
        self.v_half = wp.array(model.initial_velocity.astype(np.float32), dtype=wp.vec3, device=d)
        self.a = wp.zeros(n, dtype=wp.vec3, device=d)
        self.f_int = wp.zeros(n, dtype=wp.vec3, device=d)
        self.f_damp = wp.zeros(n, dtype=wp.vec3, device=d)
        self.w_ext = wp.zeros(n, dtype=wp.float64, device=d)
        self.w_damp = wp.zeros(n, dtype=wp.float64, device=d)
        from .kernels.energy import ENERGY_SLOTS

        self.energy = wp.zeros(ENERGY_SLOTS, dtype=wp.float64, device=d)
        # contact: forces kept for the corrector, penalty force, contact and friction work per node
        nc = n if getattr(model, "contacts", None) else 1
        self.f_ext_n = wp.zeros(nc, dtype=wp.vec3, device=d)
        self.f_damp_n = wp.zeros(nc, dtype=wp.vec3, device=d)
        self.f_contact = wp.zeros(nc, dtype=wp.vec3, device=d)
        self.w_contact = wp.zeros(nc, dtype=wp.float64, device=d)
        self.w_friction = wp.zeros(nc, dtype=wp.float64, device=d)
        self.clock = wp.zeros(4, dtype=wp.float64, device=d)


class Model:
    """Time-invariant model data on one device. Build it with ``ModelBuilder.finalize``.

    Attributes:
        device: The Warp device holding the arrays.
        coords: Reference node coordinates [m], numpy (node_count, 3).
        x0: Reference coordinates on the device [m], shape [node_count], vec3.
        mass: Lumped nodal mass [kg], shape [node_count].
        mass_host: The same as numpy float64.
        blocks: Element blocks with their device arrays.
        node_sets: Named node sets, name → sorted node ids.
        bc_mask, bc_velocity, bc_amplitude: Prescribed dofs (bit 0: x, 1: y, 2: z), velocities [m/s], amplitude.
        stable_dt: Element-wise critical step estimate min_e Δt_e [s] (damping included, no safety factor).
        critical_element: Global id of the element that sets ``stable_dt``.
        alpha, beta: Rayleigh damping C = αM + βK [1/s], [s].
        bulk_viscosity: Linear bulk-viscosity coefficient b1 [-].
        gravity: Gravitational acceleration [m/s²].
        control: Loads (Control).
    """

    node_count: int
    element_count: int

    def node_set(self, name_or_ids, where: str = "node set") -> np.ndarray:
        """Resolve a set name or an id array to node ids, with a clear error for unknown/empty sets."""
        return _resolve_nodes(name_or_ids, self.node_sets, self.node_count, where)

    @property
    def element_ids(self):
        return np.arange(self.element_count)

    def element_block(self, element: int) -> tuple[ElementBlock, int]:
        """(block, local index) of a global element id."""
        for b in self.blocks:
            if b.first_element <= element < b.first_element + b.element_count:
                return b, element - b.first_element
        raise IndexError(f"element {element} is not in this model (0..{self.element_count - 1}).")

    def describe_element(self, element: int) -> str:
        b, k = self.element_block(element)
        centre = self.coords[b.connectivity[k]].mean(axis=0)
        return (f"element {element} ({b.kind}, block '{b.name}', material '{b.material.name}', centre "
                f"[{centre[0]:.4g}, {centre[1]:.4g}, {centre[2]:.4g}] m)")

    def describe_node(self, node: int) -> str:
        x = self.coords[node]
        return f"node {node} at [{x[0]:.4g}, {x[1]:.4g}, {x[2]:.4g}] m"

    def total_mass(self) -> float:
        return float(self.mass_host.sum())

    @property
    def has_damping(self) -> bool:
        """Whether any damping force exists: Rayleigh α or β, bulk viscosity, or a viscous-hourglass block."""
        return (self.alpha > 0.0 or self.beta > 0.0 or self.bulk_viscosity > 0.0
                or any(b.kind == "hex8r" and b.hourglass == "viscous" for b in self.blocks))


def _node_ids(value, where: str) -> np.ndarray:
    """Sorted unique node ids (int64) from a list or array, with a ModelError for what are not integer ids."""
    try:
        raw = np.asarray(value)
    except (TypeError, ValueError):
        raw = np.asarray(None)
    if raw.dtype == bool:
        raise ModelError(f"{where}: got a boolean array; give node ids (e.g. np.flatnonzero(mask)), not a mask.")
    if raw.size and not np.issubdtype(raw.dtype, np.integer):
        integral = np.issubdtype(raw.dtype, np.floating) and np.all(np.isfinite(raw)) and \
            np.all(raw == np.round(raw))
        if not integral:
            shown = np.ravel(raw)[:_LISTED].tolist() if raw.dtype != object else value
            raise ModelError(f"{where}: node ids must be integers in a list or array, got {shown!r}; give a node set "
                             "name or integer node ids.")
    return np.unique(raw.astype(np.int64).ravel())


def _resolve_nodes(name_or_ids, node_sets, node_count, where) -> np.ndarray:
    if isinstance(name_or_ids, str):
        if name_or_ids not in node_sets:
            raise ModelError(f"{where}: unknown node set '{name_or_ids}'; known sets: {sorted(node_sets) or 'none'}. "
                             "Check the name or add the set with add_node_set().")
        ids = node_sets[name_or_ids]
        label = f"node set '{name_or_ids}'"
    else:
        ids = _node_ids(name_or_ids, where)
        label = "node list"
    if ids.size == 0:
        raise ModelError(f"{where}: {label} is empty; a boundary condition or load needs at least one node. Check "
                         "how the set was made (a coordinate test that matched no node?) or leave the condition "
                         "out.")
    if ids.min() < 0 or ids.max() >= node_count:
        bad = ids[(ids < 0) | (ids >= node_count)]
        raise ModelError(f"{where}: {label} has node ids outside 0..{node_count - 1}: {bad[:_LISTED].tolist()}; "
                         "a set must number the model's nodes from 0.")
    return ids


class ModelBuilder:
    """Collects nodes, elements, sets, boundary conditions and loads as numpy data; ``finalize`` uploads them.

    Example::

        b = ModelBuilder()
        b.add_nodes(points)
        b.add_elements("hex8i", hexes, Isotropic(210e9, 0.3, 7850))
        b.add_node_set("clamp", clamp_ids)
        b.fix("clamp")
        b.add_nodal_load("tip", total_force=(0, 0, -100.0), amplitude=HalfSine(50e-6))
        model = b.finalize("cpu")
    """

    def __init__(self):
        self._coords: list[np.ndarray] = []
        self.blocks: list[ElementBlock] = []
        self.node_sets: dict[str, np.ndarray] = {}
        self.element_sets: dict[str, np.ndarray] = {}
        self._bcs: list[tuple[np.ndarray, int, np.ndarray, Amplitude | None, str]] = []
        self._loads: list[tuple[object, np.ndarray | None, np.ndarray | None, Amplitude | None, str]] = []
        self._v0: list[tuple[object, np.ndarray]] = []
        self.contacts: list = []
        self._twins: list[np.ndarray] = []
        self.gravity = np.zeros(3)
        self.alpha = 0.0
        self.beta = 0.0
        self.bulk_viscosity = 0.0

    # --- geometry -----------------------------------------------------------------------------------------
    @property
    def node_count(self) -> int:
        return sum(c.shape[0] for c in self._coords)

    def add_nodes(self, coords) -> np.ndarray:
        """Append nodes [m], shape (n, 3); returns their global ids."""
        try:
            x = np.asarray(coords, dtype=float)
        except (TypeError, ValueError):
            raise ModelError("add_nodes: coordinates must be an (n, 3) array of numbers [m]; the given "
                             f"{type(coords).__name__} could not be read as one.") from None
        if x.ndim != 2 or x.shape[1] != 3:
            raise ModelError(f"add_nodes: coordinates must have shape (n, 3), one row (x, y, z) per node [m], got "
                             f"{x.shape}.")
        bad = np.flatnonzero(~np.isfinite(x).all(axis=1))
        if bad.size:
            raise ModelError(f"add_nodes: node(s) {(bad + self.node_count)[:8].tolist()} have NaN/Inf coordinates "
                             f"(first: {x[bad[0]].tolist()}); give finite x, y, z [m] for every node.")
        first = self.node_count
        self._coords.append(x)
        return np.arange(first, first + x.shape[0])

    def add_elements(self, kind: str, connectivity, material, *, name: str | None = None, orientation=None,
                     hourglass: str = "stiffness", hourglass_kappa: float | None = None) -> np.ndarray:
        """Append a block of elements of one type and material; returns their global element ids.

        Args:
            kind: ``hex8r``, ``hex8``, ``hex8_bbar``, ``hex8i`` or ``tet4``.
            connectivity: Global node ids in VTK order, shape (n, 8) or (n, 4).
            material: ``Isotropic`` or ``Orthotropic``.
            name: Block name (also an element set); defaults to ``block<k>``.
            orientation: Material axes (3×3, columns = axes 1, 2, 3 in global coordinates), orthotropic only.
            hourglass: hex8r hourglass form, ``"stiffness"`` (default) or ``"viscous"``.
            hourglass_kappa: hex8r hourglass coefficient (default 0.05 stiffness, 0.1 viscous).
        """
        etype = el.element_type(kind)
        name = name or f"block{len(self.blocks)}"
        try:
            conn = np.asarray(connectivity)
        except (TypeError, ValueError):
            conn = np.asarray(None)
        if conn.ndim != 2 or conn.shape[1] != etype.node_count:
            raise ModelError(f"element block '{name}': {kind} connectivity must have shape (n, {etype.node_count}), "
                             f"one row of {etype.node_count} node ids per element, got {conn.shape}.")
        if conn.shape[0] == 0:
            raise ModelError(f"element block '{name}': the connectivity holds no elements; give at least one or "
                             "leave the block out.")
        if not np.issubdtype(conn.dtype, np.integer):
            if conn.dtype == bool or not np.issubdtype(conn.dtype, np.number):
                kind_of = "strings" if conn.dtype.kind in "USO" else f"{conn.dtype} values"
                raise ModelError(f"element block '{name}': connectivity must hold integer node ids, got {kind_of} "
                                 f"such as {conn[0].tolist()!r}; give an int array.")
            with np.errstate(invalid="ignore"):
                bad = np.flatnonzero(~(np.isfinite(conn) & (conn == np.round(conn))).all(axis=1))
            if bad.size:
                first_id = sum(b.element_count for b in self.blocks)
                raise ModelError(f"element block '{name}': connectivity must hold integer node ids, but element(s) "
                                 f"{(bad + first_id)[:_LISTED].tolist()} hold {conn[bad[0]].tolist()}; give node ids "
                                 "as integers (an int array).")
        conn = conn.astype(np.int64)
        if not isinstance(material, (Isotropic, Orthotropic)):
            hint = (f" (for a library material use warpcrack.materials.material({material!r}))"
                    if isinstance(material, str) else "")
            got = "None" if material is None else type(material).__name__
            raise MaterialError(f"element block '{name}': material must be Isotropic or Orthotropic, got "
                                f"{got}{hint}; every element needs a material.")
        if hourglass not in ("stiffness", "viscous"):
            raise ModelError(f"element block '{name}': hourglass = {hourglass!r}; use 'stiffness' or 'viscous'.")
        hourglass_kappa_given = hourglass_kappa is not None
        if hourglass_kappa is None:
            hourglass_kappa = 0.05 if hourglass == "stiffness" else 0.1
        if not (_is_real(hourglass_kappa) and np.isfinite(hourglass_kappa) and hourglass_kappa >= 0):
            raise ModelError(f"element block '{name}': hourglass_kappa = {hourglass_kappa!r} must be a finite number "
                             "≥ 0 (0.05 by default for the stiffness form, 0.1 for the viscous form).")
        if orientation is not None:
            try:
                R = np.asarray(orientation, dtype=float)
            except (TypeError, ValueError):
                R = np.full(1, np.nan)
            if R.shape != (3, 3) or not np.all(np.isfinite(R)):
                raise MaterialError(f"element block '{name}': orientation must be a finite 3×3 rotation matrix "
                                    f"(columns = material axes 1, 2, 3), got {np.asarray(orientation).tolist()!r}; "
                                    "build one with materials.orientation_matrix(axis1, axis2).")
            error, det = float(np.abs(R.T @ R - np.eye(3)).max()), float(np.linalg.det(R))
            if error > 1e-6 or det <= 0:
                raise MaterialError(f"element block '{name}': orientation is not a rotation (|RᵀR − I| = "
                                    f"{error:.3g}, det R = {det:.6g}; a rotation has orthonormal columns and det +1, "
                                    "a mirror has det −1); build one with materials.orientation_matrix(axis1, "
                                    "axis2).")
            orientation = R
            if isinstance(material, Isotropic):
                warnings.warn(f"element block '{name}': an orientation has no effect on the isotropic material "
                              f"'{material.name}'; it is ignored. Leave it out, or give the block its orthotropic "
                              "material.", stacklevel=2)
        if etype.name != "hex8r" and (hourglass != "stiffness" or hourglass_kappa_given):
            warnings.warn(f"element block '{name}': hourglass control applies to hex8r only; hourglass = "
                          f"{hourglass!r}, hourglass_kappa = {hourglass_kappa!r} are ignored for {etype.name}.",
                          stacklevel=2)
        first = sum(b.element_count for b in self.blocks)
        block = ElementBlock(name, etype.name, conn, material, orientation, hourglass, float(hourglass_kappa), first)
        self.blocks.append(block)
        ids = np.arange(first, first + conn.shape[0])
        self.element_sets[name] = ids
        return ids

    def add_node_set(self, name: str, node_ids) -> None:
        """Name a set of nodes (e.g. ``clamp``, ``tip``)."""
        if not isinstance(name, str) or not name:
            raise ModelError(f"add_node_set: name = {name!r}; give the set a non-empty string name.")
        self.node_sets[name] = _node_ids(node_ids, f"node set '{name}'")

    def add_node_twins(self, pairs) -> None:
        """Declare node pairs that lie at the same place on purpose (the two sides of a crack), shape (t, 2).

        ``finalize`` warns about coincident nodes that are neither declared here nor twins of a crack given to
        ``add_crack_contact``: they are usually an unmerged mesh. ``Mesh.to_builder`` declares the twins of
        ``split_crack`` by itself.
        """
        ids = np.asarray(pairs)
        if ids.size == 0:
            return
        if ids.ndim != 2 or ids.shape[1] != 2 or not np.issubdtype(ids.dtype, np.integer):
            raise ModelError(f"add_node_twins: give integer (node, twin) pairs of shape (t, 2), got {ids.shape} of "
                             f"{ids.dtype}.")
        self._twins.append(ids.astype(np.int64))

    # --- boundary conditions and loads --------------------------------------------------------------------
    def fix(self, nodes, dofs: str = "xyz") -> None:
        """Clamp dofs of a node set or id list (zero velocity and displacement)."""
        self._prescribe(nodes, (0.0, 0.0, 0.0), dofs, None, f"fix on {nodes!r}" if isinstance(nodes, str) else "fix")

    def prescribe_velocity(self, nodes, velocity, dofs: str = "xyz", amplitude: Amplitude | None = None) -> None:
        """Prescribe v(t) = amplitude(t) · velocity [m/s] on the given dofs."""
        where = f"prescribed velocity on {nodes!r}" if isinstance(nodes, str) else "prescribed velocity"
        self._prescribe(nodes, velocity, dofs, amplitude, where)

    def _prescribe(self, nodes, velocity, dofs, amplitude, where: str) -> None:
        vel = _vector3(velocity, where, "velocity", "[m/s]")
        if amplitude is not None and not isinstance(amplitude, Amplitude):
            raise LoadError(f"{where}: amplitude must be an Amplitude (HalfSine, Step, Tabular, ...), got "
                            f"{amplitude!r}.")
        self._bcs.append((nodes, _dof_mask(dofs, where), vel, amplitude, where))

    def add_nodal_load(self, nodes, force=None, *, total_force=None, amplitude: Amplitude | None = None) -> None:
        """Apply f(t) = amplitude(t) · F on nodes.

        Args:
            nodes: Node set name or ids.
            force: Force per node [N], shape (3,) for all nodes or (n, 3).
            total_force: Resultant [N], shape (3,), split over the nodes in proportion to their lumped mass
                (equal to tributary area for a face of uniform elements).
            amplitude: Amplitude curve (default constant 1).
        """
        where = f"nodal load on {nodes!r}" if isinstance(nodes, str) else "nodal load"
        if (force is None) == (total_force is None):
            raise LoadError(f"{where}: give exactly one of force= (per node) or total_force= (resultant).")
        key = "force" if force is not None else "total_force"
        try:
            value = np.asarray(force if force is not None else total_force, dtype=float)
        except (TypeError, ValueError):
            raise LoadError(f"{where}: {key} = {force if force is not None else total_force!r} is not numbers; give "
                            "(Fx, Fy, Fz) [N].") from None
        if not np.all(np.isfinite(value)):
            raise LoadError(f"{where}: {key} {value.tolist()!r} is not finite; give real components in N.")
        if total_force is not None and value.shape != (3,):
            raise LoadError(f"{where}: total_force must have 3 components (Fx, Fy, Fz) [N], got shape {value.shape}; "
                            "for one force per node use force= with shape (n, 3).")
        if force is not None and value.shape != (3,) and (value.ndim != 2 or value.shape[1] != 3):
            raise LoadError(f"{where}: force must have shape (3,) (the same on every node) or (n, 3) (one row per "
                            f"node) [N], got {value.shape}.")
        if amplitude is not None and not isinstance(amplitude, Amplitude):
            raise LoadError(f"{where}: amplitude must be an Amplitude (HalfSine, Step, ...), got {amplitude!r}.")
        self._loads.append((nodes, value if force is not None else None, value if total_force is not None else None,
                            amplitude, where))

    def set_initial_velocity(self, velocity, nodes=None) -> None:
        """Initial velocity v_0 [m/s]: one vector (3,) or one per node (n, 3), for all nodes or a node set."""
        try:
            vel = np.asarray(velocity, dtype=float)
        except (TypeError, ValueError):
            raise LoadError(f"initial velocity {velocity!r} is not numbers; give (vx, vy, vz) [m/s].") from None
        if vel.shape != (3,) and (vel.ndim != 2 or vel.shape[1] != 3):
            raise LoadError(f"initial velocity must have shape (3,) or (n, 3), got {vel.shape}.")
        if not np.all(np.isfinite(vel)):
            raise LoadError(f"initial velocity{f' on {nodes!r}' if isinstance(nodes, str) else ''} is not finite "
                            f"(NaN/Inf{f', e.g. {vel.tolist()}' if vel.size == 3 else ''}); give real components "
                            "[m/s].")
        self._v0.append((nodes, vel))

    def set_gravity(self, g) -> None:
        """Gravitational acceleration [m/s²], e.g. (0, 0, −9.81)."""
        self.gravity = _vector3(g, "gravity", "acceleration", "[m/s²]")

    def set_rayleigh_damping(self, alpha: float = 0.0, beta: float = 0.0) -> None:
        """Rayleigh damping C = αM + βK (α [1/s], β [s]), DESIGN §1.6."""
        for key, val in (("alpha", alpha), ("beta", beta)):
            if not (_is_real(val) and np.isfinite(val) and val >= 0):
                raise ModelError(f"Rayleigh damping {key} = {val!r} must be a finite number ≥ 0 (α [1/s], β [s]); "
                                 "negative damping feeds energy in and the run blows up. Use 0 for none.")
        self.alpha, self.beta = float(alpha), float(beta)

    def set_bulk_viscosity(self, b1: float) -> None:
        """Linear bulk viscosity p = b1 ρ c_d L_e ε̇_vol (ABAQUS/Explicit's b1; 0.06 there by default)."""
        if not (_is_real(b1) and np.isfinite(b1) and b1 >= 0):
            raise ModelError(f"bulk viscosity b1 = {b1!r} must be a finite number ≥ 0 (ABAQUS/Explicit uses "
                             "0.06); use 0 for none.")
        self.bulk_viscosity = float(b1)

    # --- contact ---------------------------------------------------------------------------------------------
    def add_crack_contact(self, crack, **settings) -> None:
        """Contact between the faces of a crack made by ``warpcrack.crack.split_crack`` (DESIGN §1.8).

        Keyword arguments are ``warpcrack.contact.ContactSettings`` fields: method ('kinematic' | 'penalty'), mu,
        weighting ('balanced' | 'master_slave'), penalty [N/m], skin [m], tolerance, max_iterations, ...
        """
        from .contact import ContactSettings, CrackContactDefinition

        for key in ("plus_faces", "minus_faces", "plus_nodes", "minus_nodes", "front_nodes"):
            if not hasattr(crack, key):
                raise ModelError(f"add_crack_contact: {crack!r} is not a Crack (from warpcrack.crack.split_crack).")
        self.contacts.append(CrackContactDefinition(crack, ContactSettings(**settings)))

    def add_rigid_plane(self, nodes, point, normal, name: str = "plane", **settings) -> None:
        """Contact of the slave ``nodes`` against a fixed rigid plane (outward normal toward the nodes)."""
        from .contact import ContactSettings, RigidPlaneDefinition

        p = _vector3(point, f"rigid plane '{name}'", "point", "[m]", error=ModelError)
        n = _vector3(normal, f"rigid plane '{name}'", "normal", "", error=ModelError)
        if not np.linalg.norm(n) > 0:
            raise ModelError(f"rigid plane '{name}': point {point!r} and normal {normal!r} must be finite, the normal "
                             "non-zero.")
        self.contacts.append(RigidPlaneDefinition(nodes, p, n / np.linalg.norm(n), ContactSettings(**settings),
                                                  name))

    # --- finalize ------------------------------------------------------------------------------------------
    def finalize(self, device: str = "cpu") -> Model:
        """Validate, compute element data and upload everything to ``device`` (the one upload point)."""
        if not self._coords:
            raise ModelError("finalize: the model has no nodes; call add_nodes first.")
        if not self.blocks:
            raise ModelError("finalize: the model has no elements; call add_elements first.")
        coords = np.concatenate(self._coords)
        n = coords.shape[0]
        used = np.zeros(n, dtype=bool)
        for b in self.blocks:
            c = b.connectivity
            if c.min() < 0 or c.max() >= n:
                bad = np.flatnonzero((c < 0).any(1) | (c >= n).any(1))
                ids = c[bad[0]]
                raise ModelError(f"element block '{b.name}': element(s) {(bad + b.first_element)[:8].tolist()} "
                                 f"reference node ids outside 0..{n - 1} (element {bad[0] + b.first_element}: "
                                 f"{ids[(ids < 0) | (ids >= n)].tolist()}); node ids count from 0 over all "
                                 "add_nodes calls. Add the missing nodes or fix the connectivity.")
            srt = np.sort(c, axis=1)
            rep = np.flatnonzero((srt[:, 1:] == srt[:, :-1]).any(axis=1))
            if rep.size:
                raise ModelError(f"element block '{b.name}': element(s) {(rep + b.first_element)[:8].tolist()} "
                                 f"use the same node twice (collapsed/degenerate element; element "
                                 f"{rep[0] + b.first_element}: {c[rep[0]].tolist()}). Give every element "
                                 f"{c.shape[1]} distinct nodes.")
            used[c.ravel()] = True
        unused = np.flatnonzero(~used)
        if unused.size:
            shown = "; ".join(f"node {i} at {_xyz(coords[i])}" for i in unused[:3])
            raise ModelError(f"finalize: {unused.size} node(s) belong to no element (first ids "
                             f"{unused[:8].tolist()}; {shown}); they would have no mass. Remove them from the mesh "
                             "(warpcrack.mesh.read_mesh drops such nodes) or add the elements that use them.")
        for name, ids in self.node_sets.items():
            if ids.size and (ids[0] < 0 or ids[-1] >= n):
                bad = ids[(ids < 0) | (ids >= n)]
                raise ModelError(f"node set '{name}' holds node ids outside 0..{n - 1}: {bad[:_LISTED].tolist()}; "
                                 "a set must number the model's nodes from 0.")
        twins = _check_crack_nodes(self.contacts, self._twins, n)

        model = Model()
        model.device = wp.get_device(device)
        model.coords = coords
        model.node_count = n
        model.element_count = sum(b.element_count for b in self.blocks)
        model.blocks = self.blocks
        model.node_sets = dict(self.node_sets)
        model.element_sets = dict(self.element_sets)
        model.alpha, model.beta, model.bulk_viscosity = self.alpha, self.beta, self.bulk_viscosity
        model.gravity = self.gravity.copy()

        mass = np.zeros(n)
        dt_elem = np.full(model.element_count, np.inf)
        for b in self.blocks:
            me, dts = _prepare_block(b, coords, model)
            np.add.at(mass, b.connectivity.ravel(), me.ravel())
            dt_elem[b.first_element:b.first_element + b.element_count] = dts
        model.mass_host = mass
        model.element_dt = dt_elem
        model.critical_element = int(np.argmin(dt_elem))
        model.stable_dt = float(dt_elem[model.critical_element])
        model.stable_dt_elements = model.stable_dt
        model.contacts = list(self.contacts)
        _penalty_time_step(model, mass)
        _warn_coincident_nodes(model, twins)
        _warn_crack_overclosure(model)

        # boundary conditions
        mask = np.zeros(n, dtype=np.int32)
        bc_vel = np.zeros((n, 3))
        bc_amp = np.full(n, -1, dtype=np.int32)
        amplitudes: list[Amplitude] = []

        def amp_index(amp):
            if amp is None or isinstance(amp, Constant):
                return -1
            for k, a in enumerate(amplitudes):
                if a == amp:
                    return k
            amplitudes.append(amp)
            return len(amplitudes) - 1

        for nodes, m, vel, amp, where in self._bcs:
            ids = _resolve_nodes(nodes, self.node_sets, n, where)
            k = amp_index(amp)
            for c in range(3):
                if not m & (1 << c):
                    continue
                prior = ids[(mask[ids] & (1 << c)) != 0]
                clash = prior[(bc_vel[prior, c] != vel[c]) | (bc_amp[prior] != k)]
                if clash.size:
                    raise ModelError(f"{where}: dof {'xyz'[c]} of {clash.size} node(s) (first {clash[:5].tolist()}, "
                                     f"{_xyz(coords[clash[0]])}) is already prescribed with another value or "
                                     f"amplitude (v_{'xyz'[c]} = {bc_vel[clash[0], c]:.6g} m/s there) by an earlier "
                                     "fix()/prescribe_velocity(); a dof takes one prescription. Leave these dofs out "
                                     "of one of them (dofs=) or split the node sets.")
                bc_vel[ids, c] = vel[c]
            conflict = ids[(bc_amp[ids] >= 0) & (bc_amp[ids] != k) & (mask[ids] != 0)]
            if conflict.size and k != -1:
                raise ModelError(f"{where}: node(s) {conflict[:5].tolist()} already have a prescribed velocity "
                                 "with another amplitude; one amplitude per node is supported.")
            mask[ids] |= m
            if k >= 0:
                bc_amp[ids] = k
        model.bc_mask_host = mask
        model.bc_velocity_host = bc_vel

        # initial velocity
        v0 = np.zeros((n, 3))
        for nodes, vel in self._v0:
            ids = np.arange(n) if nodes is None else _resolve_nodes(nodes, self.node_sets, n, "initial velocity")
            if vel.ndim == 2 and vel.shape[0] != ids.size:
                raise LoadError(f"initial velocity has {vel.shape[0]} rows for {ids.size} nodes.")
            v0[ids] = vel
        scale0 = np.ones(n)
        for k, amp in enumerate(amplitudes):
            scale0[bc_amp == k] = float(amp.evaluate(0.0))
        for c in range(3):
            fixed = (mask & (1 << c)) != 0
            v0[fixed, c] = bc_vel[fixed, c] * scale0[fixed]
        model.initial_velocity = v0

        # loads
        entries_node, entries_force, entries_amp, loads = [], [], [], []
        for nodes, force, total, amp, where in self._loads:
            ids = _resolve_nodes(nodes, self.node_sets, n, where)
            if force is not None:
                F = np.broadcast_to(force, (ids.size, 3)) if force.ndim == 1 else force
                if F.shape != (ids.size, 3):
                    raise LoadError(f"{where}: force has shape {force.shape}; give (3,) or ({ids.size}, 3), one "
                                    f"row per node of the set ({ids.size} nodes).")
            else:
                if total.shape != (3,):
                    raise LoadError(f"{where}: total_force must have 3 components, got shape {total.shape}.")
                w = mass[ids] / mass[ids].sum()
                F = w[:, None] * total[None, :]
            k = amp_index(amp)
            entries_node.append(ids)
            entries_force.append(np.asarray(F, dtype=float))
            entries_amp.append(np.full(ids.size, k, dtype=np.int32))
            loads.append((ids, np.asarray(F, dtype=float), k))
        from .contact import RigidPlaneDefinition

        if not mask.any() and not any(isinstance(c, RigidPlaneDefinition) for c in self.contacts):
            net = sum((F.sum(axis=0) for _, F, _ in loads), np.zeros(3))
            if np.linalg.norm(net) > 0 or np.linalg.norm(self.gravity) > 0:
                warnings.warn("the model has loads but no constrained dof: it will translate (drift) as a rigid "
                              "body. Add a fix()/prescribe_velocity() if that is not intended.", stacklevel=2)

        with wp.ScopedDevice(model.device):
            _upload_model(model, self.blocks, mass, mask, bc_vel, bc_amp, v0)
            model.control = build_control(n, entries_node, entries_force, entries_amp, amplitudes, loads)
        log.info("model: %d nodes, %d elements, stable Δt %.4g s (%s)", n, model.element_count, model.stable_dt,
                 model.describe_element(model.critical_element))
        return model


def _xyz(x) -> str:
    return "(" + ", ".join(f"{v:.6g}" for v in np.asarray(x, dtype=float).ravel()) + ")"


def _check_crack_nodes(contacts, declared, n) -> np.ndarray:
    """The node pairs that coincide on purpose (declared twins and the twins of contact cracks), shape (t, 2);
    refuses a crack whose node ids do not fit the model (a builder made from the mesh before the split)."""
    from .contact import CrackContactDefinition

    pairs = list(declared)
    for c in contacts:
        if not isinstance(c, CrackContactDefinition):
            continue
        crack = c.crack
        ids = np.concatenate([np.ravel(crack.plus_faces), np.ravel(crack.minus_faces)]).astype(np.int64)
        if ids.size and (ids.min() < 0 or ids.max() >= n):
            raise ModelError(f"crack '{getattr(crack, 'name', 'crack')}': its faces use node ids up to "
                             f"{int(ids.max())}, but the model has {n} nodes (0..{n - 1}). Build the model from the "
                             "mesh that split_crack returned (new_mesh.to_builder()), not from the mesh before the "
                             "split.")
        if getattr(crack, "twins", None) is not None:
            pairs.append(np.asarray(crack.twins, dtype=np.int64).reshape(-1, 2))
    twins = np.concatenate(pairs) if pairs else np.zeros((0, 2), dtype=np.int64)
    if twins.size and (twins.min() < 0 or twins.max() >= n):
        raise ModelError(f"add_node_twins: pairs hold node ids outside 0..{n - 1}.")
    return twins


def _element_sizes(model) -> np.ndarray:
    """Longest of the three edges at node 0 of every element [m], shape (element_count,): a length scale that
    needs no gather of all the element coordinates."""
    sizes = []
    for b in model.blocks:
        x0 = model.coords[b.connectivity[:, 0]]
        edges = (1, 2, 3) if b.kind == "tet4" else (1, 3, 4)
        sizes.append(np.max([np.linalg.norm(model.coords[b.connectivity[:, i]] - x0, axis=1) for i in edges], axis=0))
    return np.concatenate(sizes)


def _warn_coincident_nodes(model, twins: np.ndarray) -> None:
    """Warn about nodes at the same place that are not twins of a crack: almost always an unmerged mesh, whose
    parts touch without being connected."""
    from scipy.spatial import cKDTree

    tol = _COINCIDENT * float(_element_sizes(model).min())
    pairs = cKDTree(model.coords).query_pairs(tol, output_type="ndarray")
    if pairs.size and twins.size:
        from scipy.sparse import coo_matrix
        from scipy.sparse.csgraph import connected_components

        n = model.node_count
        graph = coo_matrix((np.ones(twins.shape[0], dtype=np.int8), (twins[:, 0], twins[:, 1])), shape=(n, n))
        _, label = connected_components(graph, directed=False)
        pairs = pairs[label[pairs[:, 0]] != label[pairs[:, 1]]]
    from .contact import CrackContactDefinition

    for c in model.contacts:
        if pairs.size and isinstance(c, CrackContactDefinition):
            # nodes facing each other across the two faces of a contact crack coincide on purpose
            plus, minus = np.zeros((2, model.node_count), dtype=bool)
            plus[np.asarray(c.crack.plus_nodes, dtype=np.int64)] = True
            minus[np.asarray(c.crack.minus_nodes, dtype=np.int64)] = True
            a, b = pairs[:, 0], pairs[:, 1]
            pairs = pairs[~((plus[a] & minus[b]) | (minus[a] & plus[b]))]
    if pairs.size == 0:
        return
    pairs = pairs[np.lexsort(pairs.T[::-1])]
    shown = "; ".join(f"nodes {a} and {b} at {_xyz(model.coords[a])}" for a, b in pairs[:4].tolist())
    warnings.warn(f"finalize: {pairs.shape[0]} pair(s) of distinct nodes lie at the same place (within "
                  f"{tol:.3g} m) and are not twins of a crack: {shown}. Elements on either side of such nodes are "
                  "not connected (an unmerged mesh: the body falls apart there). Merge duplicate nodes in the mesher "
                  "(gmsh: Coherence Mesh), or, if they are the two faces of a crack split beforehand, declare them "
                  "with ModelBuilder.add_node_twins(pairs).", stacklevel=3)


def _warn_crack_overclosure(model) -> None:
    """Warn when the two faces of a contact crack interpenetrate in the initial mesh deeper than _OVERCLOSURE × the
    face size: the contact removes such an overclosure over ``overclosure_steps`` increments, pushing the faces
    apart, which is almost never what a mesh meant."""
    from scipy.spatial import cKDTree

    from . import faces as face_geometry
    from .contact import CrackContactDefinition

    X = model.coords
    for c in model.contacts:
        if not isinstance(c, CrackContactDefinition):
            continue
        crack = c.crack
        slaves = np.setdiff1d(np.asarray(crack.minus_nodes), np.asarray(crack.front_nodes))
        faces = np.asarray(crack.plus_faces)
        if slaves.size == 0 or faces.size == 0:
            continue
        F = X[faces]
        centre = F.mean(axis=1)
        area = face_geometry.area_vectors(F)
        size = face_geometry.sizes(F)
        normal = area / np.maximum(np.linalg.norm(area, axis=1), 1e-300)[:, None]  # outward of '+': toward '−'
        _, f = cKDTree(centre).query(X[slaves])
        d = centre[f] - X[slaves]
        depth = np.einsum("ij,ij->i", d, normal[f])  # > 0: the '−' node lies beyond the '+' face (E5 sign)
        lateral = np.linalg.norm(d - depth[:, None] * normal[f], axis=1)
        rel = np.where(lateral <= size[f], depth / size[f], 0.0)
        deep = np.flatnonzero(rel > _OVERCLOSURE)
        if deep.size == 0:
            continue
        k = deep[np.argmax(rel[deep])]
        node = int(slaves[k])
        warnings.warn(f"crack '{getattr(crack, 'name', 'crack')}': its two faces overlap in the initial mesh by up "
                      f"to {depth[k]:.3g} m ({rel[k]:.3g} × the face size {size[f[k]]:.3g} m) at node {node} at "
                      f"{_xyz(X[node])}; "
                      f"{deep.size} node(s) of its '−' face lie more than {_OVERCLOSURE:g} × the face size beyond "
                      f"the '+' face. The contact removes this overclosure gradually, over overclosure_steps = "
                      f"{c.settings.overclosure_steps} increments, which pushes the faces apart and puts energy in. "
                      "Check the mesh: the faces of a pre-split crack should coincide or be apart, not "
                      "interpenetrate.", stacklevel=3)


def _check_element_geometry(b: ElementBlock, Xs: np.ndarray, inverse: np.ndarray, model) -> None:
    """Refuse elements with det J ≤ 0 (or negligibly small: flat or collapsed) at the centre or at any 2×2×2
    Gauss point (tet4: the one constant Jacobian), naming the element, the point and what to do.

    Checked per distinct shape (``Xs``, shape (S, k, 3); ``inverse`` gives each element's shape): the first element
    of a shape is its representative, so the element named has exactly the det J quoted.
    """
    extent = np.ptp(Xs, axis=1).max(axis=1)
    if b.kind == "tet4":
        points = np.zeros((1, 3))
        det = np.linalg.det(Xs[:, 1:, :] - Xs[:, :1, :])[:, None]
        tol = _DEGENERATE * extent**3
    else:
        points = np.vstack([np.zeros(3), el.GAUSS_2X2X2])
        det = np.stack([np.linalg.det(np.matmul(el._hex8_dshape(xi).T, Xs)) for xi in points], axis=1)
        tol = _DEGENERATE * (0.5 * extent) ** 3
    bad_at = ~(det > tol[:, None])
    bad_shape = bad_at.any(axis=1)
    if not bad_shape.any():
        return
    bad = np.flatnonzero(bad_shape[inverse])
    k = bad[0]
    e = b.first_element + k
    d, t, at = det[inverse[k]], tol[inverse[k]], bad_at[inverse[k]]
    where = f"element block '{b.name}' ({b.kind})"
    ids = (b.first_element + bad)[:_LISTED].tolist()
    if np.all(np.abs(d) <= t):
        what = (f"flat or collapsed (zero volume, det J = {d[0]:.3g} m³: its nodes lie on a plane or a line)",
                "Re-mesh there, or remove the element.")
    elif b.kind == "tet4" or np.all(d < 0):
        what = (f"inverted (det J = {d[0]:.3g} m³ < 0 throughout: its node order is mirrored or it is turned "
                "inside out)", "Fix the node order (VTK: hexahedron bottom face 0-1-2-3 counter-clockwise seen from "
                "the top face 4-5-6-7; tetra 0-1-2 counter-clockwise seen from 3) or the mesh.")
    else:
        j = int(np.flatnonzero(at)[0])
        corner = int(np.argmax(el.HEX8_XI @ points[j]))
        node = int(b.connectivity[k, corner])
        state = "valid" if d[0] > t else "not valid either"
        what = (f"too distorted: det J = {d[j]:.3g} m³ at the Gauss point (ξ, η, ζ) = "
                f"{_xyz(np.round(points[j], 3))} next to its node {corner} ({model.describe_node(node)}), though it "
                f"is {state} at its centre (det J = {d[0]:.3g} m³); {int(at.sum())} of its {points.shape[0]} "
                "integration points (centre included) are non-positive",
                "Improve the mesh there (move that node, split the element, or re-mesh).")
    raise el.ElementError(f"{where}: non-positive Jacobian in element {e}, which is {what[0]}; {bad.size} "
                          f"element(s) like this, first ids {ids}; {model.describe_element(e)}. {what[1]}")


def _penalty_time_step(model, mass) -> None:
    """DESIGN §1.10: penalty springs lower the step to 2/√(ω_max² + k_p (1/m_s + 1/m_m)); kinematic contact does
    not change it (§1.8)."""
    from .contact import CrackContactDefinition

    omega = 2.0 / model.stable_dt
    for c in model.contacts:
        s = c.settings
        if s.method != "penalty":
            continue
        if isinstance(c, CrackContactDefinition):
            inv = 1.0 / mass[c.crack.minus_nodes]
            inv = inv + 1.0 / np.max(mass[c.crack.plus_nodes]) if c.crack.plus_nodes.size else inv
        else:
            inv = 1.0 / mass[_resolve_nodes(c.nodes, model.node_sets, model.node_count, "rigid plane")]
        dt = 2.0 / np.sqrt(omega**2 + s.penalty * inv.max())
        if dt < model.stable_dt:
            log.info("penalty contact lowers the stable step from %.4g s to %.4g s", model.stable_dt, dt)
            model.stable_dt = float(dt)


def _dedupe_shapes(X: np.ndarray):
    """Group elements whose node coordinates are equal up to a translation; returns (first index, inverse)."""
    rel = X - X[:, :1, :]
    size = np.abs(rel).max(axis=(1, 2))
    scale = max(float(size.max()), 1e-300)
    key = np.round(rel.reshape(X.shape[0], -1) / (scale * _SHAPE_TOLERANCE)).astype(np.int64)
    _, first, inverse = np.unique(key, axis=0, return_index=True, return_inverse=True)
    return first, inverse.ravel()


def _prepare_block(b: ElementBlock, coords: np.ndarray, model: Model):
    """Element data per distinct shape, lumped masses (n, k) and element steps (n,) for one block."""
    mat = b.material
    D = mat.stiffness_matrix()
    if isinstance(mat, Orthotropic):
        D = rotate_stiffness(D, b.orientation if b.orientation is not None else np.eye(3))
        c_d = max_wave_speed(D, mat.rho)
    else:
        c_d = mat.dilatational_wave_speed()
    b.D = D
    X = coords[b.connectivity]
    ids = np.arange(b.first_element, b.first_element + b.element_count)
    where = f"element block '{b.name}' ({b.kind})"
    first, inverse = _dedupe_shapes(X)
    Xs = X[first]
    _check_element_geometry(b, Xs, inverse, model)
    b.elem_shape = inverse.astype(np.int32)
    m_shape = el.lumped_mass(b.kind, Xs, mat.rho, where, ids[first])
    kappa_stiff = b.hourglass_kappa if (b.kind == "hex8r" and b.hourglass == "stiffness") else 0.0
    K = el.element_stiffness(b.kind, Xs, D, hourglass_kappa=kappa_stiff, where=where, element_ids=ids[first])
    b.shape_K = K
    omega = el.element_max_frequency(K, m_shape)
    if b.kind == "tet4":
        V, grad = el.tet4_geometry(Xs, where, ids[first])
    else:
        V, grad = el.hex8_volume_and_mean_gradient(Xs, where, ids[first])
    if b.kind == "hex8r":
        # F&B bound; the exact element eigenvalue (hourglass stiffness included) is used if it is stricter
        omega = np.maximum(omega, 2.0 / el.hex8r_stable_dt(grad, c_d))
    # DESIGN §1.3: Δt_e = (2/ω)(√(1+ξ²) − ξ), ξ = α/(2ω) + βω/2 + b1
    xi = model.alpha / (2.0 * omega) + 0.5 * model.beta * omega + model.bulk_viscosity
    b.shape_dt = (2.0 / omega) * (np.sqrt(1.0 + xi * xi) - xi)
    arrays = {"V": V, "grad": grad, "c_d": c_d}
    if b.kind == "hex8r":
        arrays["gamma"] = el.hourglass_vectors(Xs, grad)
        b.parallelepiped = bool(np.abs(arrays["gamma"] - el.HOURGLASS_BASE).max() <= _PARALLELEPIPED_TOLERANCE)
        if b.hourglass == "stiffness":
            arrays["C_hg"] = el.hex8r_hourglass_stiffness(V, grad, D, b.hourglass_kappa)
        else:
            arrays["C_hg"] = el.hex8r_hourglass_viscosity(V, mat.rho, c_d, b.hourglass_kappa)
    b._shape_data = arrays
    return m_shape[inverse], b.shape_dt[inverse]


def stiffness_columns(K) -> wp.array:
    """Device layout of stored K_e (S, n, n) for ``kernels.stored_stiffness``: (S, n, n/4) vec4d, column c of each
    K_e as n/4 consecutive 4-vectors."""
    K = np.asarray(K, dtype=np.float64)
    columns = np.ascontiguousarray(np.swapaxes(K, 1, 2)).reshape(K.shape[0], K.shape[1], K.shape[2] // 4, 4)
    return wp.array(columns, dtype=wp.vec4d)


def _upload_model(model, blocks, mass, mask, bc_vel, bc_amp, v0):
    f32 = np.float32
    model.x0 = wp.array(model.coords.astype(f32), dtype=wp.vec3)
    model.mass = wp.array(mass.astype(f32), dtype=wp.float32)
    model.bc_mask = wp.array(mask, dtype=wp.int32)
    model.bc_velocity = wp.array(bc_vel.astype(f32), dtype=wp.vec3)
    model.bc_amplitude = wp.array(bc_amp, dtype=wp.int32)
    from .kernels.hex8r import mat66

    for b in blocks:
        s = b._shape_data
        rho, cd = b.material.rho, s["c_d"]
        bulk = model.bulk_viscosity * rho * cd * np.cbrt(s["V"])  # b1 ρ c_d L_e [Pa·s]
        grad = s["grad"]
        if b.parallelepiped:
            # b_I = Bᵀ g_I with B = (1/8) Σ_I g_I ⊗ b_I = J⁻¹/8: three rows per shape instead of eight b_I
            grad = np.einsum("Ik,nIj->nkj", el.HEX8_XI, grad) / 8.0
            off_diagonal = grad * (1.0 - np.eye(3))
            b.axis_aligned = bool(np.abs(off_diagonal).max() <= _PARALLELEPIPED_TOLERANCE * np.abs(grad).max())
        d = {
            "elem_nodes": wp.array(b.connectivity.astype(np.int32), dtype=wp.int32),
            "elem_shape": wp.array(b.elem_shape, dtype=wp.int32),
            "shape_b": wp.array(grad.astype(f32), dtype=wp.vec3),
        }
        if b.kind == "hex8r":
            lam_mu = (b.material.lame if isinstance(b.material, Isotropic) else (0.0, 0.0))
            S = s["V"].size
            d["shape_gamma"] = wp.array(s["gamma"].astype(f32), dtype=wp.vec4)
            d["shape_volume"] = wp.array(s["V"].astype(f32), dtype=wp.float32)
            d["shape_hourglass"] = wp.array(s["C_hg"].astype(f32), dtype=wp.float32)
            d["shape_lame"] = wp.array(np.tile(np.asarray(lam_mu, dtype=f32), (S, 1)), dtype=wp.vec2)
            d["shape_D"] = wp.array(np.broadcast_to(b.D.astype(f32), (S, 6, 6)).copy(), dtype=mat66)
            d["shape_bulk"] = wp.array(bulk.astype(f32), dtype=wp.float32)
        else:
            d["shape_K"] = stiffness_columns(b.shape_K)
            d["shape_bulk"] = wp.array((bulk * s["V"]).astype(f32), dtype=wp.float32)
        b.device_arrays = d
        del b._shape_data
    model.initial_velocity = v0
