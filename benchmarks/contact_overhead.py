"""Cost of kinematic contact per step, relative to the element-force cost and to the whole step.

A delaminated sandwich beam (the headline layers) with the delamination covering a chosen fraction of the length,
in the middle of the beam. For each fraction: the step time with and without contact (same mesh, crack split in
both), the element-force kernel alone, and the contact share. A crack that is closed and static costs the search
and one pass; a breathing crack costs the iterations too, so the beam is struck first and timed in free vibration.

    python benchmarks/contact_overhead.py --fractions 0.1 0.2 0.5 --json out.json
"""

from __future__ import annotations

import argparse
import json
import platform
import time

import numpy as np
import warp as wp

import warpcrack as wc
from warpcrack.materials import material
from warpcrack.mesh import Layer
from warpcrack.sandwich import Delamination, sandwich_beam


def build(fraction, contact, nx, ny, mu, device):
    layers = [Layer(1e-3, 1, "bottom_face", material("glass_epoxy")), Layer(4e-3, 2, "core", material("pvc_foam")),
              Layer(1e-3, 1, "top_face", material("glass_epoxy"))]
    L = 0.2
    beam = sandwich_beam(L, 0.025, layers, nx, ny, Delamination(0.5 * L * (1 - fraction), fraction * L))
    b = beam.mesh.to_builder(element="hex8i")
    b.fix("clamp")
    b.add_nodal_load("load_point", total_force=(0, 0, -20.0), amplitude=wc.HalfSine(1e-4))
    if contact:
        b.add_crack_contact(beam.crack, mu=mu)
    return b.finalize(device), beam


def time_steps(sim, steps, repeats=3):
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        sim.run(steps=steps)
        wp.synchronize_device(sim.model.device)
        best = min(best, (time.perf_counter() - t0) / steps)
    return best


def element_kernel_time(sim, reps=2000):
    cmds = sim.solver._steps[False][:-1]
    t0 = time.perf_counter()
    for _ in range(reps):
        for c in cmds:
            c.launch()
    wp.synchronize_device(sim.model.device)
    return (time.perf_counter() - t0) / reps


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--fractions", type=float, nargs="+", default=[0.1, 0.2, 0.5])
    p.add_argument("--nx", type=int, default=80)
    p.add_argument("--ny", type=int, default=2)
    p.add_argument("--mu", type=float, default=0.3)
    p.add_argument("--steps", type=int, default=2000)
    p.add_argument("--device", default="cpu")
    p.add_argument("--json", default=None)
    args = p.parse_args(argv)
    wp.config.log_level = 30
    records = []
    print(f"{'crack':>6s} {'elements':>8s} {'slaves':>6s} {'no-contact µs':>13s} {'contact µs':>10s} "
          f"{'elements µs':>11s} {'extra/step':>10s} {'extra/elem-force':>16s} {'active pairs':>12s}")
    for fr in args.fractions:
        times = {}
        for contact in (False, True):
            model, beam = build(fr, contact, args.nx, args.ny, args.mu, args.device)
            sim = wc.Simulation(model, progress=False, energy_interval=1e9, check_interval=10**9)
            sim.run(t_end=1.5e-4)  # strike, then time the free vibration with a breathing crack
            times[contact] = time_steps(sim, args.steps)
            if contact:
                active = sim.solver.contact.last.get("active", 0)
                slaves = sum(d.count for d in sim.solver.contact.directions)
                elem = element_kernel_time(sim)
        extra = times[True] - times[False]
        rec = {"crack_fraction": fr, "elements": model.element_count, "slave_nodes": slaves,
               "step_no_contact_s": times[False], "step_contact_s": times[True], "element_force_s": elem,
               "contact_extra_per_step": extra / times[False], "contact_extra_per_element_force": extra / elem,
               "active_pairs_last_step": active, "device": args.device, "mu": args.mu}
        records.append(rec)
        print(f"{fr:6.0%} {model.element_count:8d} {slaves:6d} {times[False] * 1e6:13.1f} {times[True] * 1e6:10.1f} "
              f"{elem * 1e6:11.1f} {extra / times[False]:10.0%} {extra / elem:16.0%} {active:12d}")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump({"records": records, "machine": {"cpu": platform.processor() or platform.machine(),
                                                       "warp": wp.__version__}}, fh, indent=2)
    return records


if __name__ == "__main__":
    main()
