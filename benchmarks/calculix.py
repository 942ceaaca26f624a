"""CalculiX (ccx) as a peer for the cantilever benchmarks: ABAQUS-style input writer, result parsers, job runner.

The mesh is written exactly as warpcrack runs it (node coordinates and connectivity of the model, VTK node order,
which is also ABAQUS's for the linear hexahedron and tetrahedron), clamped at the node set ``CLAMP`` (dofs 1–3).
Two kinds of job, each its own ccx run:

- ``*FREQUENCY``: the lowest eigenpairs. The eigenvalue table comes from the ``.dat`` file
  (``parse_eigenvalues``) and the mode shapes from the ``.frd`` file (``parse_frd_modes``, ``*NODE FILE U``), so
  the vertical (z) bending modes are told apart the way warpcrack's ``examples/cantilever.py`` does it: the share
  of Σ u_z² in Σ |u|² over the nodes is above 0.6. ccx uses the consistent mass matrix here (warpcrack's modal
  analysis uses its lumped mass).
- ``*DYNAMIC, EXPLICIT`` (central differences with ccx's lumped mass; no ``DIRECT`` parameter: with it ccx 2.20
  hangs) with nodal forces under a tabular ``*AMPLITUDE``. ccx picks its own increment (a "volumetric Courant"
  estimate printed on stdout, ``parse_explicit_increment``), whatever the initial increment on the data line.
  ``*NODE PRINT`` of one sensor node goes to the ``.dat`` file (``parse_node_print``).

Every job runs with one thread (``OMP_NUM_THREADS=1`` and ccx's own ``CCX_NPROC_*`` variables), for a single-core
comparison with Warp's CPU backend.

Used by ``benchmarks/time_vs_error.py``; ``python benchmarks/calculix.py`` prints what ccx says about the
cantilever (a quick look, not a benchmark).
"""

from __future__ import annotations

import dataclasses
import os
import re
import resource
import shutil
import subprocess
import time

import numpy as np

__all__ = ["CCX_ELEMENT", "ccx_path", "write_inp", "parse_eigenvalues", "parse_frd_modes", "bending_share",
           "parse_explicit_increment", "parse_node_print", "run_ccx", "CcxRun", "single_thread_env"]

# warpcrack element kind → CalculiX element type (None: CalculiX has no equivalent)
CCX_ELEMENT = {"hex8r": "C3D8R", "hex8": "C3D8", "hex8i": "C3D8I", "tet4": "C3D4", "hex8_bbar": None}
CCX_NO_EQUIVALENT = {"hex8_bbar": "CalculiX has no B-bar hexahedron (C3D8 is fully integrated, C3D8R reduced)"}
_PER_LINE = 16  # ids per data line of *NSET (ABAQUS allows at most 16)


def ccx_path() -> str | None:
    """Path of the ``ccx`` executable, or None when it is not on PATH."""
    return shutil.which("ccx")


def single_thread_env() -> dict:
    """The environment for a one-thread ccx run."""
    env = dict(os.environ)
    for key in ("OMP_NUM_THREADS", "CCX_NPROC_STIFFNESS", "CCX_NPROC_RESULTS", "CCX_NPROC_EQUATION_SOLVER",
                "NUMBER_OF_CPUS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        env[key] = "1"
    return env


def _id_lines(ids) -> list[str]:
    ids = [int(i) for i in ids]
    return [", ".join(map(str, ids[k:k + _PER_LINE])) for k in range(0, len(ids), _PER_LINE)]


def write_inp(path, coords, cells, element_type: str, clamp, *, E: float, nu: float, rho: float,
              step: str = "frequency", modes: int = 10, t_end: float | None = None, dt0: float | None = None,
              nodal_forces=None, amplitude=None, sensor=None, print_every: int = 1000000,
              max_increments: int = 100000000, title: str = "warpcrack benchmark") -> str:
    """Write an ABAQUS-style CalculiX input file; returns its text.

    Args:
        path: File to write (``<job>.inp``); None: only return the text.
        coords: Node coordinates [m], shape (n, 3); node k (0-based) is written as node k + 1.
        cells: Connectivity (0-based, VTK/ABAQUS order), shape (m, 8) or (m, 4).
        element_type: CalculiX element type (``C3D8R``, ``C3D8``, ``C3D8I``, ``C3D4``).
        clamp: 0-based ids of the clamped nodes (all three displacement dofs fixed).
        E, nu, rho: Young's modulus [Pa], Poisson's ratio, density [kg/m³].
        step: ``"frequency"`` (``*FREQUENCY`` with ``modes`` modes, mode shapes to the .frd) or ``"explicit"``
            (``*DYNAMIC, EXPLICIT`` to ``t_end``).
        modes: Number of eigenpairs of the frequency step.
        t_end: Length of the explicit step [s].
        dt0: Initial increment on the ``*DYNAMIC`` data line [s] (default ``t_end``; ccx uses its own estimate).
        nodal_forces: ``(node_ids, forces)``: 0-based ids, shape (k,), and forces [N], shape (k, 3), scaled by the
            amplitude (explicit step only).
        amplitude: ``(t, a)`` pairs of the load amplitude (tabular, linear in between; held after the last).
        sensor: 0-based ids of the nodes whose U is printed to the .dat file every ``print_every`` increments.
        max_increments: ``*STEP, INC=`` (ccx stops at 100 increments by default).
        title: ``*HEADING`` text.
    """
    coords = np.asarray(coords, dtype=float)
    cells = np.asarray(cells, dtype=np.int64)
    if step not in ("frequency", "explicit"):
        raise ValueError(f"write_inp: step = {step!r}; use 'frequency' or 'explicit'.")
    if step == "explicit" and not (t_end and t_end > 0):
        raise ValueError("write_inp: an explicit step needs t_end > 0 [s].")
    lines = ["*HEADING", title, "*NODE, NSET=NALL"]
    lines += [f"{k + 1}, {x:.15g}, {y:.15g}, {z:.15g}" for k, (x, y, z) in enumerate(coords)]
    lines.append(f"*ELEMENT, TYPE={element_type}, ELSET=EALL")
    lines += [", ".join(map(str, [k + 1, *(c + 1)])) for k, c in enumerate(cells)]
    lines += ["*NSET, NSET=CLAMP", *_id_lines(np.asarray(clamp) + 1)]
    if sensor is not None:
        lines += ["*NSET, NSET=SENSOR", *_id_lines(np.atleast_1d(sensor) + 1)]
    lines += ["*MATERIAL, NAME=STEEL", "*ELASTIC", f"{E:.15g}, {nu:.15g}", "*DENSITY", f"{rho:.15g}",
              "*SOLID SECTION, ELSET=EALL, MATERIAL=STEEL", "*BOUNDARY", "CLAMP, 1, 3"]
    if step == "frequency":
        lines += ["*STEP", "*FREQUENCY", str(int(modes)), "*NODE FILE", "U", "*END STEP"]
    else:
        if amplitude is not None:
            lines.append("*AMPLITUDE, NAME=PULSE")
            lines += [f"{t:.15g}, {a:.15g}" for t, a in amplitude]
        lines += [f"*STEP, INC={int(max_increments)}", "*DYNAMIC, EXPLICIT", f"{dt0 or t_end:.15g}, {t_end:.15g}"]
        if nodal_forces is not None:
            ids, forces = nodal_forces
            lines.append("*CLOAD" + (", AMPLITUDE=PULSE" if amplitude is not None else ""))
            for i, f in zip(np.asarray(ids), np.asarray(forces, dtype=float).reshape(-1, 3)):
                lines += [f"{int(i) + 1}, {c + 1}, {f[c]:.15g}" for c in range(3) if f[c] != 0.0]
        if sensor is not None:
            lines += [f"*NODE PRINT, NSET=SENSOR, FREQUENCY={int(print_every)}", "U"]
        lines.append("*END STEP")
    text = "\n".join(lines) + "\n"
    if path is not None:
        with open(path, "w") as fh:
            fh.write(text)
    return text


_FLOAT = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eEdD][-+]?\d+)?"


def parse_eigenvalues(dat_text: str) -> np.ndarray:
    """The eigenvalue table of a ccx ``.dat`` file: rows (mode, eigenvalue [rad²/s²], ω [rad/s], f [Hz]).

    Reads the block under ``E I G E N V A L U E   O U T P U T`` (the last one, if the file has several) up to the
    next blank line after its rows; the imaginary part column is ignored.
    """
    starts = [m.end() for m in re.finditer(r"E I G E N V A L U E\s+O U T P U T", dat_text)]
    if not starts:
        raise ValueError("parse_eigenvalues: no 'E I G E N V A L U E   O U T P U T' block in the .dat text "
                         "(did the *FREQUENCY step run? see the ccx stdout).")
    rows = []
    row = re.compile(rf"^\s*(\d+)\s+({_FLOAT})\s+({_FLOAT})\s+({_FLOAT})(?:\s+{_FLOAT})?\s*$")
    for line in dat_text[starts[-1]:].splitlines():
        m = row.match(line)
        if m:
            rows.append([float(g.replace("D", "E").replace("d", "e")) for g in m.groups()])
        elif rows and (not line.strip() or "P A R T I C I P" in line):
            break
    if not rows:
        raise ValueError("parse_eigenvalues: the eigenvalue block has no rows.")
    return np.array(rows)


def parse_frd_modes(frd_text: str, node_count: int) -> list[np.ndarray]:
    """Displacement blocks (``-4  DISP``) of a ccx ``.frd`` file, in file order (one per mode of a frequency step).

    Returns:
        One array of shape (node_count, 3) per block; nodes absent from a block stay zero. Node lines are the
        fixed-width ``-1`` records: I10 node id (1-based), then three E12.5 values.
    """
    blocks = []
    current = None
    for line in frd_text.splitlines():
        if line.startswith(" -4") and line[3:].split()[:1] == ["DISP"]:
            current = np.zeros((node_count, 3))
            continue
        if current is None:
            continue
        if line.startswith(" -1"):
            node = int(line[3:13])
            if 1 <= node <= node_count:
                current[node - 1] = [float(line[13 + 12 * c:25 + 12 * c]) for c in range(3)]
        elif line.startswith(" -3"):
            blocks.append(current)
            current = None
    return blocks


def bending_share(shape: np.ndarray, axis: int = 2) -> float:
    """Σ u_axis² / Σ |u|² over the nodes of one mode shape (shape (n, 3))."""
    total = float((shape**2).sum())
    return float((shape[:, axis] ** 2).sum()) / total if total > 0 else 0.0


def parse_explicit_increment(stdout: str) -> dict:
    """ccx's explicit time increment from its stdout: the Courant estimate and the increment it selected [s]."""
    out = {}
    m = re.search(rf"COURANT initial stable time increment:\s*({_FLOAT})", stdout)
    if m:
        out["stable_estimate_s"] = float(m.group(1))
    m = re.search(rf"SELECTED time increment:\s*({_FLOAT})", stdout)
    if m:
        out["selected_s"] = float(m.group(1))
    return out


def parse_node_print(dat_text: str) -> tuple[np.ndarray, np.ndarray]:
    """``*NODE PRINT`` displacement blocks of a ``.dat`` file: times [s], shape (k,), and U of the first node
    of each block [m], shape (k, 3)."""
    times, values = [], []
    lines = dat_text.splitlines()
    head = re.compile(rf"displacements \(vx,vy,vz\) for set \S+ and time\s+({_FLOAT})")
    row = re.compile(rf"^\s*\d+\s+({_FLOAT})\s+({_FLOAT})\s+({_FLOAT})\s*$")
    for k, line in enumerate(lines):
        m = head.search(line)
        if not m:
            continue
        for nxt in lines[k + 1:k + 4]:
            r = row.match(nxt)
            if r:
                times.append(float(m.group(1)))
                values.append([float(g) for g in r.groups()])
                break
    return np.array(times), np.array(values).reshape(-1, 3)


@dataclasses.dataclass
class CcxRun:
    """One ccx job: wall and CPU (user + system) time [s], return code, stdout and the text of its .dat (and .frd,
    when asked)."""

    wall_s: float
    returncode: int
    stdout: str
    dat: str
    frd: str = ""
    timed_out: bool = False
    cpu_s: float = float("nan")

    @property
    def error(self) -> str | None:
        """ccx's first ``*ERROR`` line, a timeout or a non-zero exit; None for a clean run."""
        if self.timed_out:
            return "ccx timed out"
        m = re.search(r"\*ERROR[^\n]*", self.stdout)
        if m:
            return m.group(0).strip()
        if self.returncode != 0:
            return f"ccx exited with code {self.returncode}"
        if "Job finished" not in self.stdout:
            return "ccx did not report 'Job finished'"
        return None


def run_ccx(workdir: str, job: str, inp_text: str, timeout: float = 600.0, read_frd: bool = False) -> CcxRun:
    """Write ``<workdir>/<job>.inp``, run ``ccx -i <job>`` on one thread there and return its wall time and output.

    The times are the whole process (input read, assembly, solve, output); the CPU time is the child's user +
    system time (``RUSAGE_CHILDREN`` before and after), which a busy machine does not inflate.
    """
    exe = ccx_path()
    if exe is None:
        raise FileNotFoundError("ccx is not on PATH (Debian/Ubuntu: apt-get install calculix-ccx).")
    with open(os.path.join(workdir, job + ".inp"), "w") as fh:
        fh.write(inp_text)
    for ext in (".dat", ".frd", ".sta", ".cvg"):
        path = os.path.join(workdir, job + ext)
        if os.path.exists(path):
            os.remove(path)
    usage0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    try:
        proc = subprocess.run([exe, "-i", job], cwd=workdir, env=single_thread_env(), capture_output=True,
                              text=True, timeout=timeout)
        wall = time.perf_counter() - t0
        stdout, rc, timed_out = proc.stdout + proc.stderr, proc.returncode, False
    except subprocess.TimeoutExpired as exc:
        wall = time.perf_counter() - t0
        stdout = (exc.stdout or b"").decode(errors="replace") if isinstance(exc.stdout, bytes) else (exc.stdout or "")
        rc, timed_out = -1, True
    usage1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (usage1.ru_utime - usage0.ru_utime) + (usage1.ru_stime - usage0.ru_stime)

    def read(ext):
        path = os.path.join(workdir, job + ext)
        if not os.path.exists(path):
            return ""
        with open(path, errors="replace") as fh:
            return fh.read()

    return CcxRun(wall, rc, stdout, read(".dat"), read(".frd") if read_frd else "", timed_out, cpu)


def main():
    """A quick look: the first bending frequencies of the 60×4×2 C3D8I cantilever from ccx."""
    import sys
    import tempfile

    sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "examples"))
    import cantilever

    if ccx_path() is None:
        print("ccx not on PATH: nothing to show (apt-get install calculix-ccx).")
        return
    model, mesh = cantilever.build_model("hex8i", (60, 4, 2), "cpu")
    with tempfile.TemporaryDirectory() as work:
        text = write_inp(None, model.coords, model.blocks[0].connectivity, "C3D8I", mesh.node_sets["clamp"],
                         E=cantilever.STEEL.E, nu=cantilever.STEEL.nu, rho=cantilever.STEEL.rho, modes=8)
        run = run_ccx(work, "freq", text, read_frd=True)
        eig = parse_eigenvalues(run.dat)
        shapes = parse_frd_modes(run.frd, model.node_count)
        for (mode, _, _, f), s in zip(eig, shapes):
            print(f"mode {int(mode):2d} {f:10.3f} Hz  z share {bending_share(s):.3f}")
        print(f"ccx wall {run.wall_s:.2f} s, CPU {run.cpu_s:.2f} s")


if __name__ == "__main__":
    main()
