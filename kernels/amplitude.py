"""Amplitude curves a(t) evaluated on the device (loads and prescribed motions), ARCHITECTURE §2.2 Control.

The amplitude kinds below are the one declaration: ``warpcrack.loads`` imports them for its curve classes.
"""

import warp as wp

from . import MODULE_OPTIONS

wp.set_module_options(MODULE_OPTIONS)

AMP_CONSTANT = wp.constant(0)
AMP_STEP = wp.constant(1)
AMP_HALF_SINE = wp.constant(2)
AMP_TRIANGLE = wp.constant(3)
AMP_SMOOTH_STEP = wp.constant(4)
AMP_TABULAR = wp.constant(5)


@wp.struct
class ControlArrays:
    """The device arrays of ``warpcrack.loads.Control``: nodal loads (CSR by node) and the amplitude curves."""

    load_offsets: wp.array(dtype=wp.int32)
    load_force: wp.array(dtype=wp.vec3)
    load_amplitude: wp.array(dtype=wp.int32)
    amp_kind: wp.array(dtype=wp.int32)
    amp_params: wp.array2d(dtype=wp.float64)
    table_t: wp.array(dtype=wp.float64)
    table_v: wp.array(dtype=wp.float64)


@wp.func
def smooth_step_value(s: wp.float64) -> wp.float64:
    """Quintic smooth step 10s³ − 15s⁴ + 6s⁵ on s ∈ [0, 1] (zero slope and curvature at both ends)."""
    s = wp.clamp(s, wp.float64(0.0), wp.float64(1.0))
    return s * s * s * (wp.float64(10.0) + s * (wp.float64(-15.0) + wp.float64(6.0) * s))


@wp.func
def tabular_value(t: wp.float64, first: int, count: int, control: ControlArrays) -> wp.float64:
    """Piecewise-linear interpolation in (table_t, table_v)[first:first+count]; held constant outside."""
    table_t = control.table_t
    table_v = control.table_v
    if t <= table_t[first]:
        return table_v[first]
    last = first + count - 1
    if t >= table_t[last]:
        return table_v[last]
    # binary search for table_t[lo] <= t < table_t[lo + 1]
    lo = first
    hi = last
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if table_t[mid] <= t:
            lo = mid
        else:
            hi = mid
    w = (t - table_t[lo]) / (table_t[hi] - table_t[lo])
    return table_v[lo] + w * (table_v[hi] - table_v[lo])


@wp.func
def amplitude_value(
    amp: int,
    t: wp.float64,
    # Control:
    control: ControlArrays,
) -> wp.float64:
    """Value of amplitude curve ``amp`` at time t; ``amp < 0`` means the constant 1.

    Parameters per kind (amp_params row): step (t0); half-sine and triangle (t0, duration); smooth step
    (t0, t1); tabular (first, count) into the shared table.
    """
    if amp < 0:
        return wp.float64(1.0)
    kind = control.amp_kind[amp]
    p0 = control.amp_params[amp, 0]
    p1 = control.amp_params[amp, 1]
    zero = wp.float64(0.0)
    one = wp.float64(1.0)
    if kind == AMP_CONSTANT:
        return one
    if kind == AMP_STEP:
        if t >= p0:
            return one
        return zero
    if kind == AMP_HALF_SINE:
        s = (t - p0) / p1
        if s < zero or s > one:
            return zero
        return wp.sin(wp.float64(3.141592653589793) * s)
    if kind == AMP_TRIANGLE:
        s = (t - p0) / p1
        if s < zero or s > one:
            return zero
        return one - wp.abs(wp.float64(2.0) * s - one)
    if kind == AMP_SMOOTH_STEP:
        return smooth_step_value((t - p0) / (p1 - p0))
    if kind == AMP_TABULAR:
        return tabular_value(t, int(p0), int(p1), control)
    return zero


@wp.func
def nodal_external_force(i: int, t: wp.float64, control: ControlArrays) -> wp.vec3:
    """Σ_k a_k(t) F_k over the nodal loads on node i at time t [N] (CSR rows by node)."""
    f = wp.vec3(0.0)
    for k in range(control.load_offsets[i], control.load_offsets[i + 1]):
        amp = amplitude_value(control.load_amplitude[k], t, control)
        f += wp.float32(amp) * control.load_force[k]
    return f
