"""Sampled outputs: nodal histories at t_n, reconstructed after the update of step n."""

import warp as wp

from . import MODULE_OPTIONS
from .integrate import CLOCK_DT_NEXT

wp.set_module_options(MODULE_OPTIONS)


@wp.kernel
def gather_nodal_history(
    # Model:
    history_nodes: wp.array(dtype=wp.int32),
    # Data in:
    clock: wp.array(dtype=wp.float64),
    u: wp.array(dtype=wp.vec3),
    v_half: wp.array(dtype=wp.vec3),
    a: wp.array(dtype=wp.vec3),
    row: int,
    # Out:
    buffer: wp.array3d(dtype=wp.float32),
):
    """buffer[row, k] = (u_n, v_n, a_n) of history node k, rows of 3×3 values.

    After the update of step n the state holds u_{n+1}, v_{n+½} and a_n, so
    u_n = u_{n+1} − Δt_{n+1} v_{n+½} and v_n = v_{n+½} − ½Δt_{n+1} a_n (PHYSICS §1.2).
    """
    k = wp.tid()
    node = history_nodes[k]
    dt_next = wp.float32(clock[CLOCK_DT_NEXT])
    v = v_half[node]
    acc = a[node]
    u_n = u[node] - dt_next * v
    v_n = v - wp.float32(0.5) * dt_next * acc
    for c in range(3):
        buffer[row, k, c] = u_n[c]
        buffer[row, k, 3 + c] = v_n[c]
        buffer[row, k, 6 + c] = acc[c]
