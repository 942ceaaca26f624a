"""Reliability: checkpoint/restart, runtime guards, the Δt sweep (quick subset of benchmarks/stress.py)."""

import os
import shutil
import subprocess
import sys

import numpy as np
import pytest

import warpcrack as wc
from warpcrack.scene import build_scene, load_scene
from conftest import beam_builder

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
HEADLINE = os.path.join(ROOT, "examples", "scenes", "sandwich_delamination.toml")


def headline_sim(out, device, restart=False, sliding="finite"):
    scene = load_scene(HEADLINE).quick()
    scene.data.setdefault("contact", {})["sliding"] = sliding
    built = build_scene(scene, device=device)
    return wc.Simulation(built.model,
                         outputs=wc.Outputs(dir=str(out), history_sets=["sensor_tip", "load_point"], history_interval=2e-5,
                                            field_interval=5e-4, energy_interval=1e-4, checkpoint_interval=1e-3),
                         restart=restart)


@pytest.mark.parametrize("sliding", ["finite", "small"])
def test_split_run_equals_straight_run(tmp_path, sliding):
    """A run stopped after a checkpoint and restarted gives the same histories, energies, contact history and
    field frames as a straight run: no gaps, no duplicates (CPU: bit for bit). With small sliding the pairs of
    the first increment travel in the checkpoint. CPU only: bit for bit needs the CPU's serial sums (on a GPU the
    atomic sums round in another order each run)."""
    straight, split = tmp_path / "straight", tmp_path / "split"
    headline_sim(straight, "cpu", sliding=sliding).run(t_end=2.5e-3)
    first = headline_sim(split, "cpu", sliding=sliding)
    first.run(t_end=1.2e-3)  # checkpoint at 1 ms, then 0.2 ms more that the restart must not duplicate
    # emulate a crash after the 1 ms checkpoint: keep that checkpoint, as if the run died at 1.2 ms
    ckpt = np.load(split / "checkpoint.npz")
    assert abs(float(__import__("json").loads(str(ckpt["meta"]))["time"]) - 1.2e-3) < 1e-6  # the end-of-run one
    headline_sim(split, "cpu", restart=True, sliding=sliding).run(t_end=2.5e-3)
    for name in ("history.csv", "energy.csv", "contact.csv"):
        a = np.loadtxt(straight / name, delimiter=",", skiprows=2)
        b = np.loadtxt(split / name, delimiter=",", skiprows=2)
        assert a.shape == b.shape, name
        assert np.all(np.diff(b[:, 0]) > 0), name  # no duplicate or out-of-order rows
        np.testing.assert_array_equal(a, b)
    assert sorted(os.listdir(straight / "fields")) == sorted(os.listdir(split / "fields"))


def test_restart_from_an_older_checkpoint_drops_later_rows(tmp_path, device):
    """Rows written after the checkpoint (by a run that then died) are removed, then recomputed once."""
    run = tmp_path / "run"
    sim = headline_sim(run, device)
    sim.run(t_end=1.0e-3)  # end-of-run checkpoint at 1 ms
    shutil.copy(run / "checkpoint.npz", tmp_path / "ckpt_1ms.npz")
    sim.run(t_end=1.6e-3)  # more rows, and a newer checkpoint
    shutil.copy(tmp_path / "ckpt_1ms.npz", run / "checkpoint.npz")  # as if it died before writing it
    headline_sim(run, device, restart=True).run(t_end=2.0e-3)
    h = np.loadtxt(run / "history.csv", delimiter=",", skiprows=2)
    assert np.all(np.diff(h[:, 0]) > 0)
    dt = np.diff(h[:, 0])
    assert dt.max() < 1.5 * np.median(dt)  # no gap


def test_restart_refuses_another_model(tmp_path, device):
    run = tmp_path / "run"
    headline_sim(run, device).run(t_end=2e-4)
    builder, _ = beam_builder("hex8r", n=(4, 1, 1), size=(0.04, 0.01, 0.01))
    other = builder.finalize(device)
    with pytest.raises(ValueError, match="restart: .* is for a model with"):
        wc.Simulation(other, outputs=wc.Outputs(dir=str(run)), restart=True)
    with pytest.raises(FileNotFoundError, match="no checkpoint.npz"):
        wc.Simulation(other, outputs=wc.Outputs(dir=str(tmp_path / "empty")), restart=True)


def test_cli_restart_continues_the_run(tmp_path):
    """The headline scene with its quick run cut to 1 ms (restarting needs a finished run, not a long one)."""
    text = open(HEADLINE).read()
    assert "end = 0.004" in text
    scene = tmp_path / "short.toml"
    scene.write_text(text.replace("end = 0.004", "end = 0.001"))
    out = tmp_path / "run"
    cmd = [sys.executable, "-m", "warpcrack.cli", "run", str(scene), "--quick", "--out", str(out), "--no-progress"]
    assert subprocess.run(cmd, capture_output=True, timeout=600, cwd=ROOT).returncode == 0
    rows = len(open(out / "history.csv").readlines())
    proc = subprocess.run(cmd + ["--restart"], capture_output=True, text=True, timeout=600, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert len(open(out / "history.csv").readlines()) == rows  # already at t_end: nothing added twice
    bad = tmp_path / "other.toml"
    bad.write_text(scene.read_text().replace("force = [0.0, 0.0, -20.0]", "force = [0.0, 0.0, -10.0]"))
    proc = subprocess.run([sys.executable, "-m", "warpcrack.cli", "run", str(bad), "--quick", "--out", str(out),
                           "--restart"], capture_output=True, text=True, timeout=600, cwd=ROOT)
    assert proc.returncode != 0 and "differs from the one" in proc.stderr


@pytest.mark.parametrize("factor", [0.5, 0.9, 1.0])
def test_dt_sweep_stable_up_to_the_estimate(factor, device):
    """Δt sweep, stable side: up to the element-wise estimate the run stays bounded (2e4 steps, random start)."""
    builder, mesh = beam_builder("hex8i", n=(4, 1, 2), size=(0.04, 0.01, 0.01))
    builder.set_initial_velocity(np.random.default_rng(1).normal(size=(mesh.points.shape[0], 3)))
    model = builder.finalize(device)
    r = wc.Simulation(model, dt=factor * model.stable_dt,
                      outputs=wc.Outputs(energy_interval=model.stable_dt * 500)).run(steps=20_000)
    assert r.energy_balance_error < 1e-3


@pytest.mark.parametrize("factor", [1.05, 1.2])
def test_dt_sweep_unstable_caught_quickly(factor, device):
    """Δt sweep, unstable side: above the true critical step the guard stops the run within 100 steps."""
    from warpcrack.modal import critical_time_step

    builder, mesh = beam_builder("hex8i", n=(4, 1, 2), size=(0.04, 0.01, 0.01))
    builder.set_initial_velocity(np.random.default_rng(1).normal(size=(mesh.points.shape[0], 3)))
    model = builder.finalize(device)
    sim = wc.Simulation(model, dt=factor * critical_time_step(model), force_dt=True)
    with pytest.raises(wc.DivergenceError, match="diverged at step"):
        sim.run(steps=10_000)
    assert sim.step_count <= 100
