"""VERIFICATION rungs 6 and 7 on the steel cantilever of examples/cantilever.py (conftest.beam_builder's default
beam: L = 0.3 m, b = 0.02 m, h = 0.01 m, steel, clamped at x = 0)."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest

import warpcrack as wc
from warpcrack.modal import bending_modes, modal_analysis
from conftest import STEEL, beam_builder, euler_bernoulli_cantilever

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
L, B, H = 0.3, 0.02, 0.01  # beam_builder's default size
EB_TOL = 0.01  # rung 6: slender beams within 1 % for the first two bending modes


def euler_bernoulli_hz(mode):
    return euler_bernoulli_cantilever(L, B, H, STEEL["E"], STEEL["rho"], mode)


def cantilever_model(kind, n, device):
    return beam_builder(kind, n)[0].finalize(device)


def test_slender_cantilever_matches_euler_bernoulli(device):
    """Rung 6: L/h = 30, hex8i (bending-accurate with few elements): f1, f2 of vertical bending within 1 %."""
    vert = bending_modes(modal_analysis(cantilever_model("hex8i", (60, 1, 2), device), modes=8))
    for mode in (0, 1):
        assert vert[mode] == pytest.approx(euler_bernoulli_hz(mode), rel=EB_TOL)


@pytest.mark.parametrize("kind", ["hex8r", "hex8", "hex8_bbar", "tet4"])
def test_low_order_elements_approach_euler_bernoulli(kind, device):
    """Shear-locking (hex8, hex8_bbar, tet4) and hourglass-stiffened (hex8r) elements are too stiff on coarse
    meshes and approach Euler–Bernoulli from above as the mesh is refined."""
    meshes = {"tet4": [(30, 2, 2), (60, 4, 4)]}.get(kind, [(30, 1, 2), (120, 2, 8)])
    errors = []
    for n in meshes:
        f1 = bending_modes(modal_analysis(cantilever_model(kind, n, device), modes=6))[0]
        errors.append(f1 / euler_bernoulli_hz(0) - 1.0)
    assert errors[0] > errors[1] > -EB_TOL


def test_hex8i_coarse_mesh_within_half_percent_of_converged(device):
    """hex8i with one or two elements through the thickness is within 0.5 % of its own refined value."""
    f1 = []
    for n in [(15, 1, 1), (30, 1, 2), (120, 4, 8)]:
        f1.append(bending_modes(modal_analysis(cantilever_model("hex8i", n, device), modes=4))[0])
    for f in f1[:-1]:
        assert f == pytest.approx(f1[-1], rel=5e-3)


def test_transient_peaks_match_modal_within_a_bin(tmp_path, device):
    """Rung 7: FFT peaks of the tip response equal the eigsh frequencies of the same mesh within one bin; the
    example writes its PNG and JSON."""
    out = tmp_path / "run"
    js = tmp_path / "c.json"
    proc = subprocess.run([sys.executable, os.path.join(ROOT, "examples", "cantilever.py"), "--quick", "--out",
                           str(out), "--json", str(js), "--device", device], capture_output=True, text=True,
                          timeout=600, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr[-2000:]
    res = json.loads(js.read_text())
    for key in ("element", "mesh", "f1_euler_bernoulli_hz", "f1_modal_hz", "f2_modal_hz", "f1_transient_hz",
                "dt_s", "steps", "wall_s"):
        assert key in res
    assert abs(res["f1_transient_hz"] - res["f1_modal_hz"]) < res["fft_bin_hz"]
    assert abs(res["f2_transient_hz"] - res["f2_modal_hz"]) < res["fft_bin_hz"]
    png = out / "spectrum.png"
    assert png.stat().st_size > 10_000
    from PIL import Image

    img = np.asarray(Image.open(png).convert("L"))
    assert img.std() > 5.0  # not blank or single-coloured


@pytest.mark.parametrize("kind", ["hex8r", "hex8", "hex8_bbar", "hex8i", "tet4"])
def test_explicit_mode_frequency_equals_modal(kind, device):
    """Rung 7, tight: started in its first bending mode, the explicit run oscillates at the modal frequency
    corrected for central differences, (2/Δt) asin(ωΔt/2), to 1e-4 — float32 kernels bias no element type."""
    builder, _ = beam_builder(kind, n=(30, 2, 2))
    modal = modal_analysis(builder.finalize(device), modes=4)
    share = (modal.shapes[..., 2] ** 2).sum(axis=1) / (modal.shapes**2).sum(axis=(1, 2))
    k = int(np.argmax(share))
    builder.set_initial_velocity(modal.shapes[k] * 0.01 / np.abs(modal.shapes[k]).max())
    result = wc.Simulation(builder.finalize(device), outputs=wc.Outputs(history_sets=["tip"])).run(
        t_end=4.0 / modal.frequencies_hz[k])
    t, uz = result.history["tip"]["t"], result.history["tip"]["u"][:, 2]
    crossings = t[1:][np.diff(np.sign(uz)) != 0]
    f_explicit = 0.5 / np.mean(np.diff(crossings))
    omega = 2 * np.pi * modal.frequencies_hz[k]
    f_theory = (2 / result.dt) * np.arcsin(omega * result.dt / 2) / (2 * np.pi)
    assert f_explicit == pytest.approx(f_theory, rel=1e-4)


def test_bending_modes_leave_torsion_out(device):
    """The vertical-bending picker keeps the bending sequence (ratios 1 : 6.27 : 17.5 : 34.4 up to 3-D effects)
    and drops the first torsion mode, whose z motion is odd across the width."""
    modal = modal_analysis(cantilever_model("hex8i", (60, 4, 2), device), modes=12)
    vert = bending_modes(modal)
    ratios = vert[:4] / vert[0]
    np.testing.assert_allclose(ratios, [1.0, 6.267, 17.547, 34.386], rtol=0.03)
    assert len(vert) < len(modal.frequencies_hz[(modal.shapes[..., 2] ** 2).sum(1) /
                                               (modal.shapes ** 2).sum((1, 2)) > 0.6])
