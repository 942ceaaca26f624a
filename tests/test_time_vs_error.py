"""Smoke test of benchmarks/time_vs_error.py (it runs and writes the records, summary and plot it promises) and unit
tests of its CalculiX peer (benchmarks/calculix.py): the .inp writer and the .dat/.frd/stdout parsers, on canned
excerpts copied from real ccx 2.20 runs. Nothing about speed is asserted."""

import importlib.util
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "benchmarks" / "time_vs_error.py"
RECORD_KEYS = ("solver", "element", "mesh", "f1_hz", "f1_error", "f2_hz", "f2_error", "f1_error_vs_euler_bernoulli",
               "wall_s", "wall_per_ms_s", "cpu_s", "cpu_per_ms_s", "elements", "dt_s", "modal_wall_s")
FINITE_KEYS = ("f1_hz", "f1_error", "f2_hz", "f2_error", "f1_error_vs_euler_bernoulli", "wall_s", "wall_per_ms_s",
               "cpu_s", "cpu_per_ms_s", "dt_s", "modal_wall_s", "modal_cpu_s")
QUICK_ELEMENTS = {"hex8r", "hex8i"}
EB_F1_HZ = 92.835  # Euler–Bernoulli f1 of the cantilever (VERIFICATION rung 6), to the digits the brief quotes
EB_RTOL = 1e-4
PNG_STD_MIN = 5.0  # grayscale standard deviation of a plot that is not blank


def _load(name):
    """A benchmarks/ module, imported once (registered in sys.modules, as dataclasses need)."""
    key = f"{name}_benchmark_module"
    if key not in sys.modules:
        spec = importlib.util.spec_from_file_location(key, ROOT / "benchmarks" / f"{name}.py")
        module = importlib.util.module_from_spec(spec)
        sys.modules[key] = module
        spec.loader.exec_module(module)
    return sys.modules[key]


def test_quick_run_writes_json_and_png(tmp_path):
    js, png = tmp_path / "tve.json", tmp_path / "tve.png"
    proc = subprocess.run([sys.executable, str(SCRIPT), "--quick", "--no-calculix", "--json", str(js), "--png",
                           str(png)], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-4000:]
    data = json.loads(js.read_text())
    records = data["records"]
    assert {r["element"] for r in records} == QUICK_ELEMENTS
    assert all(r["solver"] == "warpcrack" for r in records)  # --no-calculix
    for rec in records:
        missing = [k for k in RECORD_KEYS if k not in rec]
        assert not missing, f"record {rec.get('element')} {rec.get('mesh')} lacks {missing}"
        for key in FINITE_KEYS:
            value = rec[key]
            assert isinstance(value, (int, float)) and math.isfinite(value), (rec["element"], rec["mesh"], key, value)
        assert rec["wall_s"] > 0 and rec["wall_per_ms_s"] > 0 and rec["dt_s"] > 0
        for clock in ("wall", "cpu"):
            assert rec[f"{clock}_s"] == pytest.approx(rec[f"{clock}_per_ms_s"] * 1e3 * rec["T_resolve_s"], rel=1e-9)
    for element in QUICK_ELEMENTS:
        assert sum(r["element"] == element for r in records) == 2
    summary = data["summary"]
    for key in ("time_to_1pct_s", "ratio_calculix_over_warpcrack", "recommendation", "reference",
                "euler_bernoulli_hz", "T_resolve_s", "clock", "time_to_1pct_wall_s", "time_to_1pct_cpu_s"):
        assert key in summary, key
    assert set(summary["recommendation"]) == {"5%", "1%", "0.2%"}
    assert all(isinstance(v, str) and v for v in summary["recommendation"].values())
    assert summary["time_to_1pct_s"]["warpcrack"] > 0
    assert "calculix" not in summary["time_to_1pct_s"] and summary["ratio_calculix_over_warpcrack"] is None
    assert summary["euler_bernoulli_hz"][0] == pytest.approx(EB_F1_HZ, rel=EB_RTOL)
    assert summary["T_resolve_s"] == pytest.approx(1.0 / (0.01 * summary["reference"]["f1_hz"]))
    from PIL import Image

    img = np.asarray(Image.open(png).convert("L"))
    assert img.std() > PNG_STD_MIN
    assert "skipped" in proc.stdout and "pick for" in proc.stdout


# --- CalculiX peer -------------------------------------------------------------------------------------------------
# Two hexahedra in a row (VTK/ABAQUS node order), clamped at x = 0.
POINTS = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0, 0, 1], [1, 0, 1], [1, 1, 1], [0, 1, 1],
                   [2, 0, 0], [2, 1, 0], [2, 0, 1], [2, 1, 1]], dtype=float)
CELLS = np.array([[0, 1, 2, 3, 4, 5, 6, 7], [1, 8, 9, 2, 5, 10, 11, 6]])
CLAMP = [0, 3, 4, 7]


def test_inp_writer_frequency_and_explicit(tmp_path):
    cx = _load("calculix")
    path = tmp_path / "job.inp"
    text = cx.write_inp(path, POINTS, CELLS, "C3D8I", CLAMP, E=210e9, nu=0.3, rho=7850.0, modes=8)
    assert path.read_text() == text
    lines = text.splitlines()
    assert lines[lines.index("*NODE, NSET=NALL") + 1] == "1, 0, 0, 0"
    k = lines.index("*ELEMENT, TYPE=C3D8I, ELSET=EALL")
    assert lines[k + 2] == "2, 2, 9, 10, 3, 6, 11, 12, 7"  # 1-based ids, node order kept
    assert lines[lines.index("*NSET, NSET=CLAMP") + 1] == "1, 4, 5, 8"
    assert lines[lines.index("*ELASTIC") + 1] == "210000000000, 0.3"
    assert lines[lines.index("*DENSITY") + 1] == "7850"
    assert "*SOLID SECTION, ELSET=EALL, MATERIAL=STEEL" in lines
    assert lines[lines.index("*BOUNDARY") + 1] == "CLAMP, 1, 3"
    assert lines[lines.index("*FREQUENCY") + 1] == "8"
    assert "*NODE FILE" in lines and lines[-1] == "*END STEP"

    many = cx.write_inp(None, POINTS, CELLS, "C3D8", range(20), E=1.0, nu=0.0, rho=1.0).splitlines()
    k = many.index("*NSET, NSET=CLAMP")
    assert [len(s.split(",")) for s in many[k + 1:k + 3]] == [16, 4]  # ABAQUS: at most 16 ids a line

    text = cx.write_inp(None, POINTS, CELLS, "C3D8R", CLAMP, E=210e9, nu=0.3, rho=7850.0, step="explicit",
                        t_end=2e-4, dt0=1e-7, nodal_forces=([8, 9], [[0, 0, -50.0], [0, 0, -50.0]]),
                        amplitude=[(0.0, 0.0), (5e-5, 1.0), (1e-4, 0.0)], sensor=[10], print_every=25)
    lines = text.splitlines()
    assert "DIRECT" not in text  # *DYNAMIC, EXPLICIT, DIRECT hangs ccx 2.20
    k = lines.index("*DYNAMIC, EXPLICIT")
    assert lines[k - 1].startswith("*STEP, INC=") and lines[k + 1] == "1e-07, 0.0002"
    assert lines[lines.index("*AMPLITUDE, NAME=PULSE") + 2] == "5e-05, 1"
    c = lines.index("*CLOAD, AMPLITUDE=PULSE")
    assert lines[c + 1:c + 3] == ["9, 3, -50", "10, 3, -50"]
    assert "*NODE PRINT, NSET=SENSOR, FREQUENCY=25" in lines
    assert lines[lines.index("*NSET, NSET=SENSOR") + 1] == "11"


def test_inp_writer_reads_back_with_meshio(tmp_path):
    meshio = pytest.importorskip("meshio")
    cx = _load("calculix")
    path = tmp_path / "job.inp"
    cx.write_inp(path, POINTS, CELLS, "C3D8", CLAMP, E=1e9, nu=0.3, rho=1e3)
    m = meshio.read(path, file_format="abaqus")
    np.testing.assert_allclose(m.points, POINTS)
    assert np.array_equal(m.cells[0].data, CELLS)
    assert sorted(m.point_sets["CLAMP"]) == CLAMP


# from a ccx 2.20 *FREQUENCY run of the 60×4×2 C3D8I cantilever (.dat)
DAT_EIGEN = """
     E I G E N V A L U E   O U T P U T

 MODE NO    EIGENVALUE                       FREQUENCY   
                                     REAL PART            IMAGINARY PART
                           (RAD/TIME)      (CYCLES/TIME     (RAD/TIME)

      1   0.3424503E+06   0.5851925E+03   0.9313629E+02   0.0000000E+00
      2   0.1360172E+07   0.1166264E+04   0.1856167E+03   0.0000000E+00
      3   0.1333442E+08   0.3651633E+04   0.5811754E+03   0.0000000E+00
      4   0.5139991E+08   0.7169373E+04   0.1141041E+04   0.0000000E+00

     P A R T I C I P A T I O N   F A C T O R S

MODE NO.   X-COMPONENT     Y-COMPONENT     Z-COMPONENT     X-ROTATION      Y-ROTATION      Z-ROTATION

      1   0.1729411E-13   0.1808514E-10   0.1610522E+01   0.1610522E-01  -0.3512776E+00   0.3932263E-11
      2   0.7360771E-14  -0.1610904E+01   0.1754795E-10   0.8054518E-02  -0.3895275E-11  -0.3514730E+00
"""

# from a ccx 2.20 *FREQUENCY run of a 3×1×1 C3D8I cantilever (.frd, *NODE FILE U), nodes 1–8 of modes 1 and 2
FRD_MODES = """    1PMODE                         1                                  
  100CL  101 97.00429332          16                     2    1MODAL      1
 -4  DISP        4    1
 -5  D1          1    2    1    0
 -5  D2          1    2    2    0
 -5  D3          1    2    3    0
 -5  ALL         1    2    0    0    1ALL
 -1         1 0.00000E+00 0.00000E+00 0.00000E+00
 -1         2-7.09868E-02-1.10922E-04-2.95586E+00
 -1         3 0.00000E+00 0.00000E+00 0.00000E+00
 -1         4-7.09868E-02 1.10922E-04-2.95586E+00
 -1         5 0.00000E+00 0.00000E+00 0.00000E+00
 -1         6 7.09868E-02 1.10922E-04-2.95586E+00
 -1         7 7.09868E-02-1.10922E-04-2.95586E+00
 -1         8 0.00000E+00 0.00000E+00 0.00000E+00
 -3
    1PMODE                         2                                  
  100CL  102 192.5828342          16                     2    2MODAL      1
 -4  DISP        4    1
 -5  D1          1    2    1    0
 -5  D2          1    2    2    0
 -5  D3          1    2    3    0
 -5  ALL         1    2    0    0    1ALL
 -1         1 0.00000E+00 0.00000E+00 0.00000E+00
 -1         2-1.40918E-01-2.95041E+00-5.81559E-05
 -1         3 0.00000E+00 0.00000E+00 0.00000E+00
 -1         4 1.40918E-01-2.95041E+00 5.81559E-05
 -1         5 0.00000E+00 0.00000E+00 0.00000E+00
 -1         6-1.40918E-01-2.95041E+00 5.81559E-05
 -1         7 1.40918E-01-2.95041E+00-5.81559E-05
 -1         8 0.00000E+00 0.00000E+00 0.00000E+00
 -3
"""

# from a ccx 2.20 *DYNAMIC, EXPLICIT run (stdout and .dat with *NODE PRINT U of one node)
STDOUT_EXPLICIT = """ Calculating Material Wave Speeds...

 Wave Speed for mat.            1   6000.9798318020739     

 Explicit time integration: Volumetric COURANT initial stable time increment:6.389690e-07

 SELECTED time increment:6.389690e-07
"""
DAT_NODE_PRINT = """
 displacements (vx,vy,vz) for set SENSOR and time  0.1916907E-05

        98  3.279921E-11  1.927440E-26 -4.597390E-10

 displacements (vx,vy,vz) for set SENSOR and time  0.3833814E-05

        98  7.878749E-10  4.737027E-25 -3.357174E-09
"""


def test_dat_eigenvalue_parser():
    cx = _load("calculix")
    eig = cx.parse_eigenvalues(DAT_EIGEN)
    assert eig.shape == (4, 4)
    np.testing.assert_array_equal(eig[:, 0], [1, 2, 3, 4])
    np.testing.assert_allclose(eig[:, 3], [93.13629, 185.6167, 581.1754, 1141.041])
    np.testing.assert_allclose(eig[:, 2], np.sqrt(eig[:, 1]), rtol=1e-6)  # ω = √λ
    np.testing.assert_allclose(eig[:, 3], eig[:, 2] / (2 * np.pi), rtol=1e-6)
    with pytest.raises(ValueError, match="E I G E N V A L U E"):
        cx.parse_eigenvalues("no table here")


def test_frd_mode_parser_tells_vertical_from_lateral_bending():
    cx = _load("calculix")
    modes = cx.parse_frd_modes(FRD_MODES, node_count=8)
    assert len(modes) == 2
    np.testing.assert_allclose(modes[0][1], [-7.09868e-02, -1.10922e-04, -2.95586e+00])  # fields run together
    np.testing.assert_allclose(modes[1][6], [1.40918e-01, -2.95041e+00, -5.81559e-05])
    assert cx.bending_share(modes[0]) > 0.99  # mode 1: vertical (z) bending
    assert cx.bending_share(modes[1]) < 0.01  # mode 2: lateral (y) bending


def test_explicit_increment_and_node_print_parsers():
    cx = _load("calculix")
    inc = cx.parse_explicit_increment(STDOUT_EXPLICIT)
    assert inc == {"stable_estimate_s": pytest.approx(6.38969e-07), "selected_s": pytest.approx(6.38969e-07)}
    t, u = cx.parse_node_print(DAT_NODE_PRINT)
    np.testing.assert_allclose(t, [1.916907e-06, 3.833814e-06])
    np.testing.assert_allclose(u[:, 2], [-4.597390e-10, -3.357174e-09])


@pytest.mark.skipif(_load("calculix").ccx_path() is None, reason="ccx (CalculiX) not on PATH")
def test_ccx_frequency_round_trip(tmp_path):
    """With ccx installed: a 3×1×1-element clamped bar, *FREQUENCY, parsed back: modes ascending, the .frd has one
    displacement block per mode, and one of the two lowest modes is vertical bending."""
    cx = _load("calculix")
    pts = np.array([[x, y, z] for x in (0.0, 0.1, 0.2, 0.3) for y in (0.0, 0.02) for z in (0.0, 0.01)])
    idx = {tuple(np.round(p, 6)): k for k, p in enumerate(pts)}

    def node(x, y, z):
        return idx[(round(x, 6), y, z)]

    cells = [[node(x0, 0, 0), node(x1, 0, 0), node(x1, .02, 0), node(x0, .02, 0), node(x0, 0, .01), node(x1, 0, .01),
              node(x1, .02, .01), node(x0, .02, .01)] for x0, x1 in ((0.0, 0.1), (0.1, 0.2), (0.2, 0.3))]
    clamp = [k for k, p in enumerate(pts) if p[0] == 0.0]
    text = cx.write_inp(None, pts, cells, "C3D8I", clamp, E=210e9, nu=0.3, rho=7850.0, modes=4)
    run = cx.run_ccx(str(tmp_path), "tiny", text, timeout=120, read_frd=True)
    assert run.error is None, run.stdout[-2000:]
    eig = cx.parse_eigenvalues(run.dat)
    assert eig.shape[0] == 4 and np.all(np.diff(eig[:, 3]) > 0)
    shapes = cx.parse_frd_modes(run.frd, len(pts))
    assert len(shapes) == 4
    assert max(cx.bending_share(s) for s in shapes[:2]) > 0.9
