"""Explicit central-difference solver (DESIGN §1.2, §2.3) and the run loop with outputs and guards.

``ExplicitSolver.step`` reads like the algorithm: internal force → damping → external force → update. Kernel
variants are chosen when the solver is built (DESIGN §2.4) and their launches are recorded once, so a step costs a
handful of pre-packed launches.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import logging
import math
import os
import sys
import time

import numpy as np
import warp as wp

from .kernels.integrate import (CONTACT_KINEMATIC, CONTACT_NONE, CONTACT_PENALTY, advance_clock,
                                integrate_central_difference_kernel, integrate_free_nodes_kernel,
                                prepare_special_nodes_kernel)
from .model import Model, State
from .output import (ContactRecorder, CrackPointRecorder, EnergyRecorder, FieldWriter, HistoryRecorder,
                     energy_record, truncate_csv)

__all__ = ["ExplicitSolver", "Simulation", "RunResult", "DivergenceError", "TimeStepError", "internal_force"]

log = logging.getLogger(__name__)


class DivergenceError(RuntimeError):
    """The run became unstable (NaN/Inf, exploding energy or an energy-balance error above the limit)."""


class TimeStepError(ValueError):
    """A requested Δt above the stable limit (refused unless forced)."""


GRAPH_MAX_STEPS = 64  # longest captured run of plain steps; a run of k steps replays graphs of the powers of 2 in k


class ExplicitSolver:
    """One explicit increment on a fixed model and state (DESIGN §1.2, §2.3).

    Args:
        model: The finalized model.
        state: The state advanced in place.
        control: Loads (default: ``model.control``).
    """

    def __init__(self, model: Model, state: State, control=None):
        self.model = model
        self.state = state
        self.control = control if control is not None else model.control
        self.contact = None
        self._contact_mode = CONTACT_NONE
        if model.contacts:
            from .contact import ContactSystem

            self.contact = ContactSystem(model, state)
            self._contact_mode = CONTACT_PENALTY if self.contact.method == "penalty" else CONTACT_KINEMATIC
        self._steps = {False: self._record(energy=False), True: self._record(energy=True)}
        self._advance = wp.launch(advance_clock, dim=1, inputs=[state.clock], device=model.device, record_cmd=True)
        self._graphs = {}  # steps → captured graph of that many plain steps

    def _element_launches(self, energy: bool) -> list:
        """One recorded launch per block: f_int(u_n) and the damping force, whatever the block's element (the
        formulation's launcher); with ``energy`` also the element energies the kernels own."""
        m, s = self.model, self.state
        return [b.formulation.eval_internal_force(m, b, s, s.f_int, s.f_damp, s.energy if energy else None)
                for b in m.blocks]

    def _record(self, energy: bool) -> tuple[list, list]:
        """(element-force launches, nodal-update launches) of one increment.

        The nodal update of a step without energy bookkeeping and without gravity is split (DESIGN §2.4): the few
        loaded or prescribed nodes are prepared by one small launch, then one branch-free update runs over all
        nodes. Energy steps (and models with gravity) use the general update, which does everything per node.
        """
        m, s, c = self.model, self.state, self.control
        elements = self._element_launches(energy)
        alpha_on, gravity_on = m.alpha > 0.0, bool(np.any(m.gravity != 0.0))
        launch = functools.partial(wp.launch, device=m.device, record_cmd=True)
        if not energy and not gravity_on:
            special = np.flatnonzero((m.bc_mask.numpy() != 0) | (np.diff(c.load_offsets.numpy()) > 0))
            update = []
            if special.size:
                self._special_nodes = wp.array(special.astype(np.int32), dtype=wp.int32, device=m.device)
                update.append(launch(
                    prepare_special_nodes_kernel(alpha_on, self._contact_mode, m.has_damping), dim=special.size,
                    inputs=[self._special_nodes, m.mass, m.bc_mask, m.bc_velocity, m.bc_amplitude, float(m.alpha),
                            c.load_offsets, c.load_force, c.load_amplitude, c.amp_kind, c.amp_params, c.table_t,
                            c.table_v, s.clock, s.v_half, s.f_contact, s.f_int, s.f_damp, s.w_ext, s.f_ext_n]))
            update.append(launch(
                integrate_free_nodes_kernel(alpha_on, self._contact_mode, m.has_damping), dim=m.node_count,
                inputs=[m.mass, float(m.alpha), s.clock, s.f_int, s.f_damp, s.u, s.v_half, s.w_damp, s.f_contact,
                        s.w_contact, s.a, s.f_damp_n]))
            return elements, update
        return elements, self._general_update(energy)

    def _general_update(self, energy: bool) -> list:
        """The nodal update that does everything per node (loads, prescribed motion, gravity, energy terms)."""
        m, s, c = self.model, self.state, self.control
        kernel = integrate_central_difference_kernel(
            energy=energy, alpha_damping=m.alpha > 0.0, gravity=bool(np.any(m.gravity != 0.0)),
            contact=self._contact_mode, damping=m.has_damping)
        return [wp.launch(
            kernel, dim=m.node_count,
            inputs=[m.mass, m.bc_mask, m.bc_velocity, m.bc_amplitude, wp.vec3(*m.gravity.tolist()), float(m.alpha),
                    c.load_offsets, c.load_force, c.load_amplitude, c.amp_kind, c.amp_params, c.table_t, c.table_v,
                    s.clock, s.f_int, s.f_damp, s.u, s.v_half, s.w_ext, s.w_damp, s.f_contact, s.w_contact],
            outputs=[s.a, s.f_ext_n, s.f_damp_n, s.energy], device=m.device, record_cmd=True)]

    def step(self, energy: bool = False) -> None:
        """Advance the state by one increment Δt_{n+1} (the clock's); ``energy`` also fills state.energy at t_n."""
        elements, update = self._steps[energy]
        if energy:
            self.state.energy.zero_()
        # internal force f_int(u_n) and damping force (β K v_{n−½}, bulk viscosity, viscous hourglass)
        for cmd in elements:
            cmd.launch()
        if self._contact_mode == CONTACT_PENALTY:
            # penalty contact force k_p δ(u_n), applied like an external force (DESIGN §1.10)
            self.contact.penalty_force(energy)
        # external force f_ext(t_n), E2 → a_n, E3 → v_{n+½}, E4 → u_{n+1}, prescribed dofs; with kinematic
        # contact this is the predictor a*, v*, u* (DESIGN §1.8 step 1)
        for cmd in update:
            cmd.launch()
        if self._contact_mode == CONTACT_KINEMATIC:
            # search, iterated normal correction, friction, corrector (DESIGN §1.8 steps 2–5)
            self.contact.correct(energy)

    def advance_clock(self) -> None:
        """t_{n+1} = t_n + Δt_{n+1} on the device (after outputs of step n were sampled)."""
        self._advance.launch()

    # --- graphs of plain steps (DESIGN §2.4) ------------------------------------------------------------------
    @property
    def capturable(self) -> bool:
        """Whether plain steps (no energy, no outputs) can run as a captured graph: they need no host decision.
        Kinematic contact can, in its one-launch form (``ContactSystem.capturable``); penalty contact and the
        launch-per-phase contact read statistics back on the host every increment."""
        return self.contact is None or self.contact.capturable

    def run_plain(self, steps: int) -> float:
        """``steps`` × (step without energy, advance the clock), replayed from captured graphs of 2^k steps.

        Warp captures a CUDA graph on a GPU and an operation stream replayed in C++ on the CPU; either way the
        launches of the steps between two outputs cost no Python. Results are those of stepping one by one.
        Returns the largest residual contact penetration of these steps [m] (0 without contact).
        """
        if not self.capturable:
            raise RuntimeError("run_plain: this model's contact cannot run captured steps (see capturable).")
        residual = 0.0
        size = GRAPH_MAX_STEPS
        while steps > 0:
            while size > steps:
                size //= 2
            if self.contact is not None:
                self.contact.begin_captured()
            wp.capture_launch(self._graph(size))
            if self.contact is not None:
                residual = max(residual, self.contact.end_captured())
            steps -= size
        return residual

    def _graph(self, size: int):
        graph = self._graphs.get(size)
        if graph is None:
            device = self.model.device
            if self.contact is not None:
                self.contact._capturing = True
            wp.capture_begin(device=device)
            try:
                for _ in range(size):
                    self.step(energy=False)
                    self.advance_clock()
            finally:
                graph = wp.capture_end(device=device)
                if self.contact is not None:
                    self.contact._capturing = False
            self._graphs[size] = graph
        return graph


def internal_force(model: Model, u, v=None) -> tuple[np.ndarray, np.ndarray]:
    """f_int(u) and the damping force f_damp(v) [N] from the element kernels alone, shapes (node_count, 3).

    Useful for checks (patch tests, rigid-body modes) and for reactions of a given displacement field.
    """
    state = State(model)
    state.u.assign(np.asarray(u, dtype=np.float32).reshape(-1, 3))
    if v is not None:
        state.v_half.assign(np.asarray(v, dtype=np.float32).reshape(-1, 3))
    for b in model.blocks:
        b.formulation.eval_internal_force(model, b, state, state.f_int, state.f_damp).launch()
    return state.f_int.numpy().astype(np.float64), state.f_damp.numpy().astype(np.float64)


@dataclasses.dataclass
class RunResult:
    """What a run produced.

    Attributes:
        steps: Increments taken.
        time: Final time t_N [s].
        dt: Time step used [s] (the last one).
        wall_s: Wall time of the time loop [s].
        history: {set: {"t", "u", "v", "a"}} set-mean histories at the sampling times.
        energy: Energy-balance columns (see ``EnergyRecord.FIELDS``).
        energy_balance_error: Largest balance error seen.
        files: Files written (absolute paths).
        contact: Contact history columns (``ContactRecorder.FIELDS``), empty without contact.
        max_penetration: Largest residual penetration after the contact correction over the run [m].
        contact_stats: Candidate rebuilds, increments whose correction hit the iteration cap, and (small sliding)
            slave-increments found beyond the small-sliding limit.
    """

    steps: int
    time: float
    dt: float
    wall_s: float
    history: dict
    energy: dict
    energy_balance_error: float
    files: list
    contact: dict = dataclasses.field(default_factory=dict)
    max_penetration: float = 0.0
    contact_stats: dict = dataclasses.field(default_factory=dict)

    @property
    def steps_per_second(self) -> float:
        return self.steps / self.wall_s if self.wall_s > 0 else float("nan")


class Simulation:
    """Runs the explicit solver with outputs, a divergence guard and a progress bar.

    Args:
        model: The finalized model.
        dt: Time step [s]; default ``safety × model.stable_dt``.
        safety: Safety factor on the element-wise stable step (default 0.9).
        force_dt: Allow a ``dt`` above the stable estimate (for stability studies).
        output_dir: Directory for ``history.csv`` and ``energy.csv`` (None: keep in memory only).
        history_sets: Node sets whose u, v, a are recorded.
        history_interval: Sampling interval of histories [s] (default every step).
        per_node: Record every node of the history sets, not only set means.
        field_interval: Interval of field frames (``fields.pvd`` + VTU, needs output_dir) [s]; None: none.
        crack_points: Crack-face nodes (ids or a node-set name) whose opening and sliding are recorded with the
            histories (``crack.csv``).
        energy_interval: Interval of the energy-balance output [s] (default: 200 records over the run).
        check_interval: Steps between divergence checks (NaN/Inf, exploding energy, balance error).
        energy_tolerance: Stop when the energy-balance error exceeds this (None: never stop on it).
        explode_factor: Stop when E_kin + E_int exceeds this multiple of the energy put in.
        progress: Show a progress bar (default: only when stderr is a terminal).
        control: Loads (default ``model.control``).
        checkpoint_interval: Write ``checkpoint.npz`` (the full state) to output_dir this often [s]; the run
            also writes one when it ends.
        restart: Continue from ``output_dir/checkpoint.npz``: the state, the clock and the energy bookkeeping are
            restored and the output files continue from the checkpoint time without gaps or duplicates.
        graphs: Run the plain steps between two outputs, checks or checkpoints from captured graphs (CUDA graphs
            on a GPU, Warp's operation-stream replay on the CPU; DESIGN §2.4) where the model allows it (no
            contact, or kinematic contact in its one-launch form). False steps one by one.
    """

    def __init__(self, model: Model, *, dt: float | None = None, safety: float = 0.9, force_dt: bool = False,
                 output_dir: str | None = None, history_sets=(), history_interval: float | None = None,
                 per_node: bool = False, field_interval: float | None = None, crack_points=None,
                 energy_interval: float | None = None, check_interval: int = 20,
                 energy_tolerance: float | None = 0.05, explode_factor: float = 10.0, progress: bool | None = None,
                 control=None, checkpoint_interval: float | None = None, restart: bool = False,
                 graphs: bool = True):
        if not (0.0 < safety <= 1.0):
            raise TimeStepError(f"safety = {safety!r} must be in (0, 1].")
        self.model = model
        self.safety = safety
        if dt is None:
            dt = safety * model.stable_dt
        elif not (np.isfinite(dt) and dt > 0):
            raise TimeStepError(f"dt = {dt!r} must be a positive number of seconds.")
        elif dt > model.stable_dt and not force_dt:
            raise TimeStepError(
                f"dt = {dt:.4g} s is above the stable step {model.stable_dt:.4g} s set by "
                f"{model.describe_element(model.critical_element)}; the run would blow up. Use dt ≤ "
                f"{model.stable_dt:.4g} s (default {safety} × that), or force_dt=True for a stability study.")
        self.dt = float(dt)
        self.state = State(model)
        self.solver = ExplicitSolver(model, self.state, control)
        self.output_dir = output_dir
        if output_dir:
            os.makedirs(output_dir, exist_ok=True)
        self.history_sets = list(history_sets)
        self.history_interval = history_interval
        self.per_node = per_node
        self.energy_interval = energy_interval
        self.check_interval = max(1, int(check_interval))
        self.energy_tolerance = energy_tolerance
        self.explode_factor = explode_factor
        self.progress = progress
        self.step_count = 0
        self.time = 0.0
        self._clock_host = np.zeros(4)
        self._set_clock(dt_prev=0.0, dt_next=self.dt)
        self.checkpoint_interval = checkpoint_interval
        self.graphs = bool(graphs)
        self.max_residual_penetration = 0.0
        checkpoint = None
        if restart:
            checkpoint = self._read_checkpoint()
            for name in ("history.csv", "energy.csv", "contact.csv", "crack.csv"):
                if os.path.isfile(self._path(name)):
                    truncate_csv(self._path(name), checkpoint["time"])
        self.history = HistoryRecorder(model, self.history_sets, self._path("history.csv"), per_node=per_node,
                                       append=restart)
        self.energy = EnergyRecorder(self._path("energy.csv"), append=restart)
        self.contact = (ContactRecorder(self._path("contact.csv"), append=restart)
                        if self.solver.contact is not None else None)
        self.crack_points = None
        if crack_points is not None and self.solver.contact is not None:
            ids = model.node_set(crack_points, where="crack_points")
            self.crack_points = CrackPointRecorder(ids, self._path("crack.csv"), append=restart)
        self.field_interval = field_interval
        self.fields = (FieldWriter(model, output_dir, keep_before=checkpoint["time"] if checkpoint else None)
                       if (field_interval and output_dir) else None)
        if checkpoint is not None:
            self._restore(checkpoint)

    def _path(self, name):
        return os.path.join(self.output_dir, name) if self.output_dir else None

    def _set_clock(self, dt_prev: float, dt_next: float) -> None:
        self._clock_host[:] = (self.time, dt_prev, dt_next, self.step_count)
        self.state.clock.assign(self._clock_host)

    def set_dt(self, dt: float) -> None:
        """Change Δt from the next increment on (E3 handles the change)."""
        if not (np.isfinite(dt) and dt > 0):
            raise TimeStepError(f"dt = {dt!r} must be a positive number of seconds.")
        prev = self.dt if self.step_count else 0.0
        self.dt = float(dt)
        self._set_clock(dt_prev=prev, dt_next=self.dt)

    def _interval_steps(self, interval, default_steps):
        if interval is None:
            return max(1, default_steps)
        if not (np.isfinite(interval) and interval > 0):
            raise ValueError(f"output interval {interval!r} must be a positive number of seconds.")
        return max(1, int(round(interval / self.dt)))

    def run(self, t_end: float | None = None, steps: int | None = None) -> RunResult:
        """Advance to ``t_end`` [s] (or by ``steps`` increments); returns the RunResult.

        Outputs are flushed as the run goes; on divergence they are closed and a DivergenceError is raised.
        """
        if (t_end is None) == (steps is None):
            raise ValueError("run: give exactly one of t_end (s) or steps.")
        if steps is not None and steps < 0:
            raise ValueError(f"run: steps = {steps} must be ≥ 0.")
        if steps is None:
            if not (np.isfinite(t_end) and t_end > self.time):
                raise ValueError(f"run: t_end = {t_end!r} must be after the current time {self.time:.6g} s.")
            steps = int(math.ceil((t_end - self.time) / self.dt - 1e-9))
        hist_every = self._interval_steps(self.history_interval, 1)
        field_every = self._interval_steps(self.field_interval, 0) if self.fields is not None else 0
        ckpt_every = (self._interval_steps(self.checkpoint_interval, 0)
                      if (self.checkpoint_interval and self.output_dir) else 0)
        energy_every = self._interval_steps(self.energy_interval, steps // 200)
        show = self.progress if self.progress is not None else sys.stderr.isatty()
        bar = None
        if show:
            from tqdm import tqdm

            bar = tqdm(total=steps, unit="step", dynamic_ncols=True, mininterval=0.5)
        t0 = time.perf_counter()
        last_bar = t0
        bar_done = 0
        graphs = self.graphs and self.solver.capturable
        periods = [energy_every, self.check_interval, hist_every] + ([field_every] if field_every else [])
        done = 0
        try:
            while done < steps:
                n = self.step_count
                if graphs:
                    # plain steps up to the next one with energy, a check, an output or a checkpoint after it
                    nxt = min([-(-n // p) * p for p in periods] + ([-(-(n + 1) // ckpt_every) * ckpt_every - 1]
                                                                   if ckpt_every else []))
                    k = min(nxt - n, steps - done)
                    if k >= 2:
                        self.max_residual_penetration = max(self.max_residual_penetration, self.solver.run_plain(k))
                        self.step_count += k
                        for _ in range(k):
                            self.time += self.dt
                        done += k
                        if bar is not None and (self.step_count - bar_done >= 1000 or
                                                time.perf_counter() - last_bar > 0.5):
                            bar.update(self.step_count - bar_done)
                            bar_done = self.step_count
                            last_bar = time.perf_counter()
                        continue
                done += 1
                want_energy = n % energy_every == 0
                check = want_energy or n % self.check_interval == 0
                self.solver.step(energy=check)
                if self.solver.contact is not None:
                    self.max_residual_penetration = max(self.max_residual_penetration,
                                                        self.solver.contact.max_residual)
                if n % hist_every == 0:
                    self.history.sample(self.state, self.time)
                    if self.contact is not None:
                        self.contact.add(self.time, self.solver.contact)
                    if self.crack_points is not None:
                        self.crack_points.add(self.time, self.solver.contact)
                if field_every and n % field_every == 0:
                    c = self.solver.contact
                    self.fields.write(self.state, self.time, c.crack_opening() if c is not None else None)
                if check:
                    self._check_energy(want_energy)
                self.solver.advance_clock()
                self.step_count += 1
                self.time += self.dt
                if ckpt_every and self.step_count % ckpt_every == 0:
                    self.save_checkpoint()
                if bar is not None and (self.step_count - bar_done >= 1000 or time.perf_counter() - last_bar > 0.5):
                    now = time.perf_counter()
                    bar.update(self.step_count - bar_done)
                    bar_done = self.step_count
                    last_bar = now
                    err = self.energy.errors[-1] if self.energy.errors else 0.0
                    bar.set_postfix_str(f"t={self.time:.4g}s dt={self.dt:.3g}s E_err={err:.2e}")
            wp.synchronize_device(self.model.device)
        finally:
            if bar is not None:
                bar.update(self.step_count - bar_done)
                bar.close()
            self.history.flush()
        wall = time.perf_counter() - t0
        if self.checkpoint_interval and self.output_dir:
            self.save_checkpoint()
        return self._result(steps, wall)

    # --- checkpoint / restart ------------------------------------------------------------------------------
    def _state_arrays(self) -> dict:
        s = self.state
        arrays = {name: getattr(s, name) for name in ("u", "v_half", "a", "w_ext", "w_damp", "w_contact",
                                                       "w_friction", "clock")}
        c = self.solver.contact
        if c is not None:
            for k, dr in enumerate(c.directions):
                arrays[f"contact{k}_overclosure"] = dr.overclosure
                if dr.settings.sliding == "small":  # the pairs of the first increment are state
                    arrays[f"contact{k}_face"] = dr.c_face
                    arrays[f"contact{k}_weight"] = dr.c_weight
        return arrays

    def save_checkpoint(self, path: str | None = None) -> str:
        """Write the full state to ``output_dir/checkpoint.npz`` (atomically: a crash leaves the previous one)."""
        path = path or self._path("checkpoint.npz")
        if path is None:
            raise ValueError("save_checkpoint needs an output_dir (or a path).")
        self.history.flush()
        data = {name: arr.numpy() for name, arr in self._state_arrays().items()}
        c = self.solver.contact
        meta = {"step_count": self.step_count, "time": self.time, "dt": self.dt,
                "node_count": self.model.node_count, "element_count": self.model.element_count,
                "energy": self.energy.state(), "max_residual_penetration": self.max_residual_penetration,
                "contact": {"rebuilds": c.rebuilds, "nonconverged": c.nonconverged} if c is not None else None}
        tmp = path + ".tmp.npz"
        np.savez(tmp, meta=np.array(json.dumps(meta)), **data)
        os.replace(tmp, path)
        return path

    def _read_checkpoint(self) -> dict:
        path = self._path("checkpoint.npz")
        if path is None or not os.path.isfile(path):
            raise FileNotFoundError(f"restart: no checkpoint.npz in {self.output_dir!r}; run with a checkpoint "
                                    "interval first (Simulation(checkpoint_interval=...); warpcrack run writes "
                                    "one at the end).")
        with np.load(path) as z:
            data = {k: z[k] for k in z.files}
        meta = json.loads(str(data.pop("meta")))
        if meta["node_count"] != self.model.node_count or meta["element_count"] != self.model.element_count:
            raise ValueError(f"restart: {path} is for a model with {meta['node_count']} nodes and "
                             f"{meta['element_count']} elements, this one has {self.model.node_count} and "
                             f"{self.model.element_count}; restart with the scene the run was made with.")
        meta["arrays"] = data
        return meta

    def _restore(self, ckpt: dict) -> None:
        for name, arr in self._state_arrays().items():
            if name not in ckpt["arrays"]:
                raise ValueError(f"restart: the checkpoint has no '{name}' (a different contact setup?).")
            arr.assign(ckpt["arrays"][name])
        self.step_count = int(ckpt["step_count"])
        self.time = float(ckpt["time"])
        self.dt = float(ckpt["dt"])
        self._clock_host[:] = self.state.clock.numpy()
        self.energy.restore(ckpt["energy"])
        self.max_residual_penetration = float(ckpt["max_residual_penetration"])
        c = self.solver.contact
        if c is not None and ckpt.get("contact"):
            c.rebuilds, c.nonconverged = ckpt["contact"]["rebuilds"], ckpt["contact"]["nonconverged"]

    def _check_energy(self, record: bool) -> None:
        values = self.state.energy.numpy()
        rec = energy_record(values, self.time, self.step_count)
        error = self.energy.evaluate(rec) if np.all(np.isfinite(values)) else float("nan")
        if record:
            self.energy.add(rec, error)
        reason = None
        if not np.all(np.isfinite(values)):
            reason = "NaN/Inf in the solution"
        elif self._exploded(rec):
            stored = abs(rec.kinetic) + rec.internal + rec.hourglass
            reason = (f"energy exploded: |E_kin| + E_int = {stored:.4g} J is more than {self.explode_factor:g}× the "
                      f"energy put in ({self.energy.input_scale:.4g} J)")
        elif self.energy_tolerance is not None and error > self.energy_tolerance:
            reason = (f"energy-balance error {error:.3g} exceeds the limit {self.energy_tolerance:g} (E_total "
                      f"{rec.total:.4g} J vs {self.energy.reference:.4g} J at the start)")
        if reason:
            self._diverged(reason)

    def _exploded(self, rec) -> bool:
        """Stored energy far above the energy put in: an unstable mode growing (a passive system cannot do it).

        Uses the kinetic energy of the conserved discrete form (DESIGN §1.9) and the strain energy, both at t_n,
        against the initial energy plus the external work done before t_n.
        """
        stored = abs(rec.kinetic) + rec.internal + rec.hourglass
        return stored > self.explode_factor * self.energy.input_scale and stored > 0.0

    def _diverged(self, reason: str) -> None:
        m = self.model
        v = self.state.v_half.numpy().astype(np.float64)
        u = self.state.u.numpy().astype(np.float64)
        bad = ~np.isfinite(v).all(axis=1) | ~np.isfinite(u).all(axis=1)
        node = int(np.flatnonzero(bad)[0]) if bad.any() else int(np.argmax(np.linalg.norm(v, axis=1)))
        # the element around the worst node with the smallest stable step
        best, best_dt = None, np.inf
        for b in m.blocks:
            hit = np.flatnonzero((b.connectivity == node).any(axis=1))
            if hit.size:
                dts = b.shape_dt[b.elem_shape[hit]]
                k = int(np.argmin(dts))
                if dts[k] < best_dt:
                    best, best_dt = b.first_element + int(hit[k]), dts[k]
        self.close()
        msg = (f"run diverged at step {self.step_count}, t = {self.time:.6g} s, dt = {self.dt:.4g} s "
               f"(stable estimate {m.stable_dt:.4g} s): {reason}. Worst {m.describe_node(node)} "
               f"(|v| = {np.linalg.norm(v[node]):.4g} m/s)")
        if best is not None:
            msg += f", in {m.describe_element(best)} (element stable step {best_dt:.4g} s)"
        msg += ". Reduce dt (or the safety factor), check material constants and contact settings."
        if self.output_dir:
            msg += f" Outputs up to this point are in {self.output_dir}."
        raise DivergenceError(msg)

    HOURGLASS_WARNING_SHARE = 0.1  # ABAQUS's rule of thumb: artificial energy above ~5–10 % of ALLIE is suspect

    def _warn_hourglass(self) -> None:
        e = self.energy.as_arrays()
        if not e["hourglass_J"].size:
            return
        stored = np.max(e["internal_J"] + e["hourglass_J"])
        share = float(np.max(e["hourglass_J"]) / stored) if stored > 0 else 0.0
        if share > self.HOURGLASS_WARNING_SHARE:
            log.warning("hourglass energy reached %.0f %% of the internal energy: the hex8r mesh is too coarse for "
                        "this deformation (use ≥ 4 elements through a bending layer, or hex8i).", 100 * share)

    def _result(self, steps: int, wall: float) -> RunResult:
        self._warn_hourglass()
        files = [p for p in (self.history.path, self.energy.path, self.contact.path if self.contact else None,
                             self.crack_points.path if self.crack_points else None) if p]
        if self.fields is not None:
            files += self.fields.files
        c = self.solver.contact
        return RunResult(steps=steps, time=self.time, dt=self.dt, wall_s=wall, history=self.history.result(),
                         energy=self.energy.as_arrays(), energy_balance_error=self.energy.max_error, files=files,
                         contact=self.contact.as_arrays() if self.contact else {},
                         max_penetration=self.max_residual_penetration,
                         contact_stats={"rebuilds": c.rebuilds, "nonconverged": c.nonconverged,
                                        "small_sliding_exceeded": c.slid} if c else {})

    def close(self) -> None:
        self.history.close()
        self.energy.close()
        if self.contact is not None:
            self.contact.close()
        if self.crack_points is not None:
            self.crack_points.close()
