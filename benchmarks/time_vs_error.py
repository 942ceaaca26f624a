"""Time against error: the first two vertical bending frequencies of the steel cantilever, per element type and
mesh, against the wall time it takes to get them — warpcrack and, as a peer, CalculiX (ccx) on the same meshes.

The cantilever is that of ``examples/cantilever.py`` (L = 0.3 m, b = 0.02 m, h = 0.01 m, E = 210 GPa, ν = 0.3,
ρ = 7850 kg/m³, clamped at x = 0, a 100 N half-sine tip pulse of 0.1 ms along −z).

Frequencies. f1 and f2 of every case are the modal frequencies of its mesh (eigsh on warpcrack's own stiffness
and lumped mass, ``warpcrack.modal.modal_analysis``; vertical bending = the modes whose Σu_z² share is > 0.6).
The FFT peaks of the explicit transient equal the modal frequencies of the same mesh to within a bin
(docs/verification.md rung 7, tested in tests/test_cantilever.py), so the modal value *is* the frequency the transient
would give, and the transient is run here only to time it. Errors are relative, signed (f − f_ref)/f_ref:

- ``f1_error``, ``f2_error``: against the converged value, the finest hex8i mesh run (240×8×8; 120×4×4 with
  ``--quick``), whose own error is estimated by Richardson extrapolation from the next-coarser hex8i mesh;
- ``f1_error_vs_euler_bernoulli``: against Euler–Bernoulli (92.835 Hz, 581.79 Hz; docs/verification.md rung 6),
  which a 3-D solid does not converge to exactly (shear, Poisson and width effects: about +0.2 % on f1).

Times (one thread everywhere: Warp's CPU backend runs kernels serially; numpy/scipy and ccx are held to one
thread through OMP_NUM_THREADS=1 and the like). Each is measured twice over: wall clock (``wall_*``) and CPU time
of the process (``cpu_*``: ``time.process_time`` for warpcrack, the child's user + system time for ccx). For
one-thread runs on an idle core the two agree; on a shared machine the wall clock also counts the time other
processes held the core, so ``--clock`` (default ``cpu`` on the cpu device, ``wall`` on a GPU) picks the one that
ranks the cases, draws the plot and gives ``time_to_1pct_s``; both are in the records and the summary.

- ``wall_per_ms_s`` / ``cpu_per_ms_s``: seconds per simulated millisecond of the explicit transient, as a user would
  run it (``warpcrack.Simulation`` with its default Δt = 0.9 × the stable estimate, a tip history every 20 µs, the
  default energy and divergence checks, no files), the shorter of two consecutive stretches of about ``--target``
  seconds each, after a warm-up to t = 80 µs and a short calibration run of the same simulation. The warm-up
  matters: until the pulse's wave front has crossed the beam (~60 µs) the field ahead of it holds float32
  subnormals, and those steps cost 2–5× more than the rest of a transient; a record of a second is almost all
  "the rest".
- ``wall_s`` / ``cpu_s``: the time to resolve the spectrum: the transient length that separates f1 with a 1 %
  frequency resolution — a record whose FFT bin width is 1 % of f1, T = 1/(0.01 · f1_ref) = 1.075 s of simulated
  time (the same T for every case) — times the cost per simulated ms (extrapolated, not run).
- ``modal_wall_s`` / ``modal_cpu_s``: the modal analysis (warpcrack: stiffness assembly + eigsh, 10 modes;
  CalculiX: the whole ``*FREQUENCY`` job).

CalculiX (when ``ccx`` is on PATH; ``benchmarks/calculix.py``): the same nodes and elements (C3D8R, C3D8, C3D8I,
C3D4 for hex8r, hex8, hex8i, tet4; hex8_bbar has no CalculiX equivalent) in two jobs. ``*FREQUENCY`` (10 modes,
consistent mass) gives f1 and f2, the z-bending modes told apart by the Σu_z² share of the .frd mode shapes.
``*DYNAMIC, EXPLICIT`` with the same tip forces (split by lumped mass, as warpcrack does) and ccx's own
increment: a 1 ns job gives the fixed cost (input, assembly) and ccx's Courant estimate, a 50-increment job the
early cost per ms (``cpu_per_ms_early_s``), and the timed job runs from rest to T = max(80 µs, about 1.5 ×
``--target`` seconds; twice, the shorter counting, when that takes under 5 s): its cost per simulated ms is its
time over and above the 1 ns job's, over T. Unlike
warpcrack's, ccx's cost per increment barely changes over the first 80 µs (double precision: no subnormals that
early; within ~10 % for the hexahedra, ≤ 1.3× for C3D4), so the timed job needs no warm-up; the difference of two
jobs would leave the first 80 µs out, but on a busy machine it drowns in the run-to-run spread (±10–20 % of a 20 s
job). A case whose 80 µs would take longer than ``--ccx-budget`` seconds (estimated from the early cost) is
reported as not run. ccx's tip displacement near 80 µs is checked against warpcrack's transient on the same mesh —
a check that it is the same problem (load, mass, units), not of the frequency: early in a transient the response
is local — and an element whose ccx explicit response differs by more than 25 % is reported but not counted.
``time_to_1pct_s`` for each solver is the smallest time to resolve the spectrum over its counted cases whose
|f1_error| ≤ 1 % (the reference excluded), and ``ratio_calculix_over_warpcrack`` = CalculiX / warpcrack
(``*_wall_*`` and ``*_cpu_*`` variants for both clocks). Per case, ``cpu_per_ms_ratio_vs_warpcrack`` compares the
two solvers on the same mesh and ``cpu_per_step_ratio_vs_warpcrack`` the cost of one increment (the rest is ccx's
smaller Δt).

Recommendation: for 5 %, 1 % and 0.2 %, the warpcrack element and mesh with the smallest time to resolve the
spectrum among the cases whose |f1_error| and |f2_error| are both within the bound.

    python benchmarks/time_vs_error.py                           # all elements, 3–4 meshes each, CalculiX if found
    python benchmarks/time_vs_error.py --quick --no-calculix --json out.json --png out.png   # the smoke test
    python benchmarks/time_vs_error.py --elements hex8i hex8r --csv table.csv --keep
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_var] = "1"  # one thread for numpy/scipy (set before they load), as for Warp's CPU backend and ccx

import argparse  # noqa: E402
import csv  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import platform  # noqa: E402
import shutil  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402
import warp as wp  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(ROOT, "examples"))
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import calculix as cx  # noqa: E402
import cantilever  # noqa: E402

import warpcrack as wc  # noqa: E402
from warpcrack.modal import modal_analysis  # noqa: E402

ELEMENTS = ("hex8r", "hex8", "hex8_bbar", "hex8i", "tet4")
MESHES = {
    "hex8i": [(15, 1, 1), (30, 2, 2), (60, 4, 2), (120, 4, 4)],
    "hex8r": [(30, 2, 2), (60, 4, 4), (120, 4, 8), (240, 4, 8)],
    "hex8": [(60, 4, 2), (120, 4, 4), (240, 4, 4), (240, 4, 8)],
    "hex8_bbar": [(30, 2, 2), (60, 4, 2), (120, 4, 4), (240, 4, 4)],
    "tet4": [(30, 2, 2), (60, 4, 4), (120, 4, 8)],
}
QUICK_MESHES = {
    "hex8i": [(15, 1, 1), (30, 2, 2)],
    "hex8r": [(30, 2, 2), (60, 4, 4)],
    "hex8": [(60, 4, 2), (120, 4, 4)],
    "hex8_bbar": [(30, 2, 2), (60, 4, 2)],
    "tet4": [(30, 2, 2), (60, 4, 4)],
}
REFERENCE = ("hex8i", (240, 8, 8))
QUICK_REFERENCE = ("hex8i", (120, 4, 4))
QUICK_CALCULIX_CASE = ("hex8r", (30, 2, 2))
MODES = 10
RESOLUTION = 0.01  # the FFT bin width that "resolves" f1: 1 % of f1
THRESHOLDS = {"5%": 0.05, "1%": 0.01, "0.2%": 0.002}
HISTORY_INTERVAL = 2e-5  # s, the tip history a user records to get the spectrum (50 kHz)
BENDING_SHARE = 0.6  # a mode is vertical bending when Σ u_z² / Σ |u|² is above this (as examples/cantilever.py)
# ccx's explicit tip displacement within 25 % of warpcrack's on the same mesh: the same problem (load, mass, units).
# C3D8 and C3D4 agree to 0.2 %; C3D8R to within ~10 % on coarse meshes (another hourglass control than hex8r's)
AGREEMENT = 0.25
FLOOR = 1e-5  # plotted |error| floor (log axis)
WARM_T = 8e-5  # s: the transients are timed after this (the pulse's wave front has crossed the beam)


def mesh_name(mesh_n) -> str:
    return "x".join(map(str, mesh_n))


def tip_forces(model, mesh, total=-100.0):
    """The tip load as warpcrack applies it: the resultant split over the tip nodes by their lumped mass [N]."""
    tip = mesh.node_sets["tip"]
    m = model.mass_host[tip]
    forces = np.zeros((tip.size, 3))
    forces[:, 2] = total * m / m.sum()
    return tip, forces


def pulse_table(duration=1e-4, points=21):
    """The half-sine pulse of ``build_model`` as (t, a) pairs for a tabular amplitude."""
    t = np.linspace(0.0, duration, points)
    return [(float(x), float(np.sin(np.pi * x / duration))) for x in t] + [(1e3, 0.0)]


def time_transient(model, target_s, repeats=2):
    """Seconds (wall and CPU) per simulated ms of the explicit transient (see the module docstring), Δt, steps."""
    sim = wc.Simulation(model, outputs=wc.Outputs(history_sets=["tip_top_centre"], history_interval=HISTORY_INTERVAL),
                        progress=False)
    # warm-up: kernels load (or compile), and the pulse's wave front crosses the beam (ahead of it the field
    # holds float32 subnormals, which make the first ~60 µs several times slower per step than the rest)
    sim.run(t_end=max(WARM_T, 20 * sim.dt))
    t0 = time.perf_counter()
    sim.run(steps=30)
    per_step = (time.perf_counter() - t0) / 30
    steps = int(min(max(target_s / per_step, 50), 2_000_000))
    t_start = sim.time
    wall = cpu = math.inf
    for _ in range(repeats):  # consecutive stretches of the same transient; the shortest of each clock
        t0, c0 = time.perf_counter(), time.process_time()
        result = sim.run(steps=steps)
        wall = min(wall, time.perf_counter() - t0)
        cpu = min(cpu, time.process_time() - c0)
    simulated_ms = steps * sim.dt * 1e3
    return {"wall_per_ms_s": wall / simulated_ms, "cpu_per_ms_s": cpu / simulated_ms, "dt_s": sim.dt,
            "stable_dt_s": float(model.stable_dt), "timed_steps": steps, "timed_simulated_ms": simulated_ms,
            "timed_wall_s": wall, "timed_cpu_s": cpu, "timed_from_s": t_start,
            "energy_balance_error": float(result.energy_balance_error)}


def warpcrack_case(element, mesh_n, device, target_s, timed=True):
    """Modal frequencies and timings of one warpcrack case."""
    model, mesh = cantilever.build_model(element, mesh_n, device)
    t0, c0 = time.perf_counter(), time.process_time()
    modal = modal_analysis(model, modes=MODES)
    modal_wall, modal_cpu = time.perf_counter() - t0, time.process_time() - c0
    vert = cantilever.vertical_bending_modes(modal)
    rec = {"solver": "warpcrack", "element": element, "mesh": mesh_name(mesh_n), "mesh_n": list(mesh_n),
           "elements": int(model.element_count), "nodes": int(model.node_count),
           "f1_hz": float(vert[0]), "f2_hz": float(vert[1]) if vert.size > 1 else float("nan"),
           "modal_wall_s": modal_wall, "modal_cpu_s": modal_cpu, "device": str(model.device), "available": True,
           "note": ""}
    if timed:
        rec.update(time_transient(model, target_s))
    return rec, model, mesh


def warpcrack_tip_history(model, t_end):
    """u_z of the tip sensor, every step, from 0 to t_end (for the check of ccx's explicit response)."""
    sim = wc.Simulation(model, outputs=wc.Outputs(history_sets=["tip_top_centre"]), progress=False)
    result = sim.run(t_end=t_end + sim.dt)
    h = result.history["tip_top_centre"]
    return h["t"], h["u"][:, 2]


def calculix_case(element, mesh_n, model, mesh, wc_rec, target_s, workdir, ccx_budget_s):
    """CalculiX *FREQUENCY and *DYNAMIC, EXPLICIT on warpcrack's mesh; never raises (failures go in 'note')."""
    ccx_type = cx.CCX_ELEMENT[element]
    rec = {"solver": "calculix", "element": element, "ccx_element": ccx_type, "mesh": mesh_name(mesh_n),
           "mesh_n": list(mesh_n), "elements": int(model.element_count), "nodes": int(model.node_count),
           "f1_hz": None, "f2_hz": None, "f1_warpcrack_same_mesh_hz": wc_rec["f1_hz"],
           "f2_warpcrack_same_mesh_hz": wc_rec["f2_hz"], "modal_wall_s": None, "modal_cpu_s": None,
           "wall_per_ms_s": None, "cpu_per_ms_s": None, "dt_s": None, "ccx_stable_estimate_s": None,
           "warpcrack_dt_s": wc_rec.get("dt_s"), "threads": 1,
           "available": False, "explicit_available": False, "explicit_agrees": None, "note": ""}
    notes = []
    job = f"{element}_{mesh_name(mesh_n)}"
    cells = model.blocks[0].connectivity
    common = dict(E=cantilever.STEEL.E, nu=cantilever.STEEL.nu, rho=cantilever.STEEL.rho,
                  title=f"warpcrack time_vs_error cantilever {element} {mesh_name(mesh_n)}")
    clamp = mesh.node_sets["clamp"]
    # 1. frequency job
    try:
        text = cx.write_inp(None, model.coords, cells, ccx_type, clamp, step="frequency", modes=MODES, **common)
        run = cx.run_ccx(workdir, job + "_freq", text, timeout=900, read_frd=True)
        if run.error:
            raise RuntimeError(f"*FREQUENCY: {run.error}")
        eig = cx.parse_eigenvalues(run.dat)
        shapes = cx.parse_frd_modes(run.frd, model.node_count)
        freqs = eig[:, 3]
        if len(shapes) == len(freqs):
            shares = np.array([cx.bending_share(s) for s in shapes])
            vert = freqs[shares > BENDING_SHARE]
            rec["mode_identification"] = f"z share of the .frd mode shapes > {BENDING_SHARE}"
        else:  # no usable mode shapes: the modes nearest warpcrack's on the same mesh
            vert = np.array([freqs[np.argmin(np.abs(freqs - wc_rec[k]))] for k in ("f1_hz", "f2_hz")])
            rec["mode_identification"] = "nearest to warpcrack's modal frequencies on the same mesh"
        rec.update(f1_hz=float(vert[0]), f2_hz=float(vert[1]) if vert.size > 1 else None, modal_wall_s=run.wall_s,
                   modal_cpu_s=run.cpu_s, available=True, ccx_frequencies_hz=[float(f) for f in freqs])
    except Exception as exc:  # noqa: BLE001 — a peer failure is a result, not a crash
        notes.append(f"frequency job failed: {exc}")
    # 2. explicit job: fixed cost from a 1 ns step, then the cost per simulated ms from longer steps
    try:
        tip, forces = tip_forces(model, mesh)
        sensor = mesh.node_sets["tip_top_centre"]

        def explicit(t_end, print_every):
            text = cx.write_inp(None, model.coords, cells, ccx_type, clamp, step="explicit", t_end=t_end,
                                dt0=min(wc_rec.get("dt_s") or t_end, t_end), nodal_forces=(tip, forces),
                                amplitude=pulse_table(), sensor=sensor, print_every=print_every, **common)
            r = cx.run_ccx(workdir, job + "_explicit", text, timeout=600)
            if r.error:
                raise RuntimeError(f"*DYNAMIC, EXPLICIT: {r.error}")
            return r

        probe = explicit(1e-9, 10**9)  # one increment cut to 1 ns: the fixed cost and ccx's Courant estimate
        estimate = cx.parse_explicit_increment(probe.stdout).get("stable_estimate_s")
        if not estimate:
            raise RuntimeError("*DYNAMIC, EXPLICIT: no 'COURANT initial stable time increment' in the ccx output")
        rec.update(ccx_stable_estimate_s=estimate, ccx_setup_s=probe.wall_s, ccx_setup_cpu_s=probe.cpu_s)
        # 50 increments from rest: the early cost per ms, which sizes the timed run
        early = explicit(50.5 * estimate, 10**9)
        early_rate = max(early.cpu_s - probe.cpu_s, 1e-3) / (50.5 * estimate * 1e3)
        rec["cpu_per_ms_early_s"] = early_rate
        if early_rate * WARM_T * 1e3 > ccx_budget_s:
            raise RuntimeError(f"not run: {WARM_T * 1e6:.0f} µs would take about {early_rate * WARM_T * 1e3:.0f} s "
                               f"(early cost {early_rate:.3g} s per simulated ms) > --ccx-budget {ccx_budget_s:g} s")
        # the timed run: from rest to T ≥ 80 µs, about 1.5 × target seconds when that is longer; its cost per ms
        # over and above the 1 ns job's fixed cost (ccx's cost per increment barely changes over the first 80 µs)
        t_end = max(WARM_T, min(1.5 * target_s / early_rate * 1e-3, 20000 * estimate))
        n_warm = max(1, int(round(WARM_T / estimate)))
        # U printed every ~80 µs of simulated time (the check below); a job expected to take under 5 s runs twice
        # and the shorter counts (per clock), as warpcrack's stretches do
        runs = [explicit(t_end, n_warm) for _ in range(2 if early_rate * t_end * 1e3 < 5.0 else 1)]
        timed = runs[0]
        inc = cx.parse_explicit_increment(timed.stdout)
        extra = min(r.wall_s for r in runs) - probe.wall_s
        extra_cpu = min(r.cpu_s for r in runs) - probe.cpu_s
        timed_ms = (t_end - 1e-9) * 1e3
        rec.update(dt_s=inc.get("selected_s", estimate), wall_per_ms_s=extra / timed_ms if extra > 0 else None,
                   cpu_per_ms_s=extra_cpu / timed_ms if extra_cpu > 0 else None,
                   timed_increments=int(round(t_end / estimate)), timed_simulated_ms=timed_ms, timed_wall_s=extra,
                   timed_cpu_s=extra_cpu, timed_from_s=0.0, explicit_available=True,
                   ccx_explicit_runs=[{"t_end_s": t, "wall_s": r.wall_s, "cpu_s": r.cpu_s}
                                      for t, r in [(1e-9, probe), (50.5 * estimate, early)]
                                      + [(t_end, r) for r in runs]])
        if min(extra, extra_cpu) < 0.3 * target_s:
            notes.append(f"explicit timing from {extra:.3f} s (wall), {extra_cpu:.3f} s (CPU): imprecise")
        # the same problem? ccx's tip u_z against warpcrack's on the same mesh near 80 µs, early enough that the
        # two elements' different stiffness has not yet built up a phase difference
        t_c, u_c = cx.parse_node_print(timed.dat)
        if t_c.size:
            k = int(np.argmin(np.abs(t_c - WARM_T)))
            tc, uc = t_c[k], u_c[k, 2]
            tw, uw = warpcrack_tip_history(model, tc)
            ref_u = float(np.interp(tc, tw, uw))
            ratio = float(uc / ref_u) if ref_u != 0 else float("nan")
            rec.update(u_tip_check_time_s=float(tc), u_tip_ccx_m=float(uc), u_tip_warpcrack_m=ref_u,
                       u_tip_ratio_vs_warpcrack=ratio, explicit_agrees=bool(abs(ratio - 1.0) <= AGREEMENT))
            if not rec["explicit_agrees"]:
                notes.append(f"ccx explicit tip displacement is {ratio:.2f}× warpcrack's on the same mesh at "
                             f"t = {tc * 1e6:.1f} µs: not the same response, not counted")
        if rec.get("cpu_per_ms_s") and wc_rec.get("cpu_per_ms_s"):
            rec["cpu_per_ms_ratio_vs_warpcrack"] = rec["cpu_per_ms_s"] / wc_rec["cpu_per_ms_s"]
            rec["cpu_per_step_ratio_vs_warpcrack"] = (rec["cpu_per_ms_s"] * rec["dt_s"]
                                                      / (wc_rec["cpu_per_ms_s"] * wc_rec["dt_s"]))
    except Exception as exc:  # noqa: BLE001
        notes.append(f"explicit not available: {exc}")
    rec["note"] = "; ".join(notes)
    return rec


def finish_record(rec, ref, T_resolve):
    """Errors against the reference and Euler–Bernoulli, and the time to resolve the spectrum."""
    eb = (cantilever.euler_bernoulli_hz(0), cantilever.euler_bernoulli_hz(1))

    def rel(a, b):
        return (a - b) / b if (a is not None and b and math.isfinite(a)) else None

    rec["f1_error"] = rel(rec["f1_hz"], ref["f1_hz"])
    rec["f2_error"] = rel(rec["f2_hz"], ref["f2_hz"])
    rec["f1_error_vs_euler_bernoulli"] = rel(rec["f1_hz"], eb[0])
    rec["f2_error_vs_euler_bernoulli"] = rel(rec["f2_hz"], eb[1])
    rec["T_resolve_s"] = T_resolve
    for clock in ("wall", "cpu"):
        rate = rec.get(f"{clock}_per_ms_s")
        rec[f"{clock}_s"] = rate * T_resolve * 1e3 if rate else None
    return rec


def counted(rec, clock="wall") -> bool:
    """A case that can stand for its solver: timed, frequencies known, not the reference, a valid response."""
    return (rec.get(f"{clock}_s") is not None and rec.get("f1_error") is not None and not rec.get("reference")
            and rec.get("explicit_agrees") is not False)


def within(rec, bound, both=False) -> bool:
    errs = [rec["f1_error"]] + ([rec["f2_error"]] if both else [])
    return all(e is not None and abs(e) <= bound for e in errs)


def cheapest(records, bound, clock="wall", both=False, modal=False, strict=True):
    """The case with the smallest time to resolve the spectrum (or modal time) whose error is within ``bound``.

    ``strict``: leave out the cases whose ccx explicit response disagrees with warpcrack's (for the transient)."""
    key = f"modal_{clock}_s" if modal else f"{clock}_s"
    cands = [r for r in records if r.get(key) is not None and r.get("f1_error") is not None
             and not r.get("reference") and within(r, bound, both)
             and (modal or not strict or r.get("explicit_agrees") is not False)]
    return min(cands, key=lambda r: r[key]) if cands else None


def describe(rec, clock) -> str:
    return (f"{rec['element']} {rec['mesh'].replace('x', '×')} ({rec['elements']} elements): f1 error "
            f"{rec['f1_error']:+.2%}, f2 error {rec['f2_error']:+.2%}; {rec[f'{clock}_s']:.3g} s ({clock}) to "
            f"resolve f1 at 1 % ({rec[f'{clock}_per_ms_s']:.3g} s per simulated ms, Δt {rec['dt_s']:.3g} s); "
            f"modal analysis {rec[f'modal_{clock}_s']:.2g} s")


def summarize(records, ref, T_resolve, calculix_ran, clock):
    solvers = ["warpcrack"] + (["calculix"] if calculix_ran else [])
    out = {"clock": clock}
    for c in ("wall", "cpu"):
        best = {sv: cheapest([r for r in records if r["solver"] == sv], 0.01, c) for sv in solvers}
        t = {sv: (b[f"{c}_s"] if b else None) for sv, b in best.items()}
        out[f"time_to_1pct_{c}_s"] = t
        out[f"case_to_1pct_{c}"] = {sv: (f"{b['element']} {b['mesh']}" if b else None) for sv, b in best.items()}
        out[f"ratio_calculix_over_warpcrack_{c}"] = (t["calculix"] / t["warpcrack"]
                                                     if t.get("calculix") and t.get("warpcrack") else None)
        loose = {sv: cheapest([r for r in records if r["solver"] == sv], 0.01, c, strict=False) for sv in solvers}
        out[f"time_to_1pct_{c}_s_counting_disagreeing"] = {sv: (b[f"{c}_s"] if b else None) for sv, b in loose.items()}
        modal = {sv: cheapest([r for r in records if r["solver"] == sv], 0.01, c, modal=True) for sv in solvers}
        out[f"modal_time_to_1pct_{c}_s"] = {sv: (b[f"modal_{c}_s"] if b else None) for sv, b in modal.items()}
        out[f"modal_case_to_1pct_{c}"] = {sv: (f"{b['element']} {b['mesh']}" if b else None)
                                          for sv, b in modal.items()}
    out["time_to_1pct_s"] = out[f"time_to_1pct_{clock}_s"]
    out["case_to_1pct"] = out[f"case_to_1pct_{clock}"]
    out["ratio_calculix_over_warpcrack"] = out[f"ratio_calculix_over_warpcrack_{clock}"]
    wc_records = [r for r in records if r["solver"] == "warpcrack"]
    recommendation, detail = {}, {}
    for label, bound in THRESHOLDS.items():
        best = cheapest(wc_records, bound, clock, both=True)
        recommendation[label] = describe(best, clock) if best else f"no warpcrack case run here reaches {label}"
        detail[label] = {"element": best["element"], "mesh": best["mesh"]} if best else None
    eb = (cantilever.euler_bernoulli_hz(0), cantilever.euler_bernoulli_hz(1))
    out.update(recommendation=recommendation, recommendation_case=detail, reference=ref,
               euler_bernoulli_hz=list(eb), T_resolve_s=T_resolve, frequency_resolution=RESOLUTION)
    return out


def pareto_front(points):
    """Indices of the points (cost, error) that no other point beats in both, by increasing cost."""
    order = sorted(range(len(points)), key=lambda i: (points[i][0], points[i][1]))
    front, best = [], math.inf
    for i in order:
        if points[i][1] < best:
            front.append(i)
            best = points[i][1]
    return front


def plot(records, path, title, clock="wall"):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import matplotlib.ticker

    colours = {e: f"C{k}" for k, e in enumerate(ELEMENTS)}
    markers = {"warpcrack": "o", "calculix": "s"}
    fig, axes = plt.subplots(1, 2, figsize=(13, 6.3))
    what = {"wall": "wall time", "cpu": "CPU time (one core)"}[clock]
    for ax, key, xlabel in ((axes[0], f"{clock}_s", f"{what} to resolve f1 at 1 % (explicit transient) [s]"),
                            (axes[1], f"modal_{clock}_s", f"{what} of the modal analysis [s]")):
        for solver, ls in (("warpcrack", "-"), ("calculix", "--")):
            rs = [r for r in records if r["solver"] == solver and r.get(key) and r.get("f1_error") is not None
                  and not r.get("reference") and (key.startswith("modal") or r.get("explicit_agrees") is not False)]
            if not rs:
                continue
            pts = [(r[key], max(abs(r["f1_error"]), FLOOR)) for r in rs]
            for element in ELEMENTS:
                sel = [p for p, r in zip(pts, rs) if r["element"] == element]
                if sel:
                    x, y = zip(*sel)
                    ax.scatter(x, y, marker=markers[solver], color=colours[element], s=45,
                               facecolors=colours[element] if solver == "warpcrack" else "none",
                               label=f"{solver} {element}")
            front = [pts[i] for i in pareto_front(pts)]
            fx, fy = zip(*front)
            colour = "k" if solver == "warpcrack" else "0.45"
            xmax = max(x for x, _ in pts)
            # the front as a staircase, held out to the costliest case (nothing to its right does better)
            ax.step(list(fx) + [xmax * 1.3], list(fy) + [fy[-1]], where="post", ls=ls, color=colour, lw=1.2,
                    label=f"{solver} Pareto front")
            ax.scatter(fx, fy, s=130, facecolors="none", edgecolors=colour, lw=1.0)
        for label, bound in THRESHOLDS.items():
            ax.axhline(bound, color="0.8", lw=0.8, zorder=0)
            ax.annotate(label, (1.0, bound), xycoords=("axes fraction", "data"), ha="right", va="bottom",
                        fontsize=8, color="0.4")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
        ax.set_xlabel(xlabel)
        ax.set_ylabel("|f1 error| against converged hex8i")
        ax.grid(True, which="both", alpha=0.25)
    handles, labels = axes[0].get_legend_handles_labels()
    more = [(h, lab) for h, lab in zip(*axes[1].get_legend_handles_labels()) if lab not in labels]
    if more:  # cases that appear only in the modal panel (e.g. CalculiX C3D8I, whose explicit run is left out)
        handles += [h for h, _ in more]
        labels += [lab for _, lab in more]
    fig.legend(handles, labels, fontsize=8, loc="lower center", ncol=6, frameon=False)
    left_out = [f"{r['ccx_element']} {r['mesh']}" for r in sorted(records, key=lambda r: r["elements"])
                if r.get("explicit_agrees") is False]
    if left_out:
        fig.text(0.01, 0.005, "left out of the transient panel (CalculiX explicit response disagrees with "
                 f"warpcrack's on the same mesh): {', '.join(left_out)}", fontsize=7, color="0.4")
    fig.suptitle(title)
    fig.tight_layout(rect=(0, 0.1, 1, 1))
    fig.savefig(path, dpi=110)
    plt.close(fig)


CSV_KEYS = ("solver", "element", "mesh", "elements", "nodes", "f1_hz", "f1_error", "f2_hz", "f2_error",
            "f1_error_vs_euler_bernoulli", "f2_error_vs_euler_bernoulli", "dt_s", "ccx_stable_estimate_s",
            "wall_per_ms_s", "cpu_per_ms_s", "wall_s", "cpu_s", "modal_wall_s", "modal_cpu_s",
            "cpu_per_ms_early_s", "timed_simulated_ms", "timed_wall_s", "timed_cpu_s", "reference",
            "explicit_agrees", "u_tip_ratio_vs_warpcrack", "note")


def write_csv(records, path):
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(CSV_KEYS)
        for r in records:
            w.writerow(["" if r.get(k) is None else r.get(k) for k in CSV_KEYS])


def fmt(value, spec, width):
    return ("—" if value is None else format(value, spec)).rjust(width)


def print_table(records):
    print(f"{'solver':9s} {'element':9s} {'mesh':9s} {'elem':>6s} {'f1 Hz':>8s} {'f1 err':>8s} {'f2 Hz':>8s} "
          f"{'f2 err':>8s} {'f1 vs EB':>8s} {'dt s':>9s} {'wall s/ms':>9s} {'cpu s/ms':>9s} {'wall_s':>9s} "
          f"{'cpu_s':>9s} {'modal s':>8s}  note")
    for r in records:
        print(f"{r['solver']:9s} {r['element']:9s} {r['mesh']:9s} {r['elements']:6d} {fmt(r['f1_hz'], '.3f', 8)} "
              f"{fmt(r['f1_error'], '+.2%', 8)} {fmt(r['f2_hz'], '.2f', 8)} {fmt(r['f2_error'], '+.2%', 8)} "
              f"{fmt(r['f1_error_vs_euler_bernoulli'], '+.2%', 8)} {fmt(r.get('dt_s'), '.3g', 9)} "
              f"{fmt(r.get('wall_per_ms_s'), '.3g', 9)} {fmt(r.get('cpu_per_ms_s'), '.3g', 9)} "
              f"{fmt(r.get('wall_s'), '.4g', 9)} {fmt(r.get('cpu_s'), '.4g', 9)} "
              f"{fmt(r.get('modal_wall_s'), '.3g', 8)}  {'reference ' if r.get('reference') else ''}{r['note']}")


def ccx_version():
    try:
        out = subprocess.run([cx.ccx_path(), "-v"], capture_output=True, text=True, timeout=30).stdout
        return " ".join(out.split()) or None
    except Exception:  # noqa: BLE001
        return None


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--quick", action="store_true", help="hex8r and hex8i, 2 meshes each, short timings, one "
                   "CalculiX case (for tests; < 60 s)")
    p.add_argument("--elements", nargs="+", choices=ELEMENTS, default=None, help="element types (default all; "
                   "quick: hex8r hex8i)")
    p.add_argument("--no-calculix", action="store_true", help="skip the CalculiX peer")
    p.add_argument("--target", type=float, default=None, help="wall seconds of each timed transient (default 1.0, "
                   "quick 0.1)")
    p.add_argument("--ccx-budget", type=float, default=60.0, help="skip a CalculiX explicit timing whose 80 µs "
                   "would take longer than this [s] (estimated from 50 increments; default 60)")
    p.add_argument("--device", default="cpu", help="Warp device of the warpcrack runs (default cpu)")
    p.add_argument("--clock", choices=("cpu", "wall"), default=None, help="the time that ranks cases, draws the "
                   "plot and makes time_to_1pct_s (default: cpu on the cpu device — CPU time of one-thread runs, "
                   "which a busy machine does not inflate — else wall); both are always recorded")
    p.add_argument("--json", default=None, help="write records and summary to this JSON file")
    p.add_argument("--csv", default=None, help="write the table to this CSV file")
    p.add_argument("--png", default=None, help="write the Pareto plot (error against time) to this PNG")
    p.add_argument("--keep", action="store_true", help="keep the CalculiX work directory (its path is printed)")
    args = p.parse_args(argv)
    wp.config.log_level = 30
    wp.config.quiet = True
    elements = args.elements or (["hex8r", "hex8i"] if args.quick else list(ELEMENTS))
    meshes = QUICK_MESHES if args.quick else MESHES
    target = args.target or (0.1 if args.quick else 1.0)
    clock = args.clock or ("cpu" if args.device == "cpu" else "wall")
    ref_element, ref_mesh = QUICK_REFERENCE if args.quick else REFERENCE
    use_ccx = not args.no_calculix
    if use_ccx and cx.ccx_path() is None:
        print("CalculiX: 'ccx' is not on PATH, skipping the CalculiX peer (Debian/Ubuntu: apt-get install "
              "calculix-ccx).")
        use_ccx = False
    elif not use_ccx:
        print("CalculiX: skipped (--no-calculix).")
    t_start = time.perf_counter()
    with wp.ScopedDevice(args.device):
        # the converged reference: the finest hex8i mesh, and the next-coarser one for a Richardson estimate
        ref_timed = ref_element in elements and not args.quick  # the reference is also a timed case
        ref_rec, ref_model, ref_mesh_obj = warpcrack_case(ref_element, ref_mesh, args.device, target,
                                                          timed=ref_timed)
        coarse_n = tuple(max(1, k // 2) for k in ref_mesh)
        coarse = warpcrack_case(ref_element, coarse_n, args.device, target, timed=False)[0]
        richardson = {k: ref_rec[k] + (ref_rec[k] - coarse[k]) / 3.0 for k in ("f1_hz", "f2_hz")}  # error ∝ h²
        ref = {"element": ref_element, "mesh": mesh_name(ref_mesh), "f1_hz": ref_rec["f1_hz"],
               "f2_hz": ref_rec["f2_hz"], "richardson_f1_hz": richardson["f1_hz"],
               "richardson_f2_hz": richardson["f2_hz"],
               "estimated_error": {k: (ref_rec[k] - richardson[k]) / richardson[k] for k in ("f1_hz", "f2_hz")}}
        T_resolve = 1.0 / (RESOLUTION * ref["f1_hz"])
        print(f"reference: {ref_element} {mesh_name(ref_mesh)}: f1 {ref['f1_hz']:.3f} Hz, f2 {ref['f2_hz']:.2f} Hz "
              f"(Richardson from {mesh_name(coarse_n)}: {richardson['f1_hz']:.3f}, {richardson['f2_hz']:.2f} Hz); "
              f"Euler–Bernoulli {cantilever.euler_bernoulli_hz(0):.3f}, {cantilever.euler_bernoulli_hz(1):.2f} Hz")
        print(f"time to resolve the spectrum: T = 1/(0.01·f1) = {T_resolve:.4f} s simulated × seconds per simulated "
              "second; frequencies are the modal ones of each mesh (= the transient's, docs/verification.md rung 7)")
        cases = [(e, n) for e in elements for n in meshes[e]]
        if ref_timed:
            cases.append((ref_element, ref_mesh))
        ccx_cases = {QUICK_CALCULIX_CASE} if args.quick else {c for c in cases if cx.CCX_ELEMENT[c[0]]}
        workdir = tempfile.mkdtemp(prefix="time_vs_error_ccx_") if use_ccx else None
        records = []
        try:
            for element, mesh_n in cases:
                is_ref = (element, tuple(mesh_n)) == (ref_element, tuple(ref_mesh))
                if is_ref:
                    rec, model, mesh = ref_rec, ref_model, ref_mesh_obj
                else:
                    rec, model, mesh = warpcrack_case(element, mesh_n, args.device, target)
                rec["reference"] = is_ref
                records.append(finish_record(rec, ref, T_resolve))
                print(f"  warpcrack {element:9s} {mesh_name(mesh_n):9s} f1 {rec['f1_hz']:8.3f} Hz "
                      f"({rec['f1_error']:+.2%})  {rec['wall_per_ms_s']:.3g} s/ms wall, {rec['cpu_per_ms_s']:.3g} "
                      f"CPU  modal {rec['modal_wall_s']:.2f} s", flush=True)
                if use_ccx and (element, tuple(mesh_n)) in ccx_cases:
                    crec = calculix_case(element, mesh_n, model, mesh, rec, target, workdir, args.ccx_budget)
                    crec["reference"] = False
                    crec["reference_mesh"] = is_ref
                    records.append(finish_record(crec, ref, T_resolve))
                    print(f"  calculix  {element:9s} {mesh_name(mesh_n):9s} f1 {fmt(crec['f1_hz'], '.3f', 8)} Hz  "
                          f"{fmt(crec['wall_per_ms_s'], '.3g', 5)} s/ms wall, {fmt(crec.get('cpu_per_ms_s'), '.3g', 5)}"
                          f" CPU  modal {fmt(crec['modal_wall_s'], '.2f', 5)} s"
                          f"  {crec['note']}", flush=True)
            if use_ccx:
                for element in elements:
                    if cx.CCX_ELEMENT[element] is None and not args.quick:
                        records.append({"solver": "calculix", "element": element, "ccx_element": None,
                                        "mesh": "", "mesh_n": [], "elements": 0, "f1_hz": None, "f2_hz": None,
                                        "f1_error": None, "f2_error": None, "f1_error_vs_euler_bernoulli": None,
                                        "f2_error_vs_euler_bernoulli": None, "wall_s": None, "cpu_s": None,
                                        "wall_per_ms_s": None, "cpu_per_ms_s": None, "modal_wall_s": None,
                                        "modal_cpu_s": None, "dt_s": None,
                                        "available": False, "reference": False,
                                        "note": f"not available: {cx.CCX_NO_EQUIVALENT[element]}"})
        finally:
            if workdir and args.keep:
                print(f"CalculiX work files kept in {workdir}")
            elif workdir:
                shutil.rmtree(workdir, ignore_errors=True)
    summary = summarize(records, ref, T_resolve, use_ccx, clock)
    summary["notes"] = notes(records, use_ccx)
    summary["machine"] = {"cpu": platform.processor() or platform.machine(), "cores": os.cpu_count(),
                          "warp": wp.__version__, "numpy": np.__version__, "device": args.device,
                          "calculix": ccx_version() if use_ccx else None, "threads": 1}
    summary["bench_wall_s"] = time.perf_counter() - t_start
    print()
    print_table(records)
    print()
    for c in ("cpu", "wall"):
        for solver, value in summary[f"time_to_1pct_{c}_s"].items():
            print(f"time to 1 % on f1, {c:4s} ({solver:9s}): {fmt(value, '.4g', 0)} s  "
                  f"[{summary[f'case_to_1pct_{c}'][solver]}]; modal analysis: "
                  f"{fmt(summary[f'modal_time_to_1pct_{c}_s'][solver], '.3g', 0)} s "
                  f"[{summary[f'modal_case_to_1pct_{c}'][solver]}]")
        ratio = summary[f"ratio_calculix_over_warpcrack_{c}"]
        print(f"ratio CalculiX / warpcrack ({c} time to 1 %, explicit transient, one thread each): "
              f"{'—' if ratio is None else f'{ratio:.3g}'}")
    print(f"(ranking and time_to_1pct_s by {clock} time)")
    for label, text in summary["recommendation"].items():
        print(f"pick for {label:>4s}: {text}")
    for line in summary["notes"]:
        print(f"note: {line}")
    print(f"device {args.device}, {summary['machine']['cpu']}, benchmark wall {summary['bench_wall_s']:.0f} s")
    if args.csv:
        write_csv(records, args.csv)
    if args.json:
        with open(args.json, "w") as fh:
            json.dump({"records": records, "summary": summary}, fh, indent=2, default=float)
    if args.png:
        plot(records, args.png, f"cantilever f1: error against {clock} time (one thread, {args.device})", clock)
    return {"records": records, "summary": summary}


def notes(records, use_ccx):
    out = ["frequencies are modal (eigsh) frequencies of each mesh; the transient gives the same within an FFT bin "
           "(docs/verification.md rung 7), so it is run only for its time"]
    if not use_ccx:
        return out
    out.append("CalculiX runs with OMP_NUM_THREADS=1 (and CCX_NPROC_*=1); its *FREQUENCY uses the consistent mass "
               "matrix, its explicit step a lumped mass and its own increment (the 'SELECTED time increment')")
    for r in records:
        if r["solver"] != "calculix" or r.get("dt_s") is None or not r.get("warpcrack_dt_s"):
            continue
        out.append(f"CalculiX {r['ccx_element']} {r['mesh']}: explicit increment {r['dt_s']:.3g} s (its Courant "
                   f"estimate {r['ccx_stable_estimate_s']:.3g} s) against warpcrack's {r['warpcrack_dt_s']:.3g} s "
                   f"({r['warpcrack_dt_s'] / r['dt_s']:.2f}×)"
                   + (f"; tip u_z {r['u_tip_ratio_vs_warpcrack']:.3f}× warpcrack's"
                      if r.get("u_tip_ratio_vs_warpcrack") is not None else "")
                   + (f"; CPU per simulated ms {r['cpu_per_ms_ratio_vs_warpcrack']:.3g}× warpcrack's on this mesh, "
                      f"per increment {r['cpu_per_step_ratio_vs_warpcrack']:.3g}×"
                      if r.get("cpu_per_ms_ratio_vs_warpcrack") else ""))
    return out


if __name__ == "__main__":
    main()
