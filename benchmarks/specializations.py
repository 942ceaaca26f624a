"""Skip what a scene does not need (docs/architecture.md §2.4): the cost of each specialisation, measured on and off.

Each row times the same model two ways in one invocation, one at a time: the specialised build (what warpcrack
does) and the general one (what it would cost without the specialisation), and prints the ratio general/specialised.

    python benchmarks/specializations.py --json spec.json
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

import numpy as np
import warp as wp

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(ROOT, "benchmarks"))

import warpcrack as wc  # noqa: E402
from warpcrack.kernels.integrate import CLOCK_SLOTS  # noqa: E402
from warpcrack.materials import MATERIALS, orientation_matrix  # noqa: E402
from warpcrack.mesh import Layer, box_mesh  # noqa: E402

STEEL = MATERIALS["steel"]


def per_step(sim, steps):
    sim.run(steps=20)
    best = np.inf
    for _ in range(3):
        t0 = time.perf_counter()
        sim.run(steps=steps)
        wp.synchronize_device(sim.model.device)
        best = min(best, (time.perf_counter() - t0) / steps)
    return best


def beam(kind="hex8r", n=(100, 10, 10), material=STEEL, damping=None, orientation=None, jitter=0.0):
    mesh = box_mesh(0.5, 0.05, [Layer(0.05, n[2], "beam", material)], n[0], n[1])
    if jitter:
        rng = np.random.default_rng(0)
        h = 0.05 / n[2]
        inner = np.all((mesh.points > 1e-9) & (mesh.points < np.array([0.5, 0.05, 0.05]) - 1e-9), axis=1)
        mesh.points[inner] += rng.uniform(-jitter * h, jitter * h, (inner.sum(), 3))
    b = mesh.to_builder(element=kind)
    if orientation is not None:
        for blk in b.blocks:
            blk.orientation = orientation
    b.fix("clamp")
    b.add_nodal_load("tip", total_force=(0, 0, -10.0), amplitude=wc.HalfSine(1e-4))
    if damping:
        b.set_rayleigh_damping(**damping)
    return b.finalize("cpu")


def quiet(model, history_sets=(), history_interval=1e9, graphs=True):
    """No outputs, no energy, no checks (one history sample at the start unless given): the bare time loop."""
    return wc.Simulation(model, outputs=wc.Outputs(history_sets=history_sets, history_interval=history_interval,
                                                   energy_interval=1e9),
                         checks=wc.Checks(interval=10**9), graphs=graphs, progress=False)


def general_hex8r(model, keep_parallelepiped=False):
    """Put every hex8R block of a finalized model back on the general path (per-node b_I and γ_Iα), or — with
    ``keep_parallelepiped`` — on the parallelepiped path without the axis-aligned one. Before the Simulation."""
    from warpcrack.elements import hexahedron

    for blk in model.blocks:
        if blk.kind != "hex8r" or not blk.arrays.parallelepiped:
            continue
        if keep_parallelepiped:
            blk.arrays.axis_aligned = False
            continue
        first = np.unique(blk.elem_shape, return_index=True)[1]
        _, grad = hexahedron.volume_and_mean_gradient(model.coords[blk.connectivity[first]])
        blk.arrays.shape_b = wp.array(grad.astype(np.float32), dtype=wp.vec3, device=model.device)
        blk.arrays.parallelepiped = blk.arrays.axis_aligned = False
    return model


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--steps", type=int, default=300)
    p.add_argument("--json", default=None)
    args = p.parse_args(argv)
    wp.config.log_level = 30
    rows = []

    def row(name, specialised, general, note=""):
        rows.append({"specialisation": name, "specialised_s": specialised, "general_s": general,
                     "ratio_general_over_specialised": general / specialised, "note": note})
        print(f"{name:44s} {specialised * 1e6:10.1f} µs {general * 1e6:10.1f} µs  ×{general / specialised:5.2f}  {note}")

    n = args.steps
    base = beam()
    print(f"model: hex8r {base.element_count} elements, {base.node_count} nodes, cpu; per-step times, best of 3")
    t_plain = per_step(quiet(base), n)
    # damping off vs β on (the β K v term doubles the element work)
    row("no damping term when off (β = 0 vs β > 0)", t_plain, per_step(quiet(beam(damping={"beta": 1e-7})), n))
    row("no α term when off (α = 0 vs α > 0)", t_plain, per_step(quiet(beam(damping={"alpha": 10.0})), n))
    # isotropic path vs a general 6×6 D (the same material, rotated by an arbitrary orientation)
    ortho = wc.Orthotropic(STEEL.E, STEEL.E, STEEL.E, 0.3, 0.3, 0.3, STEEL.E / 2.6, STEEL.E / 2.6, STEEL.E / 2.6,
                           STEEL.rho, name="steel-as-orthotropic")
    row("hex8R butterfly for parallelepipeds (vs b_I, γ_Iα)", t_plain, per_step(quiet(general_hex8r(beam())), n),
        "axis-aligned box vs the general path")
    row("hex8R axis-aligned boxes (vs any parallelepiped)", t_plain,
        per_step(quiet(general_hex8r(beam(), keep_parallelepiped=True)), n))
    split_off = quiet(base)
    split_off.solver._predictor[False] = split_off.solver._general_predictor(False)
    row("split nodal update (vs the general per-node update)", t_plain, per_step(split_off, n))
    row("isotropic path (λ, μ) vs full 6×6 D", t_plain,
        per_step(quiet(beam(material=ortho, orientation=orientation_matrix((1, 1, 0), (0, 0, 1)))), n))
    # one stored shape vs every element its own (hex8i: the 24×24 K_e per shape)
    t_i = per_step(quiet(beam("hex8i", (50, 10, 10))), n)
    row("one K_e per distinct shape (hex8i, regular vs jittered)", t_i,
        per_step(quiet(beam("hex8i", (50, 10, 10), jitter=0.1)), n), "5000 elements: 1 shape vs 5000")
    # outputs only on sampling steps: a history sample every step vs every 50
    row("outputs only on sampling steps (every 50 vs every step)",
        per_step(quiet(base, history_sets=["tip"], history_interval=50 * 0.9 * base.stable_dt), n),
        per_step(quiet(base, history_sets=["tip"], history_interval=None), n))
    row("energy/guard only every 20 steps (vs every step)",
        per_step(wc.Simulation(base, outputs=wc.Outputs(history_interval=1e9, energy_interval=1e9), progress=False), n),
        per_step(wc.Simulation(base, outputs=wc.Outputs(history_interval=1e9, energy_interval=1e9),
                               checks=wc.Checks(interval=1), progress=False), n))
    # recorded launches vs plain wp.launch: the per-launch Python cost, on a one-thread kernel
    from warpcrack.kernels.integrate import advance_clock

    clock = wp.zeros(CLOCK_SLOTS, dtype=wp.float64, device="cpu")
    rec = wp.launch(advance_clock, dim=1, inputs=[clock], device="cpu", record_cmd=True)
    reps = 20000
    t0 = time.perf_counter()
    for _ in range(reps):
        rec.launch()
    t_rec = (time.perf_counter() - t0) / reps
    t0 = time.perf_counter()
    for _ in range(reps):
        wp.launch(advance_clock, dim=1, inputs=[clock], device="cpu")
    t_plain_launch = (time.perf_counter() - t0) / reps
    solver = quiet(base).solver
    launches = len(solver._element_forces[False]) + len(solver._predictor[False]) + 1
    row("recorded launch vs plain wp.launch (one kernel)", t_rec, t_plain_launch, f"a step is {launches} launches")
    # captured graphs of the steps between outputs, on a small scene where launches matter
    small = beam(n=(60, 4, 2))
    every = 50 * 0.9 * small.stable_dt
    row("captured graphs between outputs (vs stepping)", per_step(quiet(small, history_interval=every), 3000),
        per_step(quiet(small, history_interval=every, graphs=False), 3000),
        f"hex8r {small.element_count} elements, history every 50 steps")
    # contact: friction pass at μ = 0 skipped; HashGrid rebuild only past half the skin
    import contact_overhead as co

    m0, _ = co.build(0.2, True, 80, 2, 0.0, "cpu")
    m3, _ = co.build(0.2, True, 80, 2, 0.3, "cpu")
    sims = []
    for m in (m0, m3):
        s = quiet(m)
        s.run(t_end=1.5e-4)
        sims.append(s)
    row("no friction pass at μ = 0 (μ = 0 vs μ = 0.3)", per_step(sims[0], 1000), per_step(sims[1], 1000),
        "delaminated sandwich, 20 % crack")
    s = sims[0]
    contact = s.solver.contact
    t_default = per_step(s, 1000)
    stepping = quiet(m0, graphs=False)
    stepping.run(t_end=1.5e-4)
    t_stepping = per_step(stepping, 1000)
    c = stepping.solver.contact
    c.fused = False
    row("contact increment in one launch (vs a launch per phase)", t_stepping, per_step(stepping, 1000),
        "sandwich, 20 % crack, both stepping one by one")
    c.fused = True
    original = c.increment

    def always_rebuild(energy):
        c._stale = True
        original(energy)

    c.increment = always_rebuild
    t_rebuild = per_step(stepping, 1000)
    c.increment = original
    row("HashGrid rebuild only past half the skin (vs every step)", t_stepping, t_rebuild)
    row("captured graphs with contact (vs stepping)", t_default, t_stepping, "sandwich, 20 % crack")
    m_nc, _ = co.build(0.2, False, 80, 2, 0.0, "cpu")
    row("no contact kernels without contact (crack, contact off vs on)", per_step(quiet(m_nc), 1000), t_default)
    print("CPU only here: on CUDA the graphs are CUDA graphs (benchmarks/gpu_check.sh); FMA contraction "
          "(-ffp-contract=fast, a module option) is not switchable at run time: measured once, see kernels/__init__.py")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump({"rows": rows, "model": {"elements": base.element_count, "device": "cpu"}}, fh, indent=2)
    return rows


if __name__ == "__main__":
    main()
