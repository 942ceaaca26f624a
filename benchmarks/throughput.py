"""Element-update throughput of the explicit step, against a scipy.sparse central-difference loop on the same mesh.

For each element type and mesh size this times the bare explicit step (element force kernels, the central-
difference update and the device clock: the pre-recorded Warp launches of ``ExplicitSolver``, no outputs, no
energy, no divergence checks) and, in the same invocation on the same mesh, a baseline: a central-difference loop
in numpy/scipy with the stiffness assembled once from the solver's own element matrices (the free-dof block K_ff
of ``warpcrack.modal.assemble_stiffness``), stored as float32 CSR to match warpcrack's float32 state, and the same
lumped mass (``warpcrack.modal.lumped_mass_vector``):

    a = (f_ext(t) − K u) / m,   v += Δt a,   u += Δt v      (prescribed dofs stay at zero: they are not in K_ff)

Both count the same elements, so the ratio compares the cost of one element update. The baseline does no energy
bookkeeping (warpcrack's update also accumulates the external and damping work per node). scipy's sparse
mat-vec and numpy's element-wise ops run on one thread, as Warp's CPU backend does; on a GPU device the baseline
still runs on the CPU.

Every model starts with a small random velocity on all nodes (the same v_0 in both loops), so that no value is a
float32 subnormal: these slow both codes several-fold on x86 (see ``build_model``).

Timings: a warm-up of a few steps (the first launch compiles or loads the kernels), then a short calibration run
sets the step count so that one timing lasts about ``--target`` seconds (1.5 s; 0.2 s with ``--quick``); each
timing is repeated 3 times and the best (shortest) is kept. Meshes are beam-like boxes of cubic cells (length
along x 10× the height, width 2× the height); tet4 meshes have 6 tetrahedra per cell, so they get fewer cells.
Always included: the steel cantilever of ``examples/cantilever.py`` (L = 0.3 m, b = 0.02 m, h = 0.01 m, mesh
60×4×2, 480 hexahedra or 2880 tetrahedra) and a 200×20×5 (20 000 element) hex8r beam on the same box.

Each configuration is also timed replayed from captured graphs (``ExplicitSolver.run_plain``: what
``Simulation.run`` does between outputs; CUDA graphs on a GPU, Warp's operation-stream replay on the CPU), the
"graph µs" column; element-updates/s and the ratio use the conservative one-by-one figure. The fixed per-step cost
(Python and Warp launch overhead, no real work) is measured both ways on a 1-element model of each type and set
against the per-step time of the cantilever mesh. A configuration whose estimated peak memory is
above 8 GB (``--memory-budget``) or 80 % of the available memory is skipped with a note; ``--no-baseline`` times
warpcrack alone (for meshes whose baseline would take minutes to assemble, e.g. the largest on a GPU).

    python benchmarks/throughput.py                              # 1e3, 1e4, 1e5 elements, all types, cpu
    python benchmarks/throughput.py --elements hex8r --large     # adds ~3e5 and ~1e6 hex8r elements
    python benchmarks/throughput.py --device cuda:0 --json out.json
    python benchmarks/throughput.py --quick --elements hex8r --json out.json   # the smoke test
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import resource
import sys
import time

import numpy as np
import scipy
import scipy.sparse as sp
import warp as wp

import warpcrack as wc
from warpcrack.mesh import Layer, box_mesh
from warpcrack.modal import free_dofs, lumped_mass_vector

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import calculix as cx  # noqa: E402  (benchmarks/calculix.py)

ELEMENT_KINDS = ("hex8r", "hex8", "hex8i", "tet4")
SIZES = (1_000, 10_000, 100_000)
LARGE_SIZES = (300_000, 1_000_000)  # hex8r only
STEEL = wc.Isotropic(210e9, 0.3, 7850.0, name="steel")
CANTILEVER = dict(length=0.3, width=0.02, height=0.01, cells=(60, 4, 2))
BEAM_20K = dict(length=0.3, width=0.02, height=0.01, cells=(200, 20, 5))
BEAM_HEIGHT = 0.01  # [m] height of the generated beams; the cell edge is BEAM_HEIGHT / nz
REPEATS = 3
WARMUP_STEPS = 3
MAX_CONFIG_S = 30.0  # cap on the timed seconds of one configuration (both loops, all repeats)
MEMORY_BUDGET = 8e9  # [B] skip a configuration whose estimated peak memory is above this
ASSEMBLY_CHUNK = 10_000  # elements per chunk of the baseline's stiffness assembly


# --- meshes and models -------------------------------------------------------------------------------------------
def beam_cells(elements: int, kind: str) -> tuple[int, int, int]:
    """(nx, ny, nz) of a beam of cubic cells with nx ≈ 10 nz, ny ≈ 2 nz and about ``elements`` elements."""
    cells = elements / (6 if kind == "tet4" else 1)
    nz = max(1, round((cells / 20.0) ** (1.0 / 3.0)))
    ny = 2 * nz
    nx = max(1, round(cells / (ny * nz)))
    return nx, ny, nz


def build_model(kind: str, length: float, width: float, height: float, cells, device, seed: int = 0,
                jitter: float = 0.0):
    """Steel box clamped at x = 0 with a half-sine tip load (as in examples/cantilever.py) and a small random
    initial velocity on every node, finalized on ``device``.

    ``jitter`` > 0 moves every node by a uniform random offset of up to that fraction of the cell edge per axis,
    so that no two elements share a shape: warpcrack stores element data once per distinct shape, and on the
    regular boxes all elements share one (hexahedra) or six (tetrahedra) shapes, whose data stay in cache.

    The random velocity (1 mm/s rms) sets every node moving from the first step. Without it a wave enters a quiet
    mesh and its front trails float32 subnormals (|x| < 1.2e-38), which x86 handles in microcode: a tet4 beam of
    3e4 elements then ran its element kernel 3× slower, and scipy's mat-vec too, for the few hundred steps until
    the front had crossed the mesh; timings would depend on when they were taken.
    """
    nx, ny, nz = cells
    shape = "tetra" if kind == "tet4" else "hexahedron"
    mesh = box_mesh(length, width, [Layer(height, nz, "beam", STEEL)], nx, ny, element_shape=shape)
    if jitter > 0.0:
        edge = np.array([length / nx, width / ny, height / nz])
        offsets = np.random.default_rng(seed + 1).uniform(-1.0, 1.0, mesh.points.shape)
        mesh.points = mesh.points + jitter * edge * offsets
    builder = mesh.to_builder(element=kind)
    builder.fix("clamp")
    builder.add_nodal_load("tip", total_force=(0.0, 0.0, -100.0), amplitude=wc.HalfSine(1e-4))
    builder.set_initial_velocity(1e-3 * np.random.default_rng(seed).standard_normal((mesh.node_count, 3)))
    return builder.finalize(device)


def subnormal_fraction(x) -> float:
    """Share of entries of x that are float32 subnormals (nonzero and below the smallest normal)."""
    x = np.abs(np.asarray(x, dtype=np.float32).ravel())
    return float(np.count_nonzero((x > 0) & (x < np.finfo(np.float32).tiny))) / max(x.size, 1)


def configurations(kinds, sizes, large: bool, quick: bool) -> list[dict]:
    """The meshes to time: (label, kind, box, cells), in the order they are run."""
    out = []
    for kind in kinds:
        out.append(dict(label="cantilever", kind=kind, **CANTILEVER))
        if kind == "hex8r" and not quick:
            out.append(dict(label="beam-20k", kind=kind, **BEAM_20K))
        kind_sizes = list(sizes) + (list(LARGE_SIZES) if large and kind == "hex8r" else [])
        for n in kind_sizes:
            nx, ny, nz = beam_cells(n, kind)
            h = BEAM_HEIGHT / nz
            out.append(dict(label="beam", kind=kind, length=nx * h, width=ny * h, height=BEAM_HEIGHT,
                            cells=(nx, ny, nz)))
    return out


def estimated_peak_bytes(kind: str, cells, jitter: float = 0.0) -> float:
    """Rough peak memory of one configuration [B], from measured peaks of 1e4–1e5 element runs.

    Building the model (gmsh, the mesh arrays, finalize's per-element copies and shape deduplication) peaks at
    about 3 kB per element and keeps about 1 kB; the baseline's chunked assembly holds the nonzeros of K_ff about
    twice over while it converts them to CSR (≈ 24 B per nonzero, 81 per row for hexahedra, ~45 for tetrahedra),
    plus one chunk's COO entries. Measured: 0.92 GB for 1e5 hex8r (estimate 1.0), 7.4 GB for 1e6 (estimate 7.3).
    A jittered mesh adds one stored element matrix per element (float64 on the host, float32 on the device).
    """
    nx, ny, nz = cells
    tet = kind == "tet4"
    k = 4 if tet else 8
    elements = nx * ny * nz * (6 if tet else 1)
    nodes = (nx + 1) * (ny + 1) * (nz + 1)
    nonzeros = 3 * nodes * (45 if tet else 81)
    per_shape = elements * (3 * k) ** 2 * 24.0 if jitter > 0.0 else 0.0
    build = elements * 3000.0 + per_shape
    baseline = elements * 1000.0 + per_shape + nonzeros * 24.0 + min(elements, ASSEMBLY_CHUNK) * (3 * k) ** 2 * 60.0
    return max(build, baseline)


# --- baseline: scipy.sparse central difference -------------------------------------------------------------------
def assemble_free_stiffness(model, chunk: int = ASSEMBLY_CHUNK) -> sp.csr_matrix:
    """K_ff [N/m], the free-dof block of ``warpcrack.modal.assemble_stiffness`` (the same per-shape element
    matrices, the same dof numbering 3·node + component), as float32 CSR.

    Built ``chunk`` elements at a time straight into free-dof numbering, so no full-size COO or full K is held:
    for 1e5 hexahedra this takes a quarter of the time and less than half the memory of
    ``assemble_stiffness(model)[free][:, free]``, and it lets ~1e6 elements fit. tests/test_benchmarks.py checks
    that the two agree.
    """
    free = free_dofs(model)
    position = np.full(3 * model.node_count, -1, dtype=np.int64)
    position[free] = np.arange(free.size)
    n = free.size
    index = np.int32 if n < 2**31 else np.int64
    rows, cols, vals = [], [], []
    for b in model.blocks:
        k = b.formulation.node_count
        for start in range(0, b.element_count, chunk):
            conn = b.connectivity[start:start + chunk]
            dofs = position[(3 * conn[:, :, None] + np.arange(3)).reshape(-1, 3 * k)]
            r = np.repeat(dofs, 3 * k, axis=1).ravel()
            c = np.tile(dofs, (1, 3 * k)).ravel()
            v = b.shape_K[b.elem_shape[start:start + chunk]].ravel()
            keep = (r >= 0) & (c >= 0)
            part = sp.coo_matrix((v[keep], (r[keep], c[keep])), shape=(n, n)).tocsr()
            del r, c, v, keep
            part.sum_duplicates()
            part = part.tocoo()
            rows.append(part.row.astype(index))
            cols.append(part.col.astype(index))
            vals.append(part.data.astype(np.float32))
            del part
    # concatenate one list at a time, dropping the pieces, to keep the peak near two copies of the nonzeros
    row = np.concatenate(rows)
    del rows
    col = np.concatenate(cols)
    del cols
    val = np.concatenate(vals)
    del vals
    K = sp.coo_matrix((val, (row, col)), shape=(n, n))
    del row, col, val
    K = K.tocsr()
    K.sum_duplicates()
    return K


class ScipyCentralDifference:
    """Central-difference loop on the free dofs: K_ff (float32 CSR), lumped mass, f_ext(t) = Σ a_k(t) F_k.

    Written to be a fair baseline: arrays preallocated, every update an in-place numpy ufunc, the amplitudes of a
    run evaluated in one vectorised call, and the sparse mat-vec through scipy's compiled CSR kernel, which adds
    (−K_ff) u into a vector already holding f_ext (``K @ u`` into a fresh array where that kernel is not
    reachable).
    """

    def __init__(self, model, dt: float):
        free = free_dofs(model)
        self.K_neg = assemble_free_stiffness(model)  # negated in place: one copy of the nonzeros
        self.K_neg.sort_indices()
        np.negative(self.K_neg.data, out=self.K_neg.data)
        self.inv_m = (1.0 / lumped_mass_vector(model)[free]).astype(np.float32)
        self.loads = []  # (F_k on the free dofs at amplitude 1, amplitude object or None)
        amplitudes = model.control.amplitudes
        for nodes, force, amp in model.control.loads:
            F = np.zeros((model.node_count, 3))
            np.add.at(F, nodes, force)
            self.loads.append((F.ravel()[free].astype(np.float32), amplitudes[amp] if amp >= 0 else None))
        self.dt = np.float32(dt)
        size = free.size
        self.u = np.zeros(size, np.float32)
        self.v = model.initial_velocity.ravel()[free].astype(np.float32)  # the same v_0 as the Warp state
        self.a = np.zeros(size, np.float32)
        self.scratch = np.zeros(size, np.float32)
        self.steps = 0
        try:
            from scipy.sparse import _sparsetools

            self._matvec = _sparsetools.csr_matvec
        except (ImportError, AttributeError):
            self._matvec = None

    @property
    def dof_count(self) -> int:
        return self.u.size

    def run(self, steps: int) -> None:
        u, v, a, tmp, inv_m, dt = self.u, self.v, self.a, self.scratch, self.inv_m, self.dt
        K_neg, matvec, (rows, cols) = self.K_neg, self._matvec, self.K_neg.shape
        times = float(dt) * np.arange(self.steps, self.steps + steps)  # t_n
        loads = [(F, (np.ones(steps) if amp is None else np.asarray(amp.evaluate(times), dtype=float))
                  .astype(np.float32)) for F, amp in self.loads]
        for i in range(steps):
            a.fill(0.0)
            for F, scale in loads:
                if scale[i] != 0.0:
                    np.multiply(F, scale[i], out=tmp)
                    np.add(a, tmp, out=a)  # a = f_ext(t_n)
            if matvec is not None:
                matvec(rows, cols, K_neg.indptr, K_neg.indices, K_neg.data, u, a)  # a += (−K) u
            else:
                np.add(a, K_neg @ u, out=a)
            np.multiply(a, inv_m, out=a)  # a = (f_ext − K u) / m
            np.multiply(a, dt, out=tmp)
            np.add(v, tmp, out=v)  # v += Δt a
            np.multiply(v, dt, out=tmp)
            np.add(u, tmp, out=u)  # u += Δt v
        self.steps += steps


# --- the CalculiX peer -------------------------------------------------------------------------------------------
CCX_INCREMENTS = 100  # explicit increments timed on top of a one-increment job (its fixed cost)


def calculix_rate(model, workdir: str) -> dict:
    """CalculiX (``ccx``, one thread) ``*DYNAMIC, EXPLICIT`` on the same mesh with the same element type
    (C3D8R for hex8r): CPU seconds per increment over CCX_INCREMENTS increments, less a one-increment job's.
    Element updates per second = elements / (CPU s per increment). Raises RuntimeError when ccx fails."""
    kind = model.blocks[0].kind
    ccx_type = cx.CCX_ELEMENT[kind]
    cells = model.blocks[0].connectivity
    clamp = model.node_set("clamp")
    tip = model.node_set("tip")
    forces = np.tile([0.0, 0.0, -100.0 / tip.size], (tip.size, 1))
    common = dict(E=STEEL.E, nu=STEEL.nu, rho=STEEL.rho, nodal_forces=(tip, forces),
                  amplitude=[(0.0, 0.0), (5e-5, 1.0), (1e-4, 0.0)], title=f"warpcrack throughput {kind}")

    def job(t_end, name):
        text = cx.write_inp(None, model.coords, cells, ccx_type, clamp, step="explicit", t_end=t_end, **common)
        run = cx.run_ccx(workdir, name, text, timeout=900)
        if run.error:
            raise RuntimeError(run.error)
        return run

    probe = job(1e-9, "probe")
    estimate = cx.parse_explicit_increment(probe.stdout).get("stable_estimate_s")
    if not estimate:
        raise RuntimeError("no 'COURANT initial stable time increment' in the ccx output")
    timed = job((CCX_INCREMENTS + 0.5) * estimate, "timed")
    dt = cx.parse_explicit_increment(timed.stdout).get("selected_s", estimate)
    increments = int(round((CCX_INCREMENTS + 0.5) * estimate / dt))
    per_increment = (timed.cpu_s - probe.cpu_s) / max(increments, 1)
    return {"calculix_element": ccx_type, "calculix_increments": increments, "calculix_dt_s": dt,
            "calculix_cpu_per_increment_s": per_increment,
            "calculix_element_updates_per_s": model.element_count / per_increment, "calculix_setup_cpu_s": probe.cpu_s}


# --- timing ------------------------------------------------------------------------------------------------------
def warp_runner(sim, device):
    solver = sim.solver

    def run(steps: int) -> float:
        t0 = time.perf_counter()
        for _ in range(steps):
            solver.step(energy=False)
            solver.advance_clock()
        wp.synchronize_device(device)
        return time.perf_counter() - t0

    return run


def graph_runner(sim, device):
    """The same steps replayed from captured graphs (``ExplicitSolver.run_plain``, as ``Simulation.run`` does
    between outputs): no Python per launch."""
    solver = sim.solver

    def run(steps: int) -> float:
        t0 = time.perf_counter()
        solver.run_plain(steps)
        wp.synchronize_device(device)
        return time.perf_counter() - t0

    return run


def baseline_runner(base: ScipyCentralDifference):
    def run(steps: int) -> float:
        t0 = time.perf_counter()
        base.run(steps)
        return time.perf_counter() - t0

    return run


def calibrated_best(run, target_s: float, cap_s: float) -> tuple[int, float]:
    """Warm up, choose a step count giving about ``target_s`` per timing (at most ``cap_s``), and return
    (steps, best of REPEATS timings [s])."""
    run(WARMUP_STEPS)
    steps, elapsed = 1, run(1)
    while elapsed < 0.1 * target_s and steps < 1_000_000:  # calibration: doubling until ~10 % of the target
        steps *= 2
        elapsed = run(steps)
    per_step = max(elapsed / steps, 1e-9)
    # 10 % over the target, so that the timings do not fall short of it when the calibration ran slow
    steps = max(1, min(math.ceil(1.1 * target_s / per_step), math.floor(cap_s / per_step)))
    return steps, min(run(steps) for _ in range(REPEATS))


def step_overhead(kind: str, device, target_s: float) -> tuple[float, float]:
    """Wall time of one bare step on a 1-element model [s], launched one by one and replayed from captured
    graphs: the fixed Python and launch cost per step."""
    model = build_model(kind, 0.01, 0.01, 0.01, (1, 1, 1), device)
    sim = wc.Simulation(model, checks=wc.Checks(interval=10**9), progress=False)
    steps, seconds = calibrated_best(warp_runner(sim, model.device), target_s, target_s * 2)
    g_steps, g_seconds = calibrated_best(graph_runner(sim, model.device), target_s, target_s * 2)
    return seconds / steps, g_seconds / g_steps


def available_memory() -> float:
    """MemAvailable of /proc/meminfo [B] (inf where there is none)."""
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return float(line.split()[1]) * 1024.0
    except OSError:
        pass
    return math.inf


def measure(config: dict, device, target_s: float, jitter: float = 0.0, baseline: bool = True,
            calculix: bool = False, memory_budget: float = MEMORY_BUDGET) -> dict | None:
    """Time one configuration (warpcrack, then the baseline); None when it would not fit in memory."""
    kind, cells = config["kind"], config["cells"]
    peak = estimated_peak_bytes(kind, cells, jitter)
    limit = min(memory_budget, 0.8 * available_memory())
    mesh_name = "x".join(map(str, cells))
    if peak > limit:
        print(f"  skip {kind} {mesh_name}: estimated peak memory {peak / 1e9:.1f} GB is above {limit / 1e9:.1f} GB "
              f"(the {memory_budget / 1e9:.0f} GB budget or 80 % of the memory available)", flush=True)
        return None
    t_build = time.perf_counter()
    model = build_model(kind, config["length"], config["width"], config["height"], cells, device, jitter=jitter)
    sim = wc.Simulation(model, checks=wc.Checks(interval=10**9), progress=False)
    t_build = time.perf_counter() - t_build
    cap = MAX_CONFIG_S / (2 * REPEATS)
    steps, seconds = calibrated_best(warp_runner(sim, model.device), target_s, cap)
    rate = model.element_count * steps / seconds
    g_steps, g_seconds = calibrated_best(graph_runner(sim, model.device), target_s, cap)
    rec = {
        "element": kind,
        "elements": int(model.element_count),
        "steps": int(steps),
        "seconds": seconds,
        "element_updates_per_s": rate,
        "baseline_element_updates_per_s": None,
        "ratio_to_baseline": None,
        "device": str(model.device),
        "label": config["label"],
        "mesh": mesh_name,
        "nodes": int(model.node_count),
        "element_shapes": int(sum(b.shape_K.shape[0] for b in model.blocks)),
        "jitter": jitter,
        "step_s": seconds / steps,
        "graph_step_s": g_seconds / g_steps,
        "graph_element_updates_per_s": model.element_count * g_steps / g_seconds,
        "dt_s": sim.dt,
        "build_s": t_build,
        "repeats": REPEATS,
        "kept": "best",
        "estimated_peak_bytes": peak,
    }
    if baseline:
        base = ScipyCentralDifference(model, sim.dt)
        b_steps, b_seconds = calibrated_best(baseline_runner(base), target_s, cap)
        b_rate = model.element_count * b_steps / b_seconds
        rec.update({
            "baseline_element_updates_per_s": b_rate,
            "ratio_to_baseline": rate / b_rate,
            "baseline_steps": int(b_steps),
            "baseline_seconds": b_seconds,
            "baseline_step_s": b_seconds / b_steps,
            "baseline": "scipy.sparse CSR float32 K_ff, numpy in-place central difference, CPU",
            "baseline_dofs": int(base.dof_count),
            "baseline_K_nnz": int(base.K_neg.nnz),
            "baseline_matvec": "csr_matvec" if base._matvec is not None else "K @ u",
        })
        rec["baseline_u_subnormal_fraction"] = subnormal_fraction(base.u)
        if not np.all(np.isfinite(base.u)):
            print(f"  note: {kind} {mesh_name}: the baseline's displacements are not finite after timing", flush=True)
    if calculix:
        import tempfile

        with tempfile.TemporaryDirectory(prefix="warpcrack_ccx_") as workdir:
            try:
                rec.update(calculix_rate(model, workdir))
                rec["ratio_to_calculix_per_increment"] = rate / rec["calculix_element_updates_per_s"]
                rec["ratio_to_calculix_per_simulated_time"] = (rec["ratio_to_calculix_per_increment"] * sim.dt
                                                               / rec["calculix_dt_s"])
            except RuntimeError as exc:
                rec["calculix_note"] = f"ccx failed: {exc}"
                print(f"  note: {kind} {mesh_name}: CalculiX {exc}", flush=True)
    u = sim.state.u.numpy()
    rec["u_subnormal_fraction"] = subnormal_fraction(u)
    if not np.all(np.isfinite(u)):
        print(f"  note: {kind} {mesh_name}: warpcrack's displacements are not finite after timing", flush=True)
    rec["process_peak_rss_bytes"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024  # Linux: KiB
    return rec


# --- report ------------------------------------------------------------------------------------------------------
def machine_info(device) -> dict:
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.lower().startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    dev = wp.get_device(device)
    try:
        usable = len(os.sched_getaffinity(0))
    except AttributeError:
        usable = os.cpu_count()
    return {
        "cpu": cpu,
        "cores": os.cpu_count(),
        "cores_usable": usable,
        "platform": platform.platform(),
        "python": platform.python_version(),
        "warp": wp.__version__,
        "numpy": np.__version__,
        "scipy": scipy.__version__,
        "warpcrack": wc.__version__,
        "device": str(dev),
        "device_name": dev.name,
        "dtype": "float32 (warpcrack state and the baseline's K, u, v, a)",
    }


def _fmt(x, spec):
    return "—" if x is None else format(x, spec)


def print_table(records) -> None:
    head = (f"{'element':7s} {'mesh':>12s} {'elements':>9s} {'nodes':>9s} {'shapes':>7s} {'steps':>7s} "
            f"{'seconds':>8s} {'step µs':>9s} {'elem-upd/s':>10s} {'graph µs':>9s} {'base µs':>9s} {'base e-u/s':>10s} "
            f"{'ratio':>6s}  device")
    print(head)
    print("-" * len(head))
    for r in records:
        base_us = r.get("baseline_step_s")
        print(f"{r['element']:7s} {r['mesh']:>12s} {r['elements']:9d} {r['nodes']:9d} {r['element_shapes']:7d} "
              f"{r['steps']:7d} {r['seconds']:8.3f} {r['step_s'] * 1e6:9.1f} {r['element_updates_per_s']:10.3g} "
              f"{r['graph_step_s'] * 1e6:9.1f} {_fmt(None if base_us is None else base_us * 1e6, '9.1f'):>9s} "
              f"{_fmt(r['baseline_element_updates_per_s'], '10.3g'):>10s} {_fmt(r['ratio_to_baseline'], '6.2f'):>6s}"
              f"  {r['device']}")
    print("shapes: distinct element shapes, whose element data warpcrack stores once (see --jitter); step µs: wall "
          "time of one step, launched one by one (elem-upd/s and ratio use it); graph µs: the same steps replayed "
          "from captured graphs, as Simulation.run does between outputs; base: the scipy.sparse baseline on the "
          "same mesh; ratio: warpcrack / baseline element-updates per second")


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--device", default="cpu")
    p.add_argument("--elements", nargs="+", default=list(ELEMENT_KINDS), choices=ELEMENT_KINDS,
                   help="element types to time (default: all)")
    p.add_argument("--sizes", nargs="+", type=int, default=None, help="element counts (default 1e3 1e4 1e5)")
    p.add_argument("--quick", action="store_true", help="~1e3 elements and the cantilever, 0.2 s timings (tests)")
    p.add_argument("--large", action="store_true", help="also ~3e5 and ~1e6 hex8r elements (memory permitting)")
    p.add_argument("--target", type=float, default=None, help="seconds per timing (default 1.5, quick 0.2)")
    p.add_argument("--jitter", type=float, default=0.0,
                   help="move nodes by up to this fraction of the cell edge, so every element has its own shape "
                        "(default 0: regular boxes, one shared shape)")
    p.add_argument("--json", default=None, help="write the records and the machine description to this file")
    p.add_argument("--no-calculix", action="store_true",
                   help="skip the CalculiX peer (run by default on the cantilever and the 20k hex8r beam when "
                        "ccx is installed: apt-get install calculix-ccx)")
    p.add_argument("--no-baseline", action="store_true",
                   help="time warpcrack only (the scipy baseline of a large mesh takes minutes to assemble)")
    p.add_argument("--memory-budget", type=float, default=MEMORY_BUDGET / 1e9,
                   help=f"GB: skip a configuration estimated above it (default {MEMORY_BUDGET / 1e9:g})")
    args = p.parse_args(argv)
    if not 0.0 <= args.jitter < 0.5:
        p.error(f"--jitter {args.jitter}: give a fraction of the cell edge in [0, 0.5), which keeps every element "
                "the right way out.")
    sizes = args.sizes or ([1_000] if args.quick else list(SIZES))
    target = args.target or (0.2 if args.quick else 1.5)
    if hasattr(wp, "LOG_WARNING"):
        wp.config.log_level = wp.LOG_WARNING  # no per-module load messages (warp ≥ 1.19 has no config.quiet)
    else:
        wp.config.quiet = True

    with wp.ScopedDevice(args.device):
        machine = machine_info(args.device)
        print(f"warpcrack throughput on {machine['device']} ({machine['device_name']}); CPU {machine['cpu']}, "
              f"{machine['cores_usable']} usable cores; warp {machine['warp']}, numpy {machine['numpy']}, "
              f"scipy {machine['scipy']}")
        print(f"timings: best of {REPEATS}, each ≈{target:g} s; baseline: scipy.sparse float32 CSR central "
              "difference on the free dofs (one CPU thread)\n", flush=True)
        use_ccx = not args.no_calculix and not args.quick and cx.ccx_path() is not None
        if not args.no_calculix and not args.quick and not use_ccx:
            print("CalculiX peer skipped: no 'ccx' on PATH (apt-get install calculix-ccx)\n", flush=True)
        overhead, graph_overhead = {}, {}
        for kind in args.elements:
            overhead[kind], graph_overhead[kind] = step_overhead(kind, args.device, target)
        records = []
        for config in configurations(args.elements, sizes, args.large, args.quick):
            print(f"  {config['kind']} {config['label']} {'x'.join(map(str, config['cells']))} ...", flush=True)
            peer = use_ccx and config["label"] in ("cantilever", "beam-20k") and cx.CCX_ELEMENT.get(config["kind"])
            rec = measure(config, args.device, target, jitter=args.jitter, baseline=not args.no_baseline,
                          calculix=bool(peer), memory_budget=args.memory_budget * 1e9)
            if rec is not None:
                rec["step_overhead_s"] = overhead[rec["element"]]
                rec["graph_step_overhead_s"] = graph_overhead[rec["element"]]
                records.append(rec)
    print()
    print_table(records)
    peers = [r for r in records if r.get("calculix_element_updates_per_s")]
    if peers:
        print("\nCalculiX peer (ccx, one thread, *DYNAMIC, EXPLICIT on the same mesh, CPU time of "
              f"{CCX_INCREMENTS} increments less a one-increment job):")
        for r in peers:
            print(f"  {r['element']} {r['mesh']} ({r['elements']} elements) vs {r['calculix_element']}: ccx "
                  f"{r['calculix_cpu_per_increment_s'] * 1e3:.2f} ms/increment = "
                  f"{r['calculix_element_updates_per_s']:.3g} element-updates/s → warpcrack "
                  f"{r['ratio_to_calculix_per_increment']:.1f}× per element update, "
                  f"{r['ratio_to_calculix_per_simulated_time']:.1f}× per simulated second (Δt {r['dt_s']:.3g} vs "
                  f"ccx {r['calculix_dt_s']:.3g} s)")
    print("\nfixed per-step cost (1-element model: Python + the step's Warp launches, no real work) against the "
          "cantilever mesh:")
    for kind in args.elements:
        cant = next((r for r in records if r["element"] == kind and r["label"] == "cantilever"), None)
        line = (f"  {kind:6s} overhead {overhead[kind] * 1e6:7.1f} µs/step launched, "
                f"{graph_overhead[kind] * 1e6:6.1f} µs/step from graphs")
        if cant is not None:
            line += (f"; cantilever {cant['mesh']} ({cant['elements']} elements) {cant['step_s'] * 1e6:8.1f} / "
                     f"{cant['graph_step_s'] * 1e6:.1f} µs/step → overhead {100.0 * overhead[kind] / cant['step_s']:4.1f}"
                     f" / {100.0 * graph_overhead[kind] / cant['graph_step_s']:4.1f} % of the step")
        print(line)
    if args.json:
        with open(args.json, "w") as fh:
            json.dump({"records": records, "machine": machine,
                       "overhead_s": {k: v for k, v in overhead.items()},
                       "graph_overhead_s": {k: v for k, v in graph_overhead.items()},
                       "settings": {"target_s": target, "repeats": REPEATS, "kept": "best",
                                    "warmup_steps": WARMUP_STEPS, "quick": args.quick, "large": args.large,
                                    "jitter": args.jitter}},
                      fh, indent=2)
        print(f"\nwrote {args.json}")
    return records


if __name__ == "__main__":
    main()
