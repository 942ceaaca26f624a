"""Explicit central-difference solver (DESIGN §1.2, §2.3); the run loop with outputs and guards is
``warpcrack.simulation``.

``ExplicitSolver.step`` reads like the algorithm: internal force → damping → external force → update. Kernel
variants are chosen when the solver is built (DESIGN §2.4) and their launches are recorded once, so a step costs a
handful of pre-packed launches.
"""

from __future__ import annotations

import functools
import logging

import numpy as np
import warp as wp

from .kernels.integrate import (CONTACT_KINEMATIC, CONTACT_NONE, CONTACT_PENALTY, advance_clock,
                                integrate_central_difference_kernel, integrate_free_nodes_kernel,
                                prepare_special_nodes_kernel)
from .model import Model, State

__all__ = ["ExplicitSolver", "DivergenceError", "TimeStepError", "internal_force"]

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
