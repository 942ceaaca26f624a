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
