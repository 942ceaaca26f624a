"""VERIFICATION rung 19: the same scene on CPU and on CUDA gives the same histories to float32 tolerance.

Skipped on machines without a CUDA device (the project's tests never need a GPU)."""

import os

import numpy as np
import pytest
import warp as wp

import warpcrack as wc
from warpcrack.scene import build_scene, load_scene

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
HEADLINE = os.path.join(ROOT, "examples", "scenes", "sandwich_delamination.toml")
FLOAT32_TOL = 1e-4  # relative to the history's peak: float32 sums in another order over ~1e4 steps

requires_cuda = pytest.mark.skipif(not wp.is_cuda_available(), reason="no CUDA device on this machine")


def run_on(device, contact):
    scene = load_scene(HEADLINE).quick()
    scene.data["time"]["end"] = 2e-3
    built = build_scene(scene, device=device, contact=contact)
    sim = wc.Simulation(built.model, outputs=wc.Outputs(history_sets=["sensor_tip", "load_point"], history_interval=1e-5,
                                                    energy_interval=1e-4))
    return sim.run(t_end=2e-3)


@requires_cuda
@pytest.mark.parametrize("contact", ["off", "kinematic"])
def test_cpu_and_cuda_histories_agree(contact):
    cpu, gpu = run_on("cpu", contact), run_on("cuda:0", contact)
    for s in ("sensor_tip", "load_point"):
        for q in ("u", "v", "a"):
            a, b = cpu.history[s][q], gpu.history[s][q]
            assert a.shape == b.shape
            assert np.abs(a - b).max() <= FLOAT32_TOL * np.abs(a).max(), (s, q)
    assert abs(cpu.energy_balance_error - gpu.energy_balance_error) < 1e-3


@requires_cuda
def test_cuda_graphs_and_one_launch_contact_agree_with_stepping():
    """On cuda:0: the plain steps replayed from CUDA graphs, and the one-launch contact increment (captured too),
    give the launch-per-phase, step-by-step run to float32 tolerance."""
    runs = []
    for fused, graphs in ((False, False), (True, True)):
        scene = load_scene(HEADLINE).quick()
        scene.data["time"]["end"] = 1e-3
        built = build_scene(scene, device="cuda:0", contact="kinematic")
        sim = wc.Simulation(built.model, outputs=wc.Outputs(history_sets=["sensor_tip"], history_interval=1e-5,
                                                        energy_interval=1e-4),
                            graphs=graphs)
        sim.solver.contact.fused = fused
        runs.append(sim.run(t_end=1e-3))
        assert bool(sim.solver._graphs) == graphs
    a, b = runs[0].history["sensor_tip"]["u"], runs[1].history["sensor_tip"]["u"]
    assert np.abs(a - b).max() <= FLOAT32_TOL * np.abs(a).max()
