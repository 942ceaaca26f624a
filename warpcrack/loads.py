"""Amplitude curves and nodal loads (ARCHITECTURE §2.2 Control).

An amplitude is a dimensionless a(t) that scales a load or a prescribed velocity. The same curves are evaluated on
the host (``evaluate``, for plots and tests) and on the device (``warpcrack.kernels.amplitude``).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import warp as wp

from .kernels.amplitude import (AMP_CONSTANT, AMP_HALF_SINE, AMP_SMOOTH_STEP, AMP_STEP, AMP_TABULAR, AMP_TRIANGLE,
                                ControlArrays)

__all__ = ["Amplitude", "Constant", "Step", "HalfSine", "Triangle", "SmoothStep", "Tabular", "LoadError", "Control",
           "build_control"]


class LoadError(ValueError):
    """Invalid load, amplitude or boundary condition."""


def _finite(name, value):
    try:
        if isinstance(value, (str, bytes)) or any(isinstance(v, (str, bytes)) for v in np.ravel(value)):
            raise TypeError
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise LoadError(f"{name} = {value!r} is not a number or an array of numbers; give real numbers in SI "
                        "units (floats, not strings).") from None
    if not np.all(np.isfinite(array)):
        raise LoadError(f"{name} = {value!r} is not finite; give real numbers in SI units.")


class Amplitude:
    """Base class: ``kind`` (device code, ``kernels.amplitude.AMP_*``), ``params`` (up to 4 floats), ``evaluate(t)``."""

    kind: int = AMP_CONSTANT

    def params(self) -> tuple[float, ...]:
        return ()

    def evaluate(self, t):
        raise NotImplementedError

    def table(self):
        """(times, values) for tabular curves, else None."""
        return None


@dataclasses.dataclass(frozen=True)
class Constant(Amplitude):
    """a(t) = 1."""

    kind = AMP_CONSTANT

    def evaluate(self, t):
        return np.ones_like(np.asarray(t, dtype=float))


@dataclasses.dataclass(frozen=True)
class Step(Amplitude):
    """a(t) = 0 before ``t0`` [s], 1 from then on."""

    t0: float = 0.0
    kind = AMP_STEP

    def __post_init__(self):
        _finite("Step.t0", self.t0)

    def params(self):
        return (self.t0,)

    def evaluate(self, t):
        return (np.asarray(t, dtype=float) >= self.t0).astype(float)


@dataclasses.dataclass(frozen=True)
class HalfSine(Amplitude):
    """a(t) = sin(π (t − t0)/T) for t0 ≤ t ≤ t0 + T, 0 elsewhere: a short impact pulse of duration T [s]."""

    duration: float
    t0: float = 0.0
    kind = AMP_HALF_SINE

    def __post_init__(self):
        _finite("HalfSine.duration", self.duration)
        _finite("HalfSine.t0", self.t0)
        if self.duration <= 0:
            raise LoadError(f"HalfSine.duration = {self.duration!r} must be > 0 s.")

    def params(self):
        return (self.t0, self.duration)

    def evaluate(self, t):
        s = (np.asarray(t, dtype=float) - self.t0) / self.duration
        return np.where((s >= 0) & (s <= 1), np.sin(np.pi * np.clip(s, 0, 1)), 0.0)


@dataclasses.dataclass(frozen=True)
class Triangle(Amplitude):
    """Symmetric triangle of duration T [s] starting at t0, peak 1 at t0 + T/2."""

    duration: float
    t0: float = 0.0
    kind = AMP_TRIANGLE

    def __post_init__(self):
        _finite("Triangle.duration", self.duration)
        _finite("Triangle.t0", self.t0)
        if self.duration <= 0:
            raise LoadError(f"Triangle.duration = {self.duration!r} must be > 0 s.")

    def params(self):
        return (self.t0, self.duration)

    def evaluate(self, t):
        s = (np.asarray(t, dtype=float) - self.t0) / self.duration
        return np.where((s >= 0) & (s <= 1), 1.0 - np.abs(2.0 * s - 1.0), 0.0)


@dataclasses.dataclass(frozen=True)
class SmoothStep(Amplitude):
    """Quintic smooth ramp from 0 at t0 to 1 at t1 [s] (ABAQUS SMOOTH STEP), held at 1 after t1."""

    t0: float
    t1: float
    kind = AMP_SMOOTH_STEP

    def __post_init__(self):
        _finite("SmoothStep.t0", self.t0)
        _finite("SmoothStep.t1", self.t1)
        if not self.t1 > self.t0:
            raise LoadError(f"SmoothStep needs t1 > t0, got t0={self.t0!r}, t1={self.t1!r}.")

    def params(self):
        return (self.t0, self.t1)

    def evaluate(self, t):
        s = np.clip((np.asarray(t, dtype=float) - self.t0) / (self.t1 - self.t0), 0.0, 1.0)
        return s**3 * (10.0 - 15.0 * s + 6.0 * s * s)


@dataclasses.dataclass(frozen=True)
class Tabular(Amplitude):
    """Piecewise-linear a(t) through (times [s], values); held at the end values outside the table."""

    times: tuple
    values: tuple
    kind = AMP_TABULAR

    def __post_init__(self):
        _finite("Tabular.times", self.times)
        _finite("Tabular.values", self.values)
        t = np.asarray(self.times, dtype=float)
        v = np.asarray(self.values, dtype=float)
        if t.ndim != 1 or t.shape != v.shape or t.size < 1:
            raise LoadError(f"Tabular needs two 1-D sequences of equal length ≥ 1, got {t.shape} and {v.shape}.")
        if np.any(np.diff(t) <= 0):
            k = int(np.flatnonzero(np.diff(t) <= 0)[0])
            raise LoadError(f"Tabular.times must be strictly increasing, but times[{k}] = {float(t[k])!r} s is "
                            f"followed by times[{k + 1}] = {float(t[k + 1])!r} s; sort the points by time and drop "
                            "repeated times (a jump needs two distinct times, e.g. t and t + 1e-9 s).")
        object.__setattr__(self, "times", tuple(t.tolist()))
        object.__setattr__(self, "values", tuple(v.tolist()))

    def table(self):
        return np.asarray(self.times), np.asarray(self.values)

    def evaluate(self, t):
        return np.interp(np.asarray(t, dtype=float), self.times, self.values)


@dataclasses.dataclass
class Control:
    """Loads at time t (ARCHITECTURE §2.2): nodal loads with amplitude curves, evaluated in the update kernel.

    Attributes:
        load_offsets: CSR row offsets by node into the load entries, int32, shape [node_count + 1].
        load_force: Force of each load entry at amplitude 1 [N], vec3 (float32), shape [entry_count].
        load_amplitude: Amplitude index of each entry (−1: constant 1), int32, shape [entry_count].
        amp_kind: Kind of each amplitude curve (``kernels.amplitude.AMP_*``), int32, shape [amp_count].
        amp_params: Parameters of each curve (times in s; for tables: first point and count), float64,
            shape [amp_count, 4].
        table_t: Times of the concatenated tabular amplitude points [s], float64, shape [point_count].
        table_v: Values of those points [-], float64, shape [point_count].
        amplitudes: The host-side amplitude objects, by index.
        loads: The host-side loads (node ids, force at amplitude 1 [N], amplitude index), for ``external_force``.
        arrays: The device arrays above as one ``kernels.amplitude.ControlArrays`` struct, the kernels' argument.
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
    arrays: ControlArrays = dataclasses.field(init=False, repr=False)

    def __post_init__(self):
        self.arrays = ControlArrays()
        for name in ("load_offsets", "load_force", "load_amplitude", "amp_kind", "amp_params", "table_t", "table_v"):
            setattr(self.arrays, name, getattr(self, name))

    def external_force(self, t: float, node_count: int) -> np.ndarray:
        """Host-side f_ext(t) [N], shape (node_count, 3) (for checks and post-processing)."""
        f = np.zeros((node_count, 3))
        for nodes, force, amp in self.loads:
            scale = 1.0 if amp < 0 else float(self.amplitudes[amp].evaluate(t))
            np.add.at(f, nodes, force * scale)
        return f


def build_control(n, entries_node, entries_force, entries_amp, amplitudes, loads, device=None) -> Control:
    """Control of ``n`` nodes from the load entries (node, force at amplitude 1, amplitude index) and the amplitude
    curves: the entries sorted into CSR rows by node, the curves' kinds, parameters and tables packed for ``device``
    (None: Warp's current device)."""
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
        load_offsets=wp.array(offsets, dtype=wp.int32, device=device),
        load_force=wp.array(force[order].astype(np.float32).reshape(-1, 3), dtype=wp.vec3, device=device),
        load_amplitude=wp.array(amp[order], dtype=wp.int32, device=device),
        amp_kind=wp.array(kinds, dtype=wp.int32, device=device),
        amp_params=wp.array(params, dtype=wp.float64, device=device),
        table_t=wp.array(np.asarray(tt), dtype=wp.float64, device=device),
        table_v=wp.array(np.asarray(tv), dtype=wp.float64, device=device),
        amplitudes=amplitudes,
        loads=loads,
    )
