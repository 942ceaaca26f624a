"""Kinematics of element blocks (PHYSICS §1.15): the option's plumbing and its errors."""

import numpy as np
import pytest

import warpcrack as wc
from warpcrack.elements import ElementError, element_type, supported_kinematics
from warpcrack.mesh import Layer, box_mesh
from warpcrack.scene import SceneError, build_scene, parse_scene

from conftest import STEEL


def _box(shape="hexahedron", n=(2, 2, 2), size=(0.02, 0.02, 0.02)):
    material = wc.Isotropic(**STEEL, name="steel")
    return box_mesh(size[0], size[1], [Layer(size[2], n[2], "body", material)], n[0], n[1], element_shape=shape)


def test_kinematics_defaults_to_small_and_is_stored_on_the_block(device):
    builder = _box().to_builder(element="hex8i")
    model = builder.finalize(device)
    assert [b.kinematics for b in model.blocks] == ["small"]
    assert model.blocks[0].formulation is element_type("hex8i")


def test_an_element_without_the_kinematics_asked_for_is_refused_by_name():
    with pytest.raises(ElementError, match=r"element hex8i .*kinematics = 'finite'.*hex8i supports \['small'"):
        element_type("hex8i", "finite")
    with pytest.raises(ElementError, match=r"unknown kinematics 'large'.*\['small', 'corotational', 'finite'\]"):
        _box().to_builder(element="hex8i", kinematics="large")
    assert supported_kinematics("hex8i")[0] == "small"


def test_scene_kinematics_key_is_checked_and_named():
    text = """
[scene]
name = "k"
[materials.steel]
type = "isotropic"
E = 210e9
nu = 0.3
rho = 7850.0
[geometry]
type = "box"
length = 0.02
width = 0.02
nx = 2
ny = 2
[[geometry.layers]]
name = "body"
thickness = 0.02
elements = 2
material = "steel"
[element]
type = "hex8i"
kinematics = "%s"
[time]
end = 1.0e-6
"""
    with pytest.raises(SceneError, match=r"element.kinematics"):
        parse_scene(text % "large", "k.toml")
    model = build_scene(parse_scene(text % "small", "k.toml")).model
    assert model.blocks[0].kinematics == "small"


def _example(name):
    """The module of examples/<name>.py (examples double as tests)."""
    import importlib.util
    import os

    path = os.path.join(os.path.dirname(__file__), "..", "examples", f"{name}.py")
    spec = importlib.util.spec_from_file_location(f"examples_{name}", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_corotational_force_is_objective_and_balanced(device):
    """Under a rigid rotation of 70° a corotational element has no force (a small one has the full K_e u); under a
    rotated deformation its force is the rotated force of the unrotated one, with zero resultant and zero moment
    about the deformed configuration (PHYSICS §1.15, E13)."""
    from warpcrack.solver import internal_force

    rng = np.random.default_rng(3)
    for element, shape in (("hex8i", "hexahedron"), ("hex8", "hexahedron"), ("hex8_bbar", "hexahedron"),
                           ("tet4", "tetra")):
        mesh = _box(shape)
        small = mesh.to_builder(element=element).finalize(device)
        corot = mesh.to_builder(element=element, kinematics="corotational").finalize(device)
        assert corot.blocks[0].formulation.kinematics == "corotational"
        X, c = mesh.points, mesh.points.mean(axis=0)
        th = np.radians(70.0)
        R = np.array([[np.cos(th), -np.sin(th), 0.0], [np.sin(th), np.cos(th), 0.0], [0.0, 0.0, 1.0]])
        rigid = (X - c) @ R.T + c - X
        f_small = np.abs(internal_force(small, rigid)[0]).max()
        f_rigid = np.abs(internal_force(corot, rigid)[0]).max()
        # float32 u of 1e-2 m rounds to ~1e-9 m: the force of that round-off, against K_e u of the rotation
        assert f_rigid < 1e-6 * f_small, (element, f_rigid, f_small)
        strain = 1e-4 * SIZE_UNIT * rng.standard_normal(X.shape)
        f_ref = internal_force(small, strain)[0]
        x = (X - c + strain) @ R.T + c
        f = internal_force(corot, x - X)[0]
        scale = np.abs(f_ref).max()
        # geometric nonlinearity of a strain ~1e-2 changes the force by ~1e-2 of itself
        assert np.abs(f @ R - f_ref).max() < 3e-2 * scale, element
        assert np.abs(f.sum(axis=0)).max() < FORCE_BALANCE * scale, element
        assert np.abs(np.cross(x - c, f).sum(axis=0)).max() < FORCE_BALANCE * scale * SIZE_UNIT, element


SIZE_UNIT = 0.02  # the test box's side [m]
ENERGY_BALANCE = 2e-3  # of the largest energy: 1.07e-3 on the strip with either kinematics (float32 work of the
# prescribed end over 85k steps), so the corotational strain energy adds no error of its own
FORCE_BALANCE = 1e-6  # resultant and moment of an element force against its largest nodal force (float32 output)


def test_spinning_block_keeps_no_strain_and_its_angular_momentum(device):
    """VERIFICATION rung 24: a free cube spun through 10 revolutions, undamped, stores below 1e-6 of its kinetic
    energy as strain and keeps its angular momentum to 1e-5 with corotational elements (evaluated from the rounded
    float32 u instead of u + u_comp, its strain energy reaches 3.4e-4); with small ones it swells and its strain,
    measured in its own frame, exceeds its kinetic energy within two revolutions."""
    spin = _example("spinning_block")
    corot = spin.run("corotational", revolutions=10, device=device)
    assert corot["revolutions"] >= 10.0 and corot["damping_ratio"] == 0.0
    assert corot["max_strain_over_kinetic"] < 1e-6
    assert corot["max_solver_strain_over_kinetic"] < 1e-6
    assert corot["angular_momentum_drift"] < 1e-5
    assert abs(corot["size_growth"]) < 1e-6
    small = spin.run("small", revolutions=2, device=device)
    assert small["max_strain_over_kinetic"] > 1.0
    assert small["size_growth"] > 1.0
    assert small["max_rotation_deg"] > 2.0  # the run warned


def test_small_run_warns_above_two_degrees_of_element_rotation(device, caplog):
    """The small-kinematics warning: a cube turned by 5° (a rigid rotation as v_0 for 1e-3 of a revolution) warns,
    one turned by 1° does not; the remedy named is the element's own (hex8r: finite); corotational blocks are not
    watched."""
    import logging

    for element, degrees, warns in (("hex8i", 5.0, True), ("hex8i", 1.0, False), ("hex8r", 5.0, True)):
        mesh = _box()
        builder = mesh.to_builder(element=element)
        omega = 1000.0
        builder.set_initial_velocity(np.cross([0.0, 0.0, omega], mesh.points - mesh.points.mean(axis=0)))
        model = builder.finalize(device)
        sim = wc.Simulation(model, checks=wc.Checks(energy_tolerance=None))
        caplog.clear()
        with caplog.at_level(logging.WARNING, logger="warpcrack.elements.corotational"):
            result = sim.run(t_end=np.radians(degrees) / omega)
        # u = t ω × X: the mean gradient's skew part is tan θ, its length sin of the angle reported
        assert result.max_rotation_deg == pytest.approx(np.degrees(np.arcsin(np.radians(degrees))), rel=0.05)
        # the remedy named is the element's own large-rotation kinematics (hex8r has finite, not corotational)
        remedy = {"hex8i": "corotational", "hex8r": "finite"}[element]
        assert (f"results need kinematics = {remedy} for 'body' ({element})" in caplog.text) == warns


def test_small_and_corotational_agree_at_small_amplitude(device):
    """VERIFICATION rung 24: a cantilever set vibrating at w/L ~ 3e-6 has the same tip history (all components)
    with either kinematics to 1e-4 of its amplitude, for hex8i and tet4 (2e-6 and 1e-6 observed: the geometric
    terms are ~0.6 w/L of the amplitude)."""
    from conftest import small_vibration_tip_history

    for element, n in (("hex8i", (10, 1, 2)), ("tet4", (8, 1, 2))):
        small, corot = (small_vibration_tip_history(device, element, n, k) for k in ("small", "corotational"))
        amplitude = np.abs(small).max()
        assert amplitude > 1e-7
        assert np.abs(corot - small).max() < 1e-4 * amplitude, element


def test_clamped_strip_buckles_at_euler_strain_and_stays_off_the_base(device):
    """VERIFICATION rung 24: a clamped–clamped strip (a/h = 40) shortened slowly buckles at ε_cr = π²h²/(3a²)
    within 3 % (Southwell plot); with the imperfection toward the rigid base, contact holds it on the base; small
    kinematics shows no bifurcation."""
    strip = _example("strip_buckling")
    up = strip.run("corotational", device=device)
    assert abs(up["southwell_error"]) < 0.03
    assert up["final_deflection_over_h"] > 0.3  # buckled: 30× the imperfection
    assert up["lowest_mid_bottom_m"] > -1e-9
    assert up["energy_balance_error"] < ENERGY_BALANCE  # the corotational strain energy balances the work done
    down = strip.run("corotational", toward_base=True, load_periods=8, device=device)
    assert down["final_strain"] > 1.2 * down["critical_strain"]
    assert down["lowest_mid_bottom_m"] > -1e-3 * strip.THICKNESS  # on the base, not through it
    assert down["max_penetration_m"] < 1e-3 * strip.THICKNESS
    small = strip.run("small", load_periods=8, device=device)
    assert small["final_deflection_over_h"] < 2 * strip.IMPERFECTION


def test_sandwich_buckling_scene_builds_corotational_blocks():
    """examples/scenes/sandwich_buckling.toml: every block of the headline sandwich is corotational hex8i."""
    import os

    from warpcrack.scene import load_scene

    path = os.path.join(os.path.dirname(__file__), "..", "examples", "scenes", "sandwich_buckling.toml")
    model = build_scene(load_scene(path), for_run=False).model
    assert {(b.kind, b.kinematics) for b in model.blocks} == {("hex8i", "corotational")}
