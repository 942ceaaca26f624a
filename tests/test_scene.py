"""Scene files: the shipped scenes validate and build; malformed ones give file:line, key and expectation."""

import os

import pytest

from warpcrack.scene import SceneError, build_scene, load_scene, parse_scene

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
HEADLINE = os.path.join(ROOT, "examples", "scenes", "sandwich_delamination.toml")
INTACT = os.path.join(ROOT, "examples", "scenes", "sandwich_intact.toml")


def headline_text():
    with open(HEADLINE) as fh:
        return fh.read()


def test_shipped_scenes_build(device):
    for path in (HEADLINE, INTACT):
        scene = load_scene(path).quick()
        built = build_scene(scene, device=device)
        assert built.model.element_count > 0
        assert ("delamination" in path) == (built.crack is not None)
        assert built.contact_method == ("kinematic" if built.crack is not None else "off")


def test_quick_overrides_apply():
    scene = load_scene(HEADLINE)
    quick = scene.quick()
    assert quick.data["time"]["end"] == scene.data["quick"]["end"]
    assert quick.data["geometry"]["nx"] == scene.data["quick"]["nx"]
    assert scene.data["time"]["end"] != quick.data["time"]["end"]  # the original is untouched


MALFORMED = [
    # (replace this, with this, expected message fragments)
    ("thickness = 4.0e-3", "thickness = -4.0e-3", ["geometry.layers[1].thickness", "-0.004 must be > 0", ":2"]),
    ("nx = 80 ", "nx = 80.5 ", ["geometry.nx", "expected an integer"]),
    ('set = "load_point"', 'set = "load_pont"', ["load[0].set", "no node set 'load_pont'", "load_point"]),
    ('material = "pvc_foam"', 'material = "balsa"', ["unknown material 'balsa'", "pvc_foam"]),
    ("[contact]", "[contakt]", ["contakt", "unknown key", "did you mean 'contact'"]),
    ("mu = 0.3", "mu = -0.3", ["contact.mu", "must be ≥ 0"]),
    ('method = "kinematic"', 'method = "lagrange"', ["contact.method", "'lagrange' is not one of"]),
    ('sliding = "small"', 'sliding = "slide"', ["contact.sliding", "'slide' is not one of"]),
    ('type = "hex8i"', 'type = "hex20"', ["element.type", "'hex20' is not one of"]),
    ("duration = 1.0e-4", "duraton = 1.0e-4", ["load[0].amplitude.duraton", "unknown key"]),
    ('amplitude = { type = "half_sine", duration = 1.0e-4 }', 'amplitude = { type = "half_sine" }',
     ["load[0].amplitude.duration", "needs duration"]),
    ("force = [0.0, 0.0, -20.0]", "force = [0.0, -20.0]", ["load[0].force", "three numbers"]),
    ("end = 0.06 ", 'end = "0.06" ', ["time.end", "expected a number, got str"]),
    ("start = 0.06", "start = 0.19", ["delamination", "does not fit in the beam"]),
    ('between = ["core", "top_face"]', 'between = ["bottom_face", "top_face"]', ["between", "adjacent layers"]),
    ("length = 0.2 ", "length = 0 ", ["geometry.length", "must be > 0"]),
    ('fix = "xyz"', 'fix = "xyw"', ["bc[0]", "dofs"]),
    ("width_fraction = 1.0", "width_fraction = 1.5", ["width_fraction", "must be in (0, 1]"]),
    ('history_sets = ["sensor_tip", "load_point", "sensor_delamination"]', 'history_sets = ["sensor_tip", "tipp"]',
     ["output.history_sets", "no node set 'tipp'"]),
    ("[time]\nend = 0.06", "[time]\nstop = 0.06", ["time", "unknown key", "end"]),
    ('name = "core"', 'name = "top_face"', ["layer name", "repeat"]),
]


@pytest.mark.parametrize("old, new, fragments", MALFORMED, ids=[m[1][:30] for m in MALFORMED])
def test_malformed_scene_messages(old, new, fragments, tmp_path):
    text = headline_text()
    assert old in text, old
    bad = tmp_path / "bad.toml"
    bad.write_text(text.replace(old, new, 1))
    with pytest.raises(SceneError) as info:
        build_scene(load_scene(str(bad)).quick())
    msg = str(info.value)
    assert str(bad) in msg
    for frag in fragments:
        if frag.startswith(":"):
            continue
        assert frag in msg, msg


def test_error_carries_the_line_number(tmp_path):
    text = headline_text().replace("thickness = 4.0e-3", "thickness = -4.0e-3")
    line = next(i + 1 for i, s in enumerate(text.splitlines()) if "thickness = -4.0e-3" in s)
    with pytest.raises(SceneError, match=rf"bad.toml:{line}: geometry.layers\[1\].thickness"):
        parse_scene(text, "bad.toml")


def test_invalid_toml_and_missing_file(tmp_path):
    with pytest.raises(SceneError, match="not valid TOML"):
        parse_scene("[geometry\nlength = 1", "x.toml")
    with pytest.raises(SceneError, match="no such scene file"):
        load_scene(str(tmp_path / "nope.toml"))
    with pytest.raises(SceneError, match="exactly one of \\[geometry\\]"):
        parse_scene('[time]\nend = 1.0\n', "y.toml")


def test_user_material_and_mesh_file_scene(tmp_path, device):
    """A scene on a mesh file (written here through meshio) with a user material and a crack from a plane."""
    from warpcrack.mesh import Layer, box_mesh, write_mesh
    from warpcrack.materials import MATERIALS

    mesh = box_mesh(0.1, 0.01, [Layer(0.002, 1, "lower", MATERIALS["steel"]), Layer(0.002, 1, "upper",
                                                                                    MATERIALS["steel"])], 20, 1)
    write_mesh(mesh, str(tmp_path / "beam.vtu"))
    scene = tmp_path / "s.toml"
    scene.write_text("""
[mesh]
file = "beam.vtu"
materials = { lower = "my_steel", upper = "steel" }
crack = { plane = "z", value = 0.002, x = [0.03, 0.06] }
[materials.my_steel]
type = "isotropic"
E = 2.0e11
nu = 0.29
rho = 7800.0
[[bc]]
set = "clamp"
fix = "xyz"
[time]
end = 1.0e-4
""")
    built = build_scene(load_scene(str(scene)), device=device)
    assert built.crack is not None and built.contact_method == "kinematic"
    assert {b.material.name for b in built.model.blocks} == {"my_steel", "steel"}
    bad = tmp_path / "t.toml"
    bad.write_text(scene.read_text().replace("nu = 0.29", "nu = 0.7"))
    with pytest.raises(SceneError, match="materials.my_steel.nu.*must be in"):
        load_scene(str(bad))
    bad.write_text(scene.read_text().replace('lower = "my_steel"', 'middle = "my_steel"'))
    with pytest.raises(SceneError, match="no layer .*'middle'"):
        build_scene(load_scene(str(bad)))


def test_a_contact_settings_field_is_a_scene_key():
    """[contact] takes every ContactSettings field (overclosure_steps was missing from a hand-written schema)."""
    text = headline_text().replace("mu = 0.3", "mu = 0.3\noverclosure_steps = 7\nfriction_iterations = 3", 1)
    built = build_scene(parse_scene(text, "contact.toml").quick())
    settings = built.model.contacts[0].settings
    assert (settings.overclosure_steps, settings.friction_iterations, settings.mu) == (7, 3, 0.3)
    with pytest.raises(SceneError, match=r"contact.toml:\d+: contact.overclosure_steps: .*must be ≥ 1"):
        build_scene(parse_scene(text.replace("overclosure_steps = 7", "overclosure_steps = 0"), "contact.toml"))


BOX = """
[geometry]
type = "box"
length = 0.1
width = 0.01
nx = 10
ny = 2
[[geometry.layers]]
name = "lower"
thickness = 2.0e-3
elements = 1
material = "steel"
[[geometry.layers]]
name = "upper"
thickness = 3.0e-3
elements = 2
material = "carbon_epoxy"
orientation = { axis1 = [0.0, 1.0, 0.0], axis2 = [1.0, 0.0, 0.0] }
[[bc]]
set = "clamp"
fix = "xyz"
[[load]]
set = "tip_top_centre"
force = [0.0, 0.0, -1.0]
amplitude = { type = "triangle", duration = 1.0e-4, t0 = 1.0e-5 }
[time]
end = 1.0e-4
"""


def test_geometry_type_box_builds_a_layered_box():
    from warpcrack.mesh import Layer, box_mesh
    from warpcrack.materials import MATERIALS

    built = build_scene(parse_scene(BOX, "box.toml"))
    mesh = box_mesh(0.1, 0.01, [Layer(2e-3, 1, "lower", MATERIALS["steel"]),
                                Layer(3e-3, 2, "upper", MATERIALS["carbon_epoxy"])], 10, 2)
    assert built.crack is None and built.contact_method == "off"
    assert built.model.element_count == 10 * 2 * 3 == mesh.element_count
    assert sorted(built.mesh.node_sets) == sorted(mesh.node_sets)  # a box's sets, no beam sensors
    assert "sensor_tip" not in built.mesh.node_sets
    upper = next(b for b in built.model.blocks if b.name == "upper")
    assert upper.orientation[:, 0].tolist() == [0.0, 1.0, 0.0]  # through add_elements(orientation=...)


def test_unknown_geometry_type_and_misplaced_delamination_are_refused(tmp_path):
    bad = tmp_path / "shape.toml"
    bad.write_text(BOX.replace('type = "box"', 'type = "cylinder"'))
    line = BOX.splitlines().index('type = "box"') + 1
    with pytest.raises(SceneError, match=rf"shape.toml:{line}: geometry.type: 'cylinder' is not one of "
                                         r"'sandwich_beam', 'box'"):
        load_scene(str(bad))
    with pytest.raises(SceneError, match=r"geometry.delamination: a delamination needs type = \"sandwich_beam\""):
        parse_scene(BOX + "[geometry.delamination]\nstart = 0.02\nlength = 0.03\n", "box.toml")


def test_scene_keys_follow_the_classes_they_feed():
    """Amplitude keys are their class's fields; a wrong one, or a value the class refuses, is named by key."""
    with pytest.raises(SceneError, match=r"load\[0\].amplitude.t1: unknown key"):
        parse_scene(BOX.replace("t0 = 1.0e-5", "t1 = 1.0e-5"), "box.toml")
    with pytest.raises(SceneError, match=r"box.toml:\d+: load\[0\].amplitude.duration: Triangle.duration"):
        parse_scene(BOX.replace("duration = 1.0e-4", "duration = -1.0e-4"), "box.toml")
    with pytest.raises(SceneError, match=r"output.history_interval: Outputs.history_interval = -1"):
        parse_scene(BOX + "[output]\nhistory_interval = -1.0\n", "box.toml")
    with pytest.raises(SceneError, match=r"geometry.layers\[1\].orientation: .*not parallel"):
        build_scene(parse_scene(BOX.replace("axis2 = [1.0, 0.0, 0.0]", "axis2 = [0.0, 2.0, 0.0]"), "box.toml"))


def test_readme_scene_table_lists_every_derived_key():
    """The README's scene-file table names every key of the tables derived from the code."""
    from warpcrack.scene_schema import scene_schema

    with open(os.path.join(ROOT, "README.md"), encoding="utf-8") as fh:
        rows = {line.split("|")[1].strip(): line for line in fh if line.startswith("| `[")}
    schema = scene_schema()
    for table in ("contact", "output", "element", "time", "damping"):
        row = next(line for head, line in rows.items() if f"[{table}]" in head)
        for key in schema[table]:
            assert f"`{key}" in row, (table, key)
