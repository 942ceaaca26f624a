"""Model (time-invariant, on one device), State (per step) and Control (loads), built by ``ModelBuilder``.

DESIGN §2.2: a builder turns numpy arrays (from gmsh/meshio or by hand) into a Model with a single
``finalize(device)``, the one place where data moves to the device.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import warnings

import numpy as np
import warp as wp

from . import elements as el
from .loads import Amplitude, Constant, LoadError
from .materials import Isotropic, MaterialError, Orthotropic, max_wave_speed, rotate_stiffness

__all__ = ["ModelBuilder", "Model", "State", "Control", "ElementBlock", "ModelError"]

log = logging.getLogger(__name__)

_DOF_BITS = {"x": 1, "y": 2, "z": 4}
_SHAPE_TOLERANCE = 1e-7  # relative to an element's size: elements closer than this share one stored shape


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
    device_arrays: dict = dataclasses.field(default_factory=dict)

    @property
    def element_count(self) -> int:
        return self.connectivity.shape[0]

    @property
    def type(self) -> el.ElementType:
        return el.element_type(self.kind)


@dataclasses.dataclass
class Control:
    """Loads at time t (DESIGN §2.2): nodal loads with amplitude curves, evaluated in the update kernel.

    Attributes:
        load_offsets: CSR row offsets by node into the load entries, shape [node_count + 1].
        load_force: Force of each load entry at amplitude 1 [N], shape [entry_count], vec3.
        load_amplitude: Amplitude index of each entry (−1: constant), shape [entry_count].
        amp_kind, amp_params: Amplitude curve kinds and parameters, shapes [amp_count], [amp_count, 4].
        table_t, table_v: Concatenated tabular amplitude points [s], [-].
        amplitudes: The host-side amplitude objects, by index.
    """

    load_offsets: wp.array
    load_force: wp.array
    load_amplitude: wp.array
    amp_kind: wp.array
    amp_params: wp.array
    table_t: wp.array
    table_v: wp.array
    amplitudes: list
    loads: list

    def external_force(self, t: float, node_count: int) -> np.ndarray:
        """Host-side f_ext(t) [N], shape (node_count, 3) (for checks and post-processing)."""
        f = np.zeros((node_count, 3))
        for nodes, force, amp in self.loads:
            scale = 1.0 if amp < 0 else float(self.amplitudes[amp].evaluate(t))
            np.add.at(f, nodes, force * scale)
        return f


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


def _resolve_nodes(name_or_ids, node_sets, node_count, where) -> np.ndarray:
    if isinstance(name_or_ids, str):
        if name_or_ids not in node_sets:
            raise ModelError(f"{where}: unknown node set '{name_or_ids}'; known sets: {sorted(node_sets) or 'none'}.")
        ids = node_sets[name_or_ids]
        label = f"node set '{name_or_ids}'"
    else:
        ids = np.unique(np.asarray(name_or_ids, dtype=np.int64).ravel())
        label = "node list"
    if ids.size == 0:
        raise ModelError(f"{where}: {label} is empty; a boundary condition or load needs at least one node.")
    if ids.min() < 0 or ids.max() >= node_count:
        raise ModelError(f"{where}: {label} has node ids outside 0..{node_count - 1}.")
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
        x = np.asarray(coords, dtype=float)
        if x.ndim != 2 or x.shape[1] != 3:
            raise ModelError(f"add_nodes: coordinates must have shape (n, 3), got {x.shape}.")
        bad = np.flatnonzero(~np.isfinite(x).all(axis=1))
        if bad.size:
            raise ModelError(f"add_nodes: node(s) {(bad + self.node_count)[:8].tolist()} have NaN/Inf coordinates.")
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
        conn = np.asarray(connectivity)
        if conn.ndim != 2 or conn.shape[1] != etype.node_count:
            raise ModelError(f"element block '{name}': {kind} connectivity must have shape (n, {etype.node_count}), "
                             f"got {conn.shape}.")
        if not np.issubdtype(conn.dtype, np.integer):
            if not np.all(np.isfinite(conn)) or np.any(conn != np.round(conn)):
                raise ModelError(f"element block '{name}': connectivity must hold integer node ids.")
        conn = conn.astype(np.int64)
        if not isinstance(material, (Isotropic, Orthotropic)):
            raise MaterialError(f"element block '{name}': material must be Isotropic or Orthotropic, got "
                                f"{type(material).__name__}; every element needs a material.")
        if hourglass not in ("stiffness", "viscous"):
            raise ModelError(f"element block '{name}': hourglass = {hourglass!r}; use 'stiffness' or 'viscous'.")
        if hourglass_kappa is None:
            hourglass_kappa = 0.05 if hourglass == "stiffness" else 0.1
        if not (np.isfinite(hourglass_kappa) and hourglass_kappa >= 0):
            raise ModelError(f"element block '{name}': hourglass_kappa = {hourglass_kappa!r} must be ≥ 0.")
        if orientation is not None:
            R = np.asarray(orientation, dtype=float)
            if R.shape != (3, 3) or not np.allclose(R.T @ R, np.eye(3), atol=1e-6) or np.linalg.det(R) <= 0:
                raise MaterialError(f"element block '{name}': orientation must be a proper rotation (3×3, "
                                    "orthonormal columns, det +1); build one with materials.orientation_matrix.")
            orientation = R
        first = sum(b.element_count for b in self.blocks)
        block = ElementBlock(name, etype.name, conn, material, orientation, hourglass, float(hourglass_kappa), first)
        self.blocks.append(block)
        ids = np.arange(first, first + conn.shape[0])
        self.element_sets[name] = ids
        return ids

    def add_node_set(self, name: str, node_ids) -> None:
        """Name a set of nodes (e.g. ``clamp``, ``tip``)."""
        ids = np.unique(np.asarray(node_ids, dtype=np.int64).ravel())
        self.node_sets[str(name)] = ids

    # --- boundary conditions and loads --------------------------------------------------------------------
    def fix(self, nodes, dofs: str = "xyz") -> None:
        """Clamp dofs of a node set or id list (zero velocity and displacement)."""
        self.prescribe_velocity(nodes, (0.0, 0.0, 0.0), dofs=dofs)

    def prescribe_velocity(self, nodes, velocity, dofs: str = "xyz", amplitude: Amplitude | None = None) -> None:
        """Prescribe v(t) = amplitude(t) · velocity [m/s] on the given dofs."""
        where = f"prescribed velocity on {nodes!r}" if isinstance(nodes, str) else "prescribed velocity"
        vel = np.asarray(velocity, dtype=float).reshape(3)
        if not np.all(np.isfinite(vel)):
            raise LoadError(f"{where}: velocity {velocity!r} is not finite.")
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
        value = np.asarray(force if force is not None else total_force, dtype=float)
        if not np.all(np.isfinite(value)):
            raise LoadError(f"{where}: force {value.tolist()!r} is not finite.")
        if amplitude is not None and not isinstance(amplitude, Amplitude):
            raise LoadError(f"{where}: amplitude must be an Amplitude (HalfSine, Step, ...), got {amplitude!r}.")
        self._loads.append((nodes, value if force is not None else None, value if total_force is not None else None,
                            amplitude, where))

    def set_initial_velocity(self, velocity, nodes=None) -> None:
        """Initial velocity v_0 [m/s]: one vector (3,) or one per node (n, 3), for all nodes or a node set."""
        vel = np.asarray(velocity, dtype=float)
        if vel.shape != (3,) and (vel.ndim != 2 or vel.shape[1] != 3):
            raise LoadError(f"initial velocity must have shape (3,) or (n, 3), got {vel.shape}.")
        if not np.all(np.isfinite(vel)):
            raise LoadError("initial velocity is not finite (NaN/Inf).")
        self._v0.append((nodes, vel))

    def set_gravity(self, g) -> None:
        """Gravitational acceleration [m/s²], e.g. (0, 0, −9.81)."""
        g = np.asarray(g, dtype=float).reshape(3)
        if not np.all(np.isfinite(g)):
            raise LoadError(f"gravity {g.tolist()!r} is not finite.")
        self.gravity = g

    def set_rayleigh_damping(self, alpha: float = 0.0, beta: float = 0.0) -> None:
        """Rayleigh damping C = αM + βK (α [1/s], β [s]), DESIGN §1.6."""
        for key, val in (("alpha", alpha), ("beta", beta)):
            if not (np.isfinite(val) and val >= 0):
                raise ModelError(f"Rayleigh damping {key} = {val!r} must be finite and ≥ 0.")
        self.alpha, self.beta = float(alpha), float(beta)

    def set_bulk_viscosity(self, b1: float) -> None:
        """Linear bulk viscosity p = b1 ρ c_d L_e ε̇_vol (ABAQUS/Explicit's b1; 0.06 there by default)."""
        if not (np.isfinite(b1) and b1 >= 0):
            raise ModelError(f"bulk viscosity b1 = {b1!r} must be finite and ≥ 0.")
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

        p = np.asarray(point, dtype=float).reshape(3)
        n = np.asarray(normal, dtype=float).reshape(3)
        if not (np.all(np.isfinite(p)) and np.all(np.isfinite(n)) and np.linalg.norm(n) > 0):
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
                raise ModelError(f"element block '{b.name}': element(s) {(bad + b.first_element)[:8].tolist()} "
                                 f"reference node ids outside 0..{n - 1}.")
            srt = np.sort(c, axis=1)
            rep = np.flatnonzero((srt[:, 1:] == srt[:, :-1]).any(axis=1))
            if rep.size:
                raise ModelError(f"element block '{b.name}': element(s) {(rep + b.first_element)[:8].tolist()} "
                                 "use the same node twice (collapsed/degenerate element).")
            used[c.ravel()] = True
        unused = np.flatnonzero(~used)
        if unused.size:
            raise ModelError(f"finalize: {unused.size} node(s) belong to no element (first ids "
                             f"{unused[:8].tolist()}); they would have no mass. Remove them from the mesh.")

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
                    raise ModelError(f"{where}: dof {'xyz'[c]} of {clash.size} node(s) (first {clash[:5].tolist()}) "
                                     "is already prescribed with another value or amplitude.")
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
                    raise LoadError(f"{where}: force has shape {force.shape}; give (3,) or ({ids.size}, 3).")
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
            model.control = _build_control(model, n, entries_node, entries_force, entries_amp, amplitudes, loads)
        log.info("model: %d nodes, %d elements, stable Δt %.4g s (%s)", n, model.element_count, model.stable_dt,
                 model.describe_element(model.critical_element))
        return model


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
        if b.hourglass == "stiffness":
            arrays["C_hg"] = el.hex8r_hourglass_stiffness(V, grad, D, b.hourglass_kappa)
        else:
            arrays["C_hg"] = el.hex8r_hourglass_viscosity(V, mat.rho, c_d, b.hourglass_kappa)
    b._shape_data = arrays
    return m_shape[inverse], b.shape_dt[inverse]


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
        d = {
            "elem_nodes": wp.array(b.connectivity.astype(np.int32), dtype=wp.int32),
            "elem_shape": wp.array(b.elem_shape, dtype=wp.int32),
            "shape_b": wp.array(s["grad"].astype(f32), dtype=wp.vec3),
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
            d["shape_K"] = wp.array(b.shape_K.astype(f32), dtype=wp.float32)
            d["shape_bulk"] = wp.array((bulk * s["V"]).astype(f32), dtype=wp.float32)
        b.device_arrays = d
        del b._shape_data
    model.initial_velocity = v0


def _build_control(model, n, entries_node, entries_force, entries_amp, amplitudes, loads) -> Control:
    if entries_node:
        node = np.concatenate(entries_node)
        force = np.concatenate(entries_force)
        amp = np.concatenate(entries_amp)
    else:
        node = np.zeros(0, dtype=np.int64)
        force = np.zeros((0, 3))
        amp = np.zeros(0, dtype=np.int32)
    order = np.argsort(node, kind="stable")
    offsets = np.zeros(n + 1, dtype=np.int32)
    np.add.at(offsets, node + 1, 1)
    offsets = np.cumsum(offsets).astype(np.int32)
    kinds = np.array([a.kind for a in amplitudes] or [0], dtype=np.int32)
    params = np.zeros((max(len(amplitudes), 1), 4))
    tt, tv = [0.0], [0.0]
    for k, a in enumerate(amplitudes):
        table = a.table()
        if table is not None:
            params[k, :2] = (len(tt), len(table[0]))
            tt.extend(table[0].tolist())
            tv.extend(table[1].tolist())
        else:
            p = a.params()
            params[k, :len(p)] = p
    return Control(
        load_offsets=wp.array(offsets, dtype=wp.int32),
        load_force=wp.array(force[order].astype(np.float32).reshape(-1, 3), dtype=wp.vec3),
        load_amplitude=wp.array(amp[order], dtype=wp.int32),
        amp_kind=wp.array(kinds, dtype=wp.int32),
        amp_params=wp.array(params, dtype=wp.float64),
        table_t=wp.array(np.asarray(tt), dtype=wp.float64),
        table_v=wp.array(np.asarray(tv), dtype=wp.float64),
        amplitudes=amplitudes,
        loads=loads,
    )
