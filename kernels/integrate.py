"""Central-difference update with half-step velocities (PHYSICS §1.2, E2–E4), its contact corrector (§1.8 step 5)
and the device clock.

One family: ``step_sizes`` gives the step sizes of an increment from the clock (with the first-step rule), the
predictors (``integrate_central_difference``, the split update of ARCHITECTURE §2.4: the same kernel over the listed
nodes + ``integrate_free_nodes``) share ``half_step_velocity`` (E3) and ``work_increments``, and the
corrector ``correct_node`` brings a predicted node up to date with its contact force.

The clock is a float64 array of ``CLOCK_SLOTS`` slots ``[t_n, Δt_n, Δt_{n+1}, n]``: Δt_n = t_n − t_{n−1} (0 before
the first step) and Δt_{n+1} = t_{n+1} − t_n.

Kernel arguments are grouped ``# Model:`` (fixed), ``# Control:`` (loads), ``# In:`` (read) and ``# Out:``
(written); an ``_out`` array that the kernel also reads is updated in place. The force accumulators ``f_int``,
``f_damp`` and ``f_contact`` are zeroed by the update that consumes them, for the next step's accumulation.
"""

import functools

import warp as wp

from . import MODULE_OPTIONS
from .amplitude import ControlArrays, amplitude_value, nodal_external_force
from .energy import E_KINETIC, E_KINETIC_NODAL, E_STRAIN, W_CONTACT, W_DAMPING, W_EXTERNAL, W_FRICTION

wp.set_module_options(MODULE_OPTIONS)

CLOCK_TIME = wp.constant(0)  # t_n [s]
CLOCK_DT_PREV = wp.constant(1)  # Δt_n [s], 0 before the first step
CLOCK_DT_NEXT = wp.constant(2)  # Δt_{n+1} [s]
CLOCK_STEP = wp.constant(3)  # n
CLOCK_SLOTS = 4

CONTACT_NONE = 0  # no contact in the scene
CONTACT_KINEMATIC = 1  # keep f_ext and f_damp of the contact nodes for the corrector's energy terms
CONTACT_PENALTY = 2  # add the penalty contact force f_c (computed from u_n) like an external force


@wp.func
def step_sizes(clock_in: wp.array(dtype=wp.float64)):
    """The step sizes of increment n from the clock (PHYSICS §1.2 E3, §1.8 step 3, E8).

    Returns (Δt_n, Δt_{n+1}, h, τ, lag) as float32: h = ½(Δt_n + Δt_{n+1}) is the step of the velocity update E3,
    τ = Δt_{n+1} h the one that turns a force into a displacement (E8), and lag the part of the state's velocity
    that lies before t_{n−½}: v_{n−½} = v_state − lag a_n.

    The first-step rule, here and nowhere else: before the first increment the clock holds Δt_n = 0 and the state
    holds v_0, not v_{−½}. Then Δt_n is taken as Δt_{n+1} and lag = ½Δt_{n+1}, so v_{−½} = v_0 − ½Δt a_0 makes it a
    regular step (and keeps the discrete energy identity), giving v_{½} = v_0 + ½Δt a_0. After it lag = 0.
    """
    dt_prev = wp.float32(clock_in[CLOCK_DT_PREV])
    dt_next = wp.float32(clock_in[CLOCK_DT_NEXT])
    lag = wp.float32(0.0)
    if dt_prev == wp.float32(0.0):
        dt_prev = dt_next
        lag = wp.float32(0.5) * dt_next
    h = wp.float32(0.5) * (dt_prev + dt_next)
    return dt_prev, dt_next, h, dt_next * h, lag


@wp.kernel
def advance_clock(clock_out: wp.array(dtype=wp.float64)):
    """t_{n+1} = t_n + Δt_{n+1}; the step just taken becomes Δt_n of the next one."""
    clock_out[CLOCK_TIME] = clock_out[CLOCK_TIME] + clock_out[CLOCK_DT_NEXT]
    clock_out[CLOCK_DT_PREV] = clock_out[CLOCK_DT_NEXT]
    clock_out[CLOCK_STEP] = clock_out[CLOCK_STEP] + wp.float64(1.0)


@wp.func
def compensated_add(u: wp.vec3, du: wp.vec3, c: wp.vec3):
    """u + du by compensated (Kahan) summation, PHYSICS §1.9: returns (u_new, c_new), c the float32 round-off that
    u has not yet taken up (State.u_comp). y = du + c, u_new = u + y, c_new = y − (u_new − u).

    No product appears here, so FMA contraction (``-ffp-contract=fast``, nvcc's default) cannot merge a rounding
    away; each sum is its own statement and the modules are built without fast-math, so nothing reassociates
    c_new to zero (tests/test_integrate.py checks the identity numerically)."""
    y = du + c
    u_new = u + y
    taken = u_new - u
    return u_new, y - taken


@wp.func(inline=True)
def compensated_displacement(u: wp.array(dtype=wp.vec3), u_comp: wp.array(dtype=wp.vec3), node: int) -> wp.vec3d:
    """u + u_comp [m] of ``node`` in float64: the displacement ``compensated_add`` has accumulated, to ~1e-16 of u
    (the compensation holds what lies below u's float32 spacing). In a rotation u grows to the body's size and the
    float32 u alone is rounded at ~6e-8 of that every step, a deformation an element would feed back as vibration;
    the large-rotation element kernels form their relative displacements from this (PHYSICS §1.9, §1.15, §1.16)."""
    return wp.vec3d(u[node]) + wp.vec3d(u_comp[node])


@wp.func
def half_step_velocity(v_state: wp.vec3, acc: wp.vec3, h: wp.float32, lag: wp.float32):
    """PHYSICS §1.2 E3: (v_{n−½}, v_{n+½} = v_{n−½} + h a_n) from the state's velocity, with h and lag of
    ``step_sizes`` (lag ≠ 0 only on the first step, where the state holds v_0)."""
    v_old = v_state - lag * acc
    return v_old, v_old + h * acc


@wp.func
def prescribed_motion(
    i: int,
    t_half: wp.float64,
    bc_mask: wp.array(dtype=wp.int32),
    bc_velocity: wp.array(dtype=wp.vec3),
    bc_amplitude: wp.array(dtype=wp.int32),
    control: ControlArrays,
    m: wp.float32,
    h: wp.float32,
    v_old: wp.vec3,
    f_rest: wp.vec3,
    acc: wp.vec3,
    v_new: wp.vec3,
    f_e: wp.vec3,
):
    """Prescribed dofs of node i take their velocity at t_{n+½}; the force that enforces it (the reaction) is
    external work, so it enters f_e: f_e = m a + f_rest with f_rest = f_int + f_damp − f_c. Returns (a, v, f_e)."""
    mask = bc_mask[i]
    if mask != 0:
        amp = amplitude_value(bc_amplitude[i], t_half, control)
        v_p = wp.float32(amp) * bc_velocity[i]
        for k in range(3):
            if (mask >> k) & 1:
                v_new[k] = v_p[k]
                acc[k] = (v_new[k] - v_old[k]) / h
                f_e[k] = m * acc[k] + f_rest[k]
    return acc, v_new, f_e


@wp.func
def velocity_update(
    i: int,
    t: wp.float64,
    dt_next: wp.float32,
    h: wp.float32,
    lag: wp.float32,
    bc_mask: wp.array(dtype=wp.int32),
    bc_velocity: wp.array(dtype=wp.vec3),
    bc_amplitude: wp.array(dtype=wp.int32),
    control: ControlArrays,
    m: wp.float32,
    v_state: wp.vec3,
    f_e: wp.vec3,
    f_i: wp.vec3,
    f_d: wp.vec3,
    f_c: wp.vec3,
):
    """PHYSICS §1.2 E2, E3 with prescribed dofs: a_n = M⁻¹(f_ext − f_int − f_damp + f_c), v_{n+½} = v_{n−½} + h a_n.
    Returns (a_n, v_{n−½}, v_{n+½}, f_ext with reactions)."""
    acc = (f_e - f_i - f_d + f_c) * (wp.float32(1.0) / m)
    v_old, v_new = half_step_velocity(v_state, acc, h, lag)
    acc, v_new, f_e = prescribed_motion(i, t + wp.float64(0.5) * wp.float64(dt_next), bc_mask, bc_velocity,
                                        bc_amplitude, control, m, h, v_old, f_i + f_d - f_c, acc, v_new, f_e)
    return acc, v_old, v_new, f_e


@wp.func
def work_increments(dt_prev: wp.float32, dt_next: wp.float32, v_old: wp.vec3, v_new: wp.vec3):
    """(½Δt_n v_{n−½}, ½(u_{n+1} − u_{n−1})): a force held at t_n does work over ½(u_{n+1} − u_{n−1}) =
    ½Δt_n v_{n−½} + ½Δt_{n+1} v_{n+½}; with these increments the discrete energy of E2–E4 balances exactly for a
    linear system (PHYSICS §1.9). The first part is the work up to t_n, the energies' share of this step."""
    du_before = wp.float32(0.5) * dt_prev * v_old
    return du_before, du_before + wp.float32(0.5) * dt_next * v_new


@functools.cache
def integrate_central_difference_kernel(energy: bool, alpha_damping: bool, gravity: bool, contact: int = 0,
                                        damping: bool = True, listed: bool = False):
    """The nodal update that does everything per node (loads, prescribed motion, gravity, energy terms), specialised
    at build time (ARCHITECTURE §2.4).

    Args:
        energy: Also add this step's kinetic, strain and work terms (values at t_n) into the energy array.
        alpha_damping: Include the mass-proportional Rayleigh force α m v_{n−½}.
        gravity: Include the body force m g.
        damping: Some damping force exists (α, β, bulk viscosity or viscous hourglass); without it f_damp and the
            damping work are neither read nor written.
        contact: ``CONTACT_NONE``, ``CONTACT_KINEMATIC`` (this update is the predictor, PHYSICS §1.8 step 1) or
            ``CONTACT_PENALTY``.
        listed: One thread per node of ``nodes`` (the loaded or prescribed nodes of the split update, below)
            instead of one per node of the model.
    """

    @wp.kernel(module="unique", module_options=MODULE_OPTIONS)
    def integrate_central_difference(
        # Model:
        nodes: wp.array(dtype=wp.int32),
        mass: wp.array(dtype=wp.float32),
        bc_mask: wp.array(dtype=wp.int32),
        bc_velocity: wp.array(dtype=wp.vec3),
        bc_amplitude: wp.array(dtype=wp.int32),
        gravity_accel: wp.vec3,
        alpha: wp.float32,
        # Control:
        control: ControlArrays,
        # In:
        clock_in: wp.array(dtype=wp.float64),
        # Out:
        f_int_out: wp.array(dtype=wp.vec3),
        f_damp_out: wp.array(dtype=wp.vec3),
        f_contact_out: wp.array(dtype=wp.vec3),
        u_out: wp.array(dtype=wp.vec3),
        u_comp_out: wp.array(dtype=wp.vec3),
        v_half_out: wp.array(dtype=wp.vec3),
        a_out: wp.array(dtype=wp.vec3),
        w_ext_out: wp.array(dtype=wp.float64),
        w_damp_out: wp.array(dtype=wp.float64),
        w_contact_out: wp.array(dtype=wp.float64),
        f_ext_n_out: wp.array(dtype=wp.vec3),
        f_damp_n_out: wp.array(dtype=wp.vec3),
        energy_out: wp.array(dtype=wp.float64),
    ):
        if wp.static(listed):
            i = nodes[wp.tid()]
        else:
            i = wp.tid()
        t = clock_in[CLOCK_TIME]
        dt_prev, dt_next, h, tau, lag = step_sizes(clock_in)
        m = mass[i]

        f_e = wp.vec3(0.0)
        if control.load_offsets[i + 1] > control.load_offsets[i]:  # few nodes are loaded
            f_e = nodal_external_force(i, t, control)
        if wp.static(gravity):
            f_e += m * gravity_accel
        v_state = v_half_out[i]
        f_d = wp.vec3(0.0)
        if wp.static(damping):
            f_d = f_damp_out[i]
        if wp.static(alpha_damping):
            f_d += alpha * m * v_state
        f_i = f_int_out[i]
        f_c = wp.vec3(0.0)
        if wp.static(contact == CONTACT_PENALTY):
            f_c = f_contact_out[i]
            f_contact_out[i] = wp.vec3(0.0)

        acc, v_old, v_new, f_e = velocity_update(i, t, dt_next, h, lag, bc_mask, bc_velocity, bc_amplitude, control,
                                                 m, v_state, f_e, f_i, f_d, f_c)
        # E4: u_{n+1} = u_n + Δt_{n+1} v_{n+½}, compensated (PHYSICS §1.9)
        u_old = u_out[i]
        u_new, u_comp = compensated_add(u_old, dt_next * v_new, u_comp_out[i])
        du_before, du = work_increments(dt_prev, dt_next, v_old, v_new)
        if wp.static(energy):
            # energies at t_n: E_kin = ½ m v_{n−½}·v_{n+½} (the form E2–E4 conserve), work up to t_n, i.e. the
            # increments of the steps before plus the first half, f_n·½Δt_n v_{n−½}, of this one
            v_n = v_new - wp.float32(0.5) * dt_next * acc
            wp.atomic_add(energy_out, E_KINETIC, wp.float64(wp.float32(0.5) * m * wp.dot(v_old, v_new)))
            wp.atomic_add(energy_out, E_KINETIC_NODAL, wp.float64(wp.float32(0.5) * m * wp.dot(v_n, v_n)))
            wp.atomic_add(energy_out, E_STRAIN, wp.float64(wp.float32(0.5) * wp.dot(u_old, f_i)))
            wp.atomic_add(energy_out, W_EXTERNAL, w_ext_out[i] + wp.float64(wp.dot(f_e, du_before)))
            if wp.static(damping):
                wp.atomic_add(energy_out, W_DAMPING, w_damp_out[i] + wp.float64(wp.dot(f_d, du_before)))
            if wp.static(contact == CONTACT_PENALTY):
                wp.atomic_add(energy_out, W_CONTACT, -(w_contact_out[i] + wp.float64(wp.dot(f_c, du_before))))
        # most nodes carry no external force: their work stays zero without a float64 read-modify-write
        if f_e[0] != 0.0 or f_e[1] != 0.0 or f_e[2] != 0.0:
            w_ext_out[i] = w_ext_out[i] + wp.float64(wp.dot(f_e, du))
        if wp.static(damping):
            w_damp_out[i] = w_damp_out[i] + wp.float64(wp.dot(f_d, du))
        if wp.static(contact == CONTACT_PENALTY):
            w_contact_out[i] = w_contact_out[i] + wp.float64(wp.dot(f_c, du))
        if wp.static(contact == CONTACT_KINEMATIC):
            f_ext_n_out[i] = f_e
            if wp.static(damping):
                f_damp_n_out[i] = f_d

        u_out[i] = u_new
        u_comp_out[i] = u_comp
        v_half_out[i] = v_new
        a_out[i] = acc
        f_int_out[i] = wp.vec3(0.0)
        if wp.static(damping):
            f_damp_out[i] = wp.vec3(0.0)

    return integrate_central_difference


# --- the split update of a plain step (ARCHITECTURE §2.4) ---------------------------------------------------------------
# A step without energy bookkeeping and without gravity runs the branch-free ``integrate_free_nodes`` over all nodes
# but the few loaded or prescribed ("listed") ones, which it skips by a one-byte flag per node; those are updated by
# ``integrate_central_difference`` itself (``listed=True``: one thread per listed node, no energy, no gravity). The two launches touch disjoint
# nodes, so every array holds what its name says at every point, the free update reads and writes per free node
# exactly what it would without the listed nodes (and one flag), and the listed nodes come out bit-identical to
# ``integrate_central_difference``.


@functools.cache
def integrate_free_nodes_kernel(alpha_damping: bool, contact: int = 0, damping: bool = True,
                                skip_listed: bool = False):
    """The update of a node with no load, no prescribed dof and no gravity, without energy bookkeeping: the hot
    loop over all nodes, without the branches of the general kernel. With ``skip_listed`` the nodes flagged in
    ``listed`` (loaded or prescribed: ``integrate_central_difference`` with ``listed`` updates them) are left alone — one byte read per
    node. Arguments as in ``integrate_central_difference_kernel``."""

    @wp.kernel(module="unique", module_options=MODULE_OPTIONS)
    def integrate_free_nodes(
        # Model:
        mass: wp.array(dtype=wp.float32),
        listed: wp.array(dtype=wp.uint8),
        alpha: wp.float32,
        # In:
        clock_in: wp.array(dtype=wp.float64),
        # Out:
        f_int_out: wp.array(dtype=wp.vec3),
        f_damp_out: wp.array(dtype=wp.vec3),
        f_contact_out: wp.array(dtype=wp.vec3),
        u_out: wp.array(dtype=wp.vec3),
        u_comp_out: wp.array(dtype=wp.vec3),
        v_half_out: wp.array(dtype=wp.vec3),
        a_out: wp.array(dtype=wp.vec3),
        w_damp_out: wp.array(dtype=wp.float64),
        w_contact_out: wp.array(dtype=wp.float64),
        f_damp_n_out: wp.array(dtype=wp.vec3),
    ):
        i = wp.tid()
        if wp.static(skip_listed):
            if listed[i] != wp.uint8(0):
                return
        dt_prev, dt_next, h, tau, lag = step_sizes(clock_in)
        m = mass[i]
        v_state = v_half_out[i]
        f_d = wp.vec3(0.0)
        if wp.static(damping):
            f_d = f_damp_out[i]
        if wp.static(alpha_damping):
            f_d += alpha * m * v_state
        f_c = wp.vec3(0.0)
        if wp.static(contact == CONTACT_PENALTY):
            f_c = f_contact_out[i]
            f_contact_out[i] = wp.vec3(0.0)
        acc = (f_c - f_int_out[i] - f_d) * (wp.float32(1.0) / m)
        v_old, v_new = half_step_velocity(v_state, acc, h, lag)
        u_new, u_comp = compensated_add(u_out[i], dt_next * v_new, u_comp_out[i])  # E4, PHYSICS §1.9
        u_out[i] = u_new
        u_comp_out[i] = u_comp
        if wp.static(damping or contact == CONTACT_PENALTY):
            du_before, du = work_increments(dt_prev, dt_next, v_old, v_new)
            if wp.static(damping):
                w_damp_out[i] = w_damp_out[i] + wp.float64(wp.dot(f_d, du))
            if wp.static(contact == CONTACT_PENALTY):
                w_contact_out[i] = w_contact_out[i] + wp.float64(wp.dot(f_c, du))
        if wp.static(contact == CONTACT_KINEMATIC and damping):
            f_damp_n_out[i] = f_d
        v_half_out[i] = v_new
        a_out[i] = acc
        f_int_out[i] = wp.vec3(0.0)
        if wp.static(damping):
            f_damp_out[i] = wp.vec3(0.0)

    return integrate_free_nodes


# --- the corrector (PHYSICS §1.8 step 5) ---------------------------------------------------------------------------
@wp.func
def correct_node(
    i: int,
    energy_on: int,
    # Model:
    mass: wp.array(dtype=wp.float32),
    inv_mass: wp.array(dtype=wp.vec3),
    # In:
    clock_in: wp.array(dtype=wp.float64),
    f_ext_n_in: wp.array(dtype=wp.vec3),
    f_damp_n_in: wp.array(dtype=wp.vec3),
    # Out:
    force_n_out: wp.array(dtype=wp.vec3),
    force_t_out: wp.array(dtype=wp.vec3),
    u_out: wp.array(dtype=wp.vec3),
    u_comp_out: wp.array(dtype=wp.vec3),
    v_half_out: wp.array(dtype=wp.vec3),
    a_out: wp.array(dtype=wp.vec3),
    w_ext_out: wp.array(dtype=wp.float64),
    w_damp_out: wp.array(dtype=wp.float64),
    w_contact_out: wp.array(dtype=wp.float64),
    w_friction_out: wp.array(dtype=wp.float64),
    energy_out: wp.array(dtype=wp.float64),
):
    """The corrector of node i, PHYSICS §1.8 step 5 (E10): a_n = a*_n + M⁻¹ f_c with f_c = f_N + f_T the contact
    force of this increment, then v_{n+½}, u_{n+1} from E3–E4.

    ``u_out`` (with its compensation ``u_comp_out``), ``v_half_out``, ``a_out`` hold the predictor's u*_{n+1},
    v*_{n+½}, a*_n on entry and the corrected values on return. ``force_n_out``/``force_t_out`` hold the normal and
    friction force [N] on entry and are zeroed for the next increment. The contact and friction work is done over
    ½(u_{n+1} − u_{n−1}) like every other force's, and the external and damping work of the predictor (from
    ``f_ext_n_in``, ``f_damp_n_in``, the forces at t_n) is brought up to date with the corrected displacement.
    ``inv_mass`` is 1/m per dof, 0 on prescribed dofs. With ``energy_on`` the kinetic-energy change and the contact
    and friction work up to t_n go into ``energy_out``.
    """
    fn = force_n_out[i]
    ft = force_t_out[i]
    if energy_on == 0 and wp.length_sq(fn) == 0.0 and wp.length_sq(ft) == 0.0:
        return  # nothing to correct, and the work terms would add zeros
    force_n_out[i] = wp.vec3(0.0)
    force_t_out[i] = wp.vec3(0.0)
    dt_prev, dt_next, h, tau, lag = step_sizes(clock_in)
    da = wp.cw_mul(inv_mass[i], fn + ft)
    v_pred = v_half_out[i]
    v_old = v_pred - h * a_out[i]
    dv = h * da
    v_new = v_pred + dv
    a_out[i] = a_out[i] + da
    v_half_out[i] = v_new
    u_new, u_comp = compensated_add(u_out[i], dt_next * dv, u_comp_out[i])  # PHYSICS §1.9
    u_out[i] = u_new
    u_comp_out[i] = u_comp
    du_before, du = work_increments(dt_prev, dt_next, v_old, v_new)
    half_ddu = wp.float32(0.5) * dt_next * dv
    if energy_on != 0:
        m = mass[i]
        wp.atomic_add(energy_out, E_KINETIC, wp.float64(wp.float32(0.5) * m * wp.dot(v_old, dv)))
        wp.atomic_add(energy_out, W_CONTACT, -(w_contact_out[i] + wp.float64(wp.dot(fn, du_before))))
        wp.atomic_add(energy_out, W_FRICTION, -(w_friction_out[i] + wp.float64(wp.dot(ft, du_before))))
    w_ext_out[i] = w_ext_out[i] + wp.float64(wp.dot(f_ext_n_in[i], half_ddu))
    w_damp_out[i] = w_damp_out[i] + wp.float64(wp.dot(f_damp_n_in[i], half_ddu))
    w_contact_out[i] = w_contact_out[i] + wp.float64(wp.dot(fn, du))
    w_friction_out[i] = w_friction_out[i] + wp.float64(wp.dot(ft, du))


@wp.kernel
def correct_central_difference(
    # Model:
    nodes: wp.array(dtype=wp.int32),
    mass: wp.array(dtype=wp.float32),
    inv_mass: wp.array(dtype=wp.vec3),
    energy_on: int,
    # In:
    clock_in: wp.array(dtype=wp.float64),
    f_ext_n_in: wp.array(dtype=wp.vec3),
    f_damp_n_in: wp.array(dtype=wp.vec3),
    # Out:
    force_n_out: wp.array(dtype=wp.vec3),
    force_t_out: wp.array(dtype=wp.vec3),
    u_out: wp.array(dtype=wp.vec3),
    u_comp_out: wp.array(dtype=wp.vec3),
    v_half_out: wp.array(dtype=wp.vec3),
    a_out: wp.array(dtype=wp.vec3),
    w_ext_out: wp.array(dtype=wp.float64),
    w_damp_out: wp.array(dtype=wp.float64),
    w_contact_out: wp.array(dtype=wp.float64),
    w_friction_out: wp.array(dtype=wp.float64),
    energy_out: wp.array(dtype=wp.float64),
):
    """The corrector (``correct_node``) over the nodes any contact constraint touches, one thread each."""
    correct_node(nodes[wp.tid()], energy_on, mass, inv_mass, clock_in, f_ext_n_in, f_damp_n_in, force_n_out,
                 force_t_out, u_out, u_comp_out, v_half_out, a_out, w_ext_out, w_damp_out, w_contact_out,
                 w_friction_out, energy_out)
