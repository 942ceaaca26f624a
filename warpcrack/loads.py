"""Amplitude curves and nodal loads (DESIGN §2.2 Control).

An amplitude is a dimensionless a(t) that scales a load or a prescribed velocity. The same curves are evaluated on
the host (``evaluate``, for plots and tests) and on the device (``warpcrack.kernels.amplitude``).
"""

from __future__ import annotations

import dataclasses

import numpy as np

__all__ = ["Amplitude", "Constant", "Step", "HalfSine", "Triangle", "SmoothStep", "Tabular", "LoadError"]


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
    """Base class: ``kind`` (device code), ``params`` (up to 4 floats), ``evaluate(t)``."""

    kind: int = 0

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

    kind = 0

    def evaluate(self, t):
        return np.ones_like(np.asarray(t, dtype=float))


@dataclasses.dataclass(frozen=True)
class Step(Amplitude):
    """a(t) = 0 before ``t0`` [s], 1 from then on."""

    t0: float = 0.0
    kind = 1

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
    kind = 2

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
    kind = 3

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
    kind = 4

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
    kind = 5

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
