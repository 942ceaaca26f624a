"""Contact definitions and the kinematic predictor/corrector launcher (DESIGN §1.7, §1.8, §1.10, §2.3).

Contacts are defined on the builder (``ModelBuilder.add_crack_contact``, ``add_rigid_plane``) and become a
``ContactSystem`` inside the solver: fixed-capacity candidate buffers per slave node filled by a Warp HashGrid
search over the master faces, rebuilt only when a crack node has moved more than half the search skin since the
last build; per step a projection of every slave onto its candidates, the iterated normal correction, the friction
pass (skipped at μ = 0), and the corrector.
"""

from __future__ import annotations

import dataclasses
import logging

import numpy as np
import warp as wp

from .kernels import contact as kc

__all__ = ["ContactSettings", "ContactError", "CrackContactDefinition", "RigidPlaneDefinition", "ContactSystem"]

log = logging.getLogger(__name__)

METHODS = ("kinematic", "penalty")
WEIGHTINGS = ("balanced", "master_slave")
SLIDINGS = ("finite", "small")


class ContactError(RuntimeError):
    """Contact cannot be enforced as asked (pair-buffer overflow, bad settings)."""


@dataclasses.dataclass(frozen=True)
class ContactSettings:
    """How a contact pair is enforced.

    Attributes:
        method: ``"kinematic"`` (DESIGN §1.8, default) or ``"penalty"`` (§1.10, comparison only).
        mu: Coulomb friction coefficient μ ≥ 0 (0 skips the friction pass).
        weighting: ``"balanced"`` (each face acts once as slave with partition ½) or ``"master_slave"`` (the
            '−' face is slave, the '+' face master).
        penalty: Penalty stiffness k_p [N/m] per slave node (penalty method only).
        sliding: ``"finite"`` (default): every increment pairs each slave with its closest master face.
            ``"small"`` (ABAQUS's SMALL SLIDING): the pairs (face and point) found in the first increment are kept
            and the gap is measured along the face's current normal there — for faces that slide much less than
            an element size (a delamination in vibration); a warning says when a slave has slid more than 20 %
            of its face size. Skips the search and the projections after the first increment.
        skin: Search skin [m]; default half the largest master face size.
        tolerance: Residual penetration tolerance relative to the local element size (DESIGN: 1e-6).
        max_iterations: Cap on the normal-correction iterations per increment.
        friction_iterations: Jacobi passes of the friction correction per increment.
        overclosure_steps: Increments over which an initial overclosure is removed.
    """

    method: str = "kinematic"
    mu: float = 0.0
    weighting: str = "balanced"
    penalty: float = 0.0
    sliding: str = "finite"
    skin: float | None = None
    tolerance: float = 1e-6
    max_iterations: int = 50
    friction_iterations: int = 2
    overclosure_steps: int = 100

    def __post_init__(self):
        if self.method not in METHODS:
            raise ValueError(f"contact method {self.method!r}: use one of {METHODS}.")
        if self.weighting not in WEIGHTINGS:
            raise ValueError(f"contact weighting {self.weighting!r}: use one of {WEIGHTINGS}.")
        if self.sliding not in SLIDINGS:
            raise ValueError(f"contact sliding {self.sliding!r}: use one of {SLIDINGS}.")
        if not (np.isfinite(self.mu) and self.mu >= 0):
            raise ValueError(f"friction coefficient mu = {self.mu!r} must be finite and ≥ 0.")
        if self.method == "penalty":
            if not (np.isfinite(self.penalty) and self.penalty > 0):
                raise ValueError(f"penalty contact needs a stiffness penalty > 0 N/m, got {self.penalty!r}.")
            if self.mu > 0:
                raise ValueError("penalty contact is kept for comparison of the normal response only; friction "
                                 "(mu > 0) needs method='kinematic'.")
        if self.skin is not None and not (np.isfinite(self.skin) and self.skin > 0):
            raise ValueError(f"search skin {self.skin!r} must be > 0 m.")
        if not (0 < self.tolerance < 1):
            raise ValueError(f"contact tolerance {self.tolerance!r} must be in (0, 1) (relative to element size).")
        if int(self.max_iterations) < 1 or int(self.friction_iterations) < 1 or int(self.overclosure_steps) < 1:
            raise ValueError("max_iterations, friction_iterations and overclosure_steps must be ≥ 1.")


@dataclasses.dataclass
class CrackContactDefinition:
    """Contact between the two faces of a crack (``warpcrack.crack.Crack``)."""

    crack: object
    settings: ContactSettings


@dataclasses.dataclass
class RigidPlaneDefinition:
    """Slave nodes against a fixed rigid plane through ``point`` with outward normal ``normal``."""

    nodes: object
    point: np.ndarray
    normal: np.ndarray
    settings: ContactSettings
    name: str = "plane"


def _face_size(points: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """√(area) of each face (quads as two triangles; -1 padded triangles)."""
    a, b, c = points[faces[:, 0]], points[faces[:, 1]], points[faces[:, 2]]
    area = 0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1)
    quad = faces[:, 3] >= 0
    if quad.any():
        d = points[faces[quad, 3]]
        area[quad] += 0.5 * np.linalg.norm(np.cross(c[quad] - a[quad], d - a[quad]), axis=1)
    return np.sqrt(area)


class _Direction:
    """One slave set against one master (a face set or a rigid plane), with its buffers on the device."""

    def __init__(self, name, model, slaves, settings, partition, faces=None, plane=None, slave_size=None):
        d = model.device
        self.name = name
        self.settings = settings
        self.partition = float(partition)
        self.slave_ids = np.asarray(slaves, dtype=np.int64)
        self.count = self.slave_ids.size
        self.slaves = wp.array(self.slave_ids.astype(np.int32), dtype=wp.int32, device=d)
        self.plane = plane
        self.gap_buffers = {}  # selections of slaves → (device indices, output buffer) for gather_crack_opening
        self.tolerance_length = wp.array(np.asarray(slave_size, dtype=np.float32), dtype=wp.float32, device=d)
        n = self.count
        self.c_face = wp.full(n, wp.vec4i(-1, -1, -1, -1), dtype=wp.vec4i, device=d)
        self.c_weight = wp.zeros(n, dtype=wp.vec4, device=d)
        self.c_normal = wp.zeros(n, dtype=wp.vec3, device=d)
        self.c_gap = wp.zeros(n, dtype=wp.float32, device=d)
        self.c_w = wp.zeros(n, dtype=wp.float32, device=d)
        self.c_lambda = wp.zeros(n, dtype=wp.float32, device=d)
        self.c_friction = wp.zeros(n, dtype=wp.vec3, device=d)
        self.c_partner = wp.full(n, -1, dtype=wp.int32, device=d)
        index = np.full(model.node_count, -1, dtype=np.int32)
        index[self.slave_ids] = np.arange(n, dtype=np.int32)
        self.slave_index = wp.array(index, dtype=wp.int32, device=d)
        self.mirror = None  # the other direction of a balanced pair
        self.overclosure = wp.zeros(n, dtype=wp.float32, device=d)
        if faces is not None:
            f = np.asarray(faces, dtype=np.int64)
            padded = np.full((f.shape[0], 4), -1, dtype=np.int32)
            padded[:, : f.shape[1]] = f
            self.face_ids = padded
            self.faces = wp.array(padded, dtype=wp.vec4i, device=d)
            self.face_is_quad = wp.array((padded[:, 3] >= 0).astype(np.int32), dtype=wp.int32, device=d)
            X = model.coords
            cent = np.where(padded[:, :, None] >= 0, X[np.maximum(padded, 0)], 0.0).sum(1) / \
                (padded >= 0).sum(1)[:, None]
            reach = np.max(np.where(padded >= 0, np.linalg.norm(X[np.maximum(padded, 0)] - cent[:, None], axis=2),
                                    0.0))
            size = float(_face_size(X, padded).max())
            self.skin = settings.skin if settings.skin is not None else 0.5 * size
            self.radius = float(reach + self.skin)
            # per-face reach (centre to farthest node), with a margin for the strain of the face
            face_reach = 1.05 * np.max(np.where(padded >= 0, np.linalg.norm(X[np.maximum(padded, 0)] - cent[:, None],
                                                                            axis=2), 0.0), axis=1)
            self.face_reach = wp.array(face_reach.astype(np.float32), dtype=wp.float32, device=d)
            self.c_slot = wp.zeros(n, dtype=wp.int32, device=d)
            self.centroids = wp.zeros(f.shape[0], dtype=wp.vec3, device=d)
            self.face_centre = wp.zeros(f.shape[0], dtype=wp.vec3, device=d)
            self.candidates = wp.full((n, kc.CANDIDATES_MAX), -1, dtype=wp.int32, device=d)
            self.candidate_count = wp.zeros(n, dtype=wp.int32, device=d)
            self.u_at_build = wp.zeros(n, dtype=wp.vec3, device=d)
            span = np.ptp(X, axis=0).max()
            dim = int(np.clip(np.ceil(span / self.radius), 8, 128))
            self.grid = wp.HashGrid(dim, dim, dim, device=d)
        else:
            self.faces = None
            self.skin = np.inf
        self.struct = self._struct(model)

    def _struct(self, model) -> kc.ContactDirection:
        """The device view of this direction (its ``mirror`` index is set by the system)."""
        d = model.device
        st = kc.ContactDirection()
        st.kind = int(kc.DIRECTION_PLANE) if self.plane is not None else int(kc.DIRECTION_FACES)
        st.small_sliding = int(self.settings.sliding == "small")
        st.count = self.count
        st.mirror = -1
        st.partition = self.partition
        st.mu = float(self.settings.mu)
        st.overclosure_steps = float(self.settings.overclosure_steps)
        if self.plane is not None:
            st.plane_point = wp.vec3(*np.asarray(self.plane[0], dtype=float))
            st.plane_normal = wp.vec3(*np.asarray(self.plane[1], dtype=float))
        for name in ("slaves", "slave_index", "tolerance_length", "overclosure", "c_face", "c_weight", "c_normal",
                     "c_gap", "c_w", "c_lambda", "c_friction", "c_partner"):
            setattr(st, name, getattr(self, name))
        if self.faces is not None:
            for name in ("faces", "face_is_quad", "face_reach", "centroids", "face_centre", "candidates",
                         "candidate_count", "u_at_build", "c_slot"):
                setattr(st, name, getattr(self, name))
        else:  # a plane reads none of them; empty arrays keep the struct valid on every device
            st.faces = wp.zeros(0, dtype=wp.vec4i, device=d)
            st.face_is_quad = wp.zeros(0, dtype=wp.int32, device=d)
            st.face_reach = wp.zeros(0, dtype=wp.float32, device=d)
            st.centroids = wp.zeros(0, dtype=wp.vec3, device=d)
            st.face_centre = wp.zeros(0, dtype=wp.vec3, device=d)
            st.candidates = wp.zeros((0, int(kc.CANDIDATES_MAX)), dtype=wp.int32, device=d)
            st.candidate_count = wp.zeros(0, dtype=wp.int32, device=d)
            st.u_at_build = wp.zeros(0, dtype=wp.vec3, device=d)
            st.c_slot = wp.zeros(0, dtype=wp.int32, device=d)
        return st

    @property
    def master_node_ids(self) -> np.ndarray:
        return np.unique(self.face_ids[self.face_ids >= 0]) if self.faces is not None else np.zeros(0, np.int64)


class ContactSystem:
    """All contact pairs of a model, with the launches of one increment (DESIGN §2.3).

    Two ways to run one increment, with the same per-constraint functions in the same order:

    * ``fused`` (default on the CPU): the whole correction — projection, partition, the normal passes with their
      convergence test, friction, corrector — is one launch. Warp runs a CPU kernel as a serial loop, so nothing is
      lost by looping inside the kernel, and the ~20 launches and readbacks of an increment are saved (the cost that
      dominates on crack faces of tens to hundreds of nodes).
    * launch per phase (default on CUDA): each pass is a parallel launch over the constraints; the host reads the
      residual after each normal pass.

    Attributes:
        directions: Slave→master sets (two per crack with balanced weighting).
        fused: Whether the increment runs as one launch (see above); may be set before the first step.
        iterations: Normal-correction iterations used in the last increment.
        nonconverged: Increments whose correction stopped at the iteration cap.
        rebuilds: Candidate (hash-grid) rebuilds so far.
    """

    def __init__(self, model, state, fused: bool | None = None):
        self.model = model
        self.state = state
        d = model.device
        self.directions: list[_Direction] = []
        for k, c in enumerate(model.contacts):
            s = c.settings
            if isinstance(c, CrackContactDefinition):
                cr = c.crack
                front = set(np.asarray(cr.front_nodes).tolist())
                minus = np.array([i for i in cr.minus_nodes if i not in front], dtype=np.int64)
                plus = np.array([i for i in cr.plus_nodes if i not in front], dtype=np.int64)
                size_minus = _node_size(model.coords, cr.minus_faces, minus)
                size_plus = _node_size(model.coords, cr.plus_faces, plus)
                if s.weighting == "balanced":
                    a = _Direction(f"{cr.name}:-", model, minus, s, 0.5, faces=cr.plus_faces, slave_size=size_minus)
                    b = _Direction(f"{cr.name}:+", model, plus, s, 0.5, faces=cr.minus_faces, slave_size=size_plus)
                    a.mirror, b.mirror = b, a
                    self.directions += [a, b]
                else:
                    self.directions.append(_Direction(f"{cr.name}:-", model, minus, s, 1.0, faces=cr.plus_faces,
                                                      slave_size=size_minus))
            else:
                nodes = model.node_set(c.nodes, where=f"rigid plane '{c.name}'")
                size = np.full(nodes.size, _mesh_size(model))
                self.directions.append(_Direction(c.name, model, nodes, s, 1.0, plane=(c.point, c.normal),
                                                  slave_size=size))
        for dr in self.directions:
            if dr.mirror is not None:
                dr.struct.mirror = self.directions.index(dr.mirror)
        ids = [dr.slave_ids for dr in self.directions] + [dr.master_node_ids for dr in self.directions]
        self.node_ids = np.unique(np.concatenate(ids)) if ids else np.zeros(0, np.int64)
        self.nodes = wp.array(self.node_ids.astype(np.int32), dtype=wp.int32, device=d)
        n = model.node_count
        self.force_n = wp.zeros(n, dtype=wp.vec3, device=d)
        self.force_t = wp.zeros(n, dtype=wp.vec3, device=d)
        self.dforce = wp.zeros(n, dtype=wp.vec3, device=d)
        self.stats = wp.zeros(kc.STAT_SLOTS, dtype=wp.float32, device=d)
        self.istats = wp.zeros(kc.ISTAT_SLOTS, dtype=wp.int32, device=d)
        self.method = self.directions[0].settings.method if self.directions else "kinematic"
        if any(dr.settings.method != self.method for dr in self.directions):
            raise ContactError("all contact pairs of one model must use the same method (kinematic or penalty).")
        self.friction = any(dr.settings.mu > 0 for dr in self.directions)
        self.nonconverged = 0
        self.rebuilds = 0
        self._iterations = 0
        self._max_residual = 0.0
        self._max_residual_relative = 0.0
        self._last = {}
        self._unread = False  # the fused path leaves its results in stats/istats until they are asked for
        self._capturing = False  # set by the solver while it records a graph of increments
        self._overrun_warned = False
        self.slid = 0  # small sliding: slave-increments found beyond the small-sliding limit
        self._slid_warned = False
        self.sum_stats = wp.zeros(kc.STAT_SLOTS, dtype=wp.float32, device=d)
        self._stale = True
        self.fused = model.device.is_cpu if fused is None else bool(fused)
        g = kc.ContactNodes()
        g.x0, g.mass = model.x0, model.mass
        prescribed = (model.bc_mask.numpy()[:, None] >> np.arange(3)) & 1
        inv_mass = np.where(prescribed != 0, 0.0, 1.0 / model.mass_host[:, None])
        self.inv_mass = wp.array(inv_mass.astype(np.float32), dtype=wp.vec3, device=d)
        g.inv_mass = self.inv_mass
        for name in ("clock", "u", "v_half", "a", "f_ext_n", "f_damp_n", "w_ext", "w_damp", "w_contact",
                     "w_friction", "energy"):
            setattr(g, name, getattr(state, name))
        for name in ("nodes", "force_n", "force_t", "dforce", "stats", "istats"):
            setattr(g, name, getattr(self, name))
        self.device_nodes = g
        self.device_directions = wp.array([dr.struct for dr in self.directions], dtype=kc.ContactDirection,
                                          device=d) if self.directions else None
        # CPU arrays are host memory: one numpy view each serves every readback
        self._views = (self.stats.numpy(), self.istats.numpy()) if d.is_cpu else None
        self._record()

    def _read_stats(self):
        """(stats, istats) as numpy arrays (views on the CPU, copies from a GPU)."""
        return self._views if self._views is not None else (self.stats.numpy(), self.istats.numpy())

    def _zero_slots(self, stat_slots, istat_slots) -> None:
        """Zero chosen statistics slots: in place through the CPU views, by a copy back from a GPU."""
        for array, slots, view in ((self.stats, stat_slots, 0), (self.istats, istat_slots, 1)):
            if not slots:
                continue
            if self._views is not None:
                self._views[view][list(slots)] = 0
            else:
                host = array.numpy()
                host[list(slots)] = 0
                array.assign(host)

    # --- what the last increment did (read from the device statistics on demand after a fused increment) -------
    def _settle(self) -> None:
        if not self._unread:
            return
        self._unread = False
        stats, istats = self._read_stats()
        active = int(istats[kc.ISTAT_ACTIVE])
        self._last = {"active": active, "paired": int(istats[kc.ISTAT_PAIRED]),
                      "penetration_predicted": float(stats[kc.STAT_MAX_PENETRATION])}
        if active == 0:
            self._iterations, self._max_residual, self._max_residual_relative = 0, 0.0, 0.0
            self._last.update(iterations=0, residual_m=0.0)
            return
        self._iterations = int(istats[kc.ISTAT_ITERATIONS])
        self._max_residual = float(stats[kc.STAT_RESIDUAL])
        self._max_residual_relative = float(stats[kc.STAT_MAX_GAP])
        self._last.update(iterations=self._iterations, residual_m=self._max_residual,
                          residual_relative=self._max_residual_relative)

    @property
    def last(self) -> dict:
        """The last increment: active and paired constraints, predicted penetration, iterations, residual [m]."""
        self._settle()
        return self._last

    @property
    def iterations(self) -> int:
        """Normal-correction passes of the last increment (beyond the first)."""
        self._settle()
        return self._iterations

    @property
    def max_residual(self) -> float:
        """Largest penetration left after the last increment's correction [m]."""
        if self._unread:  # the run loop asks every step: no dictionary for that
            stats, istats = self._read_stats()
            return float(stats[kc.STAT_RESIDUAL]) if istats[kc.ISTAT_ACTIVE] else 0.0
        return self._max_residual

    @property
    def max_residual_relative(self) -> float:
        """That residual relative to the local element size."""
        self._settle()
        return self._max_residual_relative

    # --- search --------------------------------------------------------------------------------------------
    def rebuild(self, u) -> None:
        """Refill the candidate buffers from a hash grid over the current master-face centroids."""
        d = self.model.device
        self.istats.zero_()
        for dr in self.directions:
            if dr.faces is None:
                continue
            wp.launch(kc.eval_face_centroids, dim=dr.faces.shape[0], inputs=[dr.faces, self.model.x0, u],
                      outputs=[dr.centroids], device=d)
            dr.grid.build(dr.centroids, dr.radius)
            wp.launch(kc.find_contact_candidates, dim=dr.count,
                      inputs=[dr.grid.id, dr.slaves, dr.faces, self.model.x0, dr.radius, u, dr.centroids],
                      outputs=[dr.candidates, dr.candidate_count, dr.u_at_build, self.istats], device=d)
        overflow = int(self._read_stats()[1][kc.ISTAT_OVERFLOW])
        if overflow:
            raise ContactError(
                f"contact search: {overflow} slave node(s) found more than {int(kc.CANDIDATES_MAX)} candidate master "
                "faces within the search radius; no pair is dropped silently. Reduce the search skin "
                "(ContactSettings.skin) or check for a badly distorted crack-face mesh.")
        self.rebuilds += 1
        self._stale = False

    def _record(self) -> None:
        """Pre-record the launches of one increment (their arguments never change), DESIGN §2.4."""
        m, s, d, g = self.model, self.state, self.model.device, self.device_nodes

        def cmd(kernel, dim, inputs, outputs=()):
            return wp.launch(kernel, dim=dim, inputs=inputs, outputs=list(outputs), device=d, record_cmd=True)

        self._friction_passes = max([dr.settings.friction_iterations for dr in self.directions if dr.settings.mu > 0]
                                    + [0])
        self._tolerance = min(dr.settings.tolerance for dr in self.directions)
        self._max_iterations = max(dr.settings.max_iterations for dr in self.directions)
        self._skin = min(dr.skin for dr in self.directions)
        self._reset = cmd(kc.reset_contact_stats, max(kc.STAT_STEP_SLOTS, kc.ISTAT_STEP_SLOTS), [g])
        self._reset_residual = cmd(kc.reset_contact_residual, 1, [g])
        self._predict_cmds, self._normal_cmds, self._friction_cmds, self._penalty_cmds = [], [], [], []
        self._partition_cmds, self._pair_cmds = [], []
        for k, dr in enumerate(self.directions):
            mirror = (dr.mirror or dr).struct
            if dr.faces is not None:
                self._predict_cmds.append(cmd(kc.eval_contact_face_centres, dr.faces.shape[0], [dr.struct, g]))
            self._predict_cmds.append(cmd(kc.predict_contact, dr.count, [dr.struct, g]))
            if dr.mirror is not None:
                self._partition_cmds.append(cmd(kc.find_mirror_constraints, dr.count, [dr.struct, mirror]))
            if dr.struct.mirror > k:  # each balanced pair once, after both partitions
                self._pair_cmds.append(cmd(kc.pair_contact_normals, dr.count, [dr.struct, mirror, g]))
            self._normal_cmds.append(cmd(kc.correct_contact_normal, dr.count, [dr.struct, mirror, g]))
            if dr.settings.mu > 0:
                self._friction_cmds.append(cmd(kc.correct_contact_friction, dr.count, [dr.struct, mirror, g]))
            for energy in (0, 1):
                self._penalty_cmds.append(cmd(
                    kc.eval_penalty_contact_force, dr.count,
                    [dr.slaves, m.x0, float(dr.settings.penalty), dr.partition, energy, s.u, dr.c_face, dr.c_weight,
                     dr.c_normal, dr.c_gap], [s.f_contact, dr.c_lambda, self.stats]))
        self._sum_cmds = [cmd(kc.sum_contact_forces, dr.count, [dr.c_lambda, dr.c_friction], [self.sum_stats])
                          for dr in self.directions]
        nodes = self.node_ids.size
        self._accumulate_n = cmd(kc.accumulate_contact_force, nodes, [g, 0])
        self._accumulate_t = cmd(kc.accumulate_contact_force, nodes, [g, 1])
        self._apply_cmds = [cmd(kc.apply_contact_correction, nodes, [g, energy]) for energy in (0, 1)]
        self._fused_cmds = {(energy, captured): cmd(
            kc.contact_increment, 1, [self.device_directions, g, 0.5 * self._skin, self._tolerance,
                                      self._max_iterations, self._friction_passes, energy, captured])
            for energy in (0, 1) for captured in (0, 1)} if self.directions else {}

    def _predict(self):
        self._reset.launch()
        for c in self._predict_cmds:
            c.launch()
        for c in self._partition_cmds:
            c.launch()
        for c in self._pair_cmds:  # after every direction's partition: each pair once
            c.launch()
        return self._read_stats()

    def pair(self):
        """Search (rebuilding candidates when stale) and project every slave in the state's configuration."""
        if self._stale:
            self.rebuild(self.state.u)
        stats, istats = self._predict()
        if stats[kc.STAT_STALE] > 0.5 * self._skin:
            self.rebuild(self.state.u)
            stats, istats = self._predict()
        return stats, istats

    # --- kinematic correction ------------------------------------------------------------------------------
    def correct(self, energy: bool) -> None:
        """DESIGN §1.8 steps 2–5 on the predicted state (u*, v*, a*)."""
        if self.fused:
            self._correct_fused(energy)
            return
        self._unread = False
        stats, istats = self.pair()
        if istats[kc.ISTAT_SLID]:
            self._report_sliding()
        active = int(istats[kc.ISTAT_ACTIVE])
        self._last = {"active": active, "paired": int(istats[kc.ISTAT_PAIRED]),
                     "penetration_predicted": float(stats[kc.STAT_MAX_PENETRATION])}
        self._iterations = 0
        self._max_residual = 0.0
        if active == 0:
            self._max_residual_relative = 0.0
            self._last.update(iterations=0, residual_m=0.0)
            if energy:  # the work done by contact so far still belongs in the balance
                self._apply_cmds[1].launch()
            return
        converged = False
        residual = rel = 0.0
        for it in range(self._max_iterations + 1):
            self._reset_residual.launch()
            for c in self._normal_cmds:
                c.launch()
            self._accumulate_n.launch()
            st = self._read_stats()[0]
            rel, residual = float(st[kc.STAT_MAX_GAP]), float(st[kc.STAT_RESIDUAL])
            if it > 0 and rel <= self._tolerance:
                converged = True
                break
            self._iterations = it + 1
        if not converged:
            self.nonconverged += 1
            log.warning("kinematic contact did not converge in %d iterations: residual %.3g of the element size",
                        self._max_iterations, rel)
        self._max_residual = residual
        self._max_residual_relative = rel
        for _ in range(self._friction_passes if self._friction_cmds else 0):
            for c in self._friction_cmds:
                c.launch()
            self._accumulate_t.launch()
        self._apply_cmds[int(energy)].launch()
        self._last.update(iterations=self._iterations, residual_m=residual, residual_relative=rel)

    def _correct_fused(self, energy: bool) -> None:
        """The same increment as one launch (``contact_increment``), relaunched once after a candidate rebuild."""
        if self._capturing:  # no host in between: statistics are read after the captured run (end_captured)
            self._fused_cmds[int(energy), 1].launch()
            return
        if self._stale:
            self.rebuild(self.state.u)
        cmd = self._fused_cmds[int(energy), 0]
        cmd.launch()
        stats, istats = self._read_stats()
        if istats[kc.ISTAT_REBUILD]:
            self.rebuild(self.state.u)
            cmd.launch()
            stats, istats = self._read_stats()
        self._unread = True
        if istats[kc.ISTAT_NONCONVERGED]:
            self.nonconverged += 1
            log.warning("kinematic contact did not converge in %d iterations: residual %.3g of the element size",
                        self._max_iterations, float(stats[kc.STAT_MAX_GAP]))
        if istats[kc.ISTAT_SLID]:
            self._report_sliding()

    # --- captured runs of increments (DESIGN §2.4) -----------------------------------------------------------
    @property
    def capturable(self) -> bool:
        """Whether increments can be replayed from a graph: the one-launch kinematic increment needs no host."""
        return self.fused and self.method == "kinematic" and bool(self.directions)

    def begin_captured(self) -> None:
        """Before a captured run is recorded or replayed: fresh candidates if due, zeroed run statistics."""
        if self._stale:
            self.rebuild(self.state.u)
        self._zero_slots((kc.STAT_STALE_RUN, kc.STAT_RESIDUAL_RUN), (kc.ISTAT_NONCONVERGED_RUN,))

    def end_captured(self) -> float:
        """After a captured run: count its non-converged increments, rebuild the candidates if the run went past
        half the skin, and warn if it went past the full skin (pairs may have been missed). Returns the run's
        largest residual penetration [m]."""
        stats, istats = self._read_stats()
        self._unread = True
        missed = int(istats[kc.ISTAT_NONCONVERGED_RUN])
        if missed:
            self.nonconverged += missed
            log.warning("kinematic contact did not converge in %d iterations in %d increment(s) of a captured run",
                        self._max_iterations, missed)
        stale = float(stats[kc.STAT_STALE_RUN])
        if stale > self._skin and not self._overrun_warned:
            self._overrun_warned = True
            log.warning("contact: a crack node moved %.3g m (more than the search skin %.3g m) inside a captured "
                        "run of increments; candidate faces may have been missed there. Run with graphs=False or a "
                        "larger ContactSettings.skin for motions this fast.", stale, self._skin)
        if stale > 0.5 * self._skin:
            self.rebuild(self.state.u)
        if istats[kc.ISTAT_SLID]:
            self._report_sliding()
        return float(stats[kc.STAT_RESIDUAL_RUN])

    def _report_sliding(self) -> None:
        """Small sliding broken: warn once, then keep counting silently (ISTAT_SLID is zeroed here)."""
        stats, istats = self._read_stats()
        count = int(istats[kc.ISTAT_SLID])
        self.slid += count
        if not self._slid_warned:
            self._slid_warned = True
            log.warning("contact (sliding='small'): a slave node is more than %.0f %% of its face size away from the "
                        "point it was paired with in the first increment; the small-sliding assumption no longer "
                        "holds. Use sliding='finite' for this scene.", 100.0 * float(kc.SMALL_SLIDING_LIMIT))
        self._zero_slots((), (kc.ISTAT_SLID,))

    # --- penalty -------------------------------------------------------------------------------------------
    def penalty_force(self, energy: bool) -> None:
        """DESIGN §1.10: f_N = k_p δ from u_n into state.f_contact (before the update)."""
        self._unread = False
        stats, istats = self.pair()
        self._last = {"active": int(istats[kc.ISTAT_ACTIVE]), "paired": int(istats[kc.ISTAT_PAIRED]),
                      "penetration_predicted": float(stats[kc.STAT_MAX_PENETRATION]), "iterations": 0,
                      "residual_m": float(stats[kc.STAT_MAX_PENETRATION])}
        self._max_residual = float(stats[kc.STAT_MAX_PENETRATION])
        for k in range(len(self.directions)):
            self._penalty_cmds[2 * k + int(energy)].launch()

    def crack_opening(self) -> np.ndarray:
        """Normal gap of every slave node to its partner face [m] (> 0 open), 0 elsewhere, shape (node_count,)."""
        opening = np.zeros(self.model.node_count)
        for dr in self.directions:
            if dr.count == 0:
                continue
            g = self._gaps(dr, "all", np.arange(dr.count, dtype=np.int32))[:, 0]
            ok = np.isfinite(g)
            opening[dr.slave_ids[ok]] = np.maximum(g[ok], 0.0)
        return opening

    def crack_gaps(self, nodes) -> np.ndarray:
        """(opening, sliding) [m] of chosen crack-face nodes at the end of the increment, shape (len(nodes), 2).

        Opening is the normal gap to the partner face (> 0 open, < 0 a penetration left within tolerance);
        sliding is the tangential relative displacement |(u_s − Σ N_k u_k)_T| since the start. NaN for a node
        with no partner face. Each node is taken from the first contact direction where it is a slave.
        """
        nodes = np.asarray(nodes, dtype=np.int64)
        out = np.full((nodes.size, 2), np.nan)
        for dr in self.directions:
            index = dr.slave_index.numpy()[nodes]
            pick = np.flatnonzero((index >= 0) & np.isnan(out[:, 0]))
            if pick.size:
                out[pick] = self._gaps(dr, tuple(nodes[pick].tolist()), index[pick].astype(np.int32))
        return out

    def _gaps(self, dr, key, slaves: np.ndarray) -> np.ndarray:
        cache = dr.gap_buffers
        if key not in cache:
            cache[key] = (wp.array(slaves, dtype=wp.int32, device=self.model.device),
                          wp.zeros((slaves.size, 2), dtype=wp.float32, device=self.model.device))
        points, out = cache[key]
        wp.launch(kc.gather_crack_opening, dim=slaves.size,
                  inputs=[points, dr.slaves, self.model.x0, self.state.u, dr.c_face, dr.c_weight, dr.c_normal,
                          dr.c_gap], outputs=[out], device=self.model.device)
        return out.numpy().astype(np.float64)

    def resultants(self) -> tuple[float, float]:
        """(Σ normal force, Σ friction force magnitude) [N] over all constraints, as applied in the last step."""
        self.sum_stats.zero_()
        for c in self._sum_cmds:
            c.launch()
        st = self.sum_stats.numpy()
        return float(st[kc.STAT_NORMAL_FORCE]), float(st[kc.STAT_FRICTION_FORCE])


def _node_size(points, faces, nodes) -> np.ndarray:
    """Local element size at each node: the mean √area of the faces that use it."""
    faces = np.asarray(faces)
    size = _face_size(points, np.pad(faces, ((0, 0), (0, 4 - faces.shape[1])), constant_values=-1))
    acc = np.zeros(points.shape[0])
    cnt = np.zeros(points.shape[0])
    for k in range(faces.shape[1]):
        np.add.at(acc, faces[:, k], size)
        np.add.at(cnt, faces[:, k], 1)
    out = acc[nodes] / np.maximum(cnt[nodes], 1)
    return np.where(out > 0, out, size.mean())


def _mesh_size(model) -> float:
    """A characteristic element size of the model [m] (cube root of the mean element volume)."""
    return float(np.cbrt(model.mass_host.sum() / max(model.element_count, 1) /
                         np.mean([b.material.rho for b in model.blocks])))
