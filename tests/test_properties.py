"""Property-based tests (hypothesis): random valid and invalid scene files, random crack regions.

Whatever the input, the library answers with a working model or its own clear error — never another exception.
"""

import os

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import warpcrack as wc
from warpcrack.materials import MATERIALS
from warpcrack.mesh import Layer, MeshError, box_mesh
from warpcrack.scene import SceneError, build_scene, parse_scene

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
with open(os.path.join(ROOT, "examples", "scenes", "sandwich_delamination.toml")) as fh:
    HEADLINE = fh.read()

SMALL = dict(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def scene_with(**values):
    text = HEADLINE.replace("nx = 80 ", f"nx = {values.get('nx', 10)} ").replace("ny = 2\n", "ny = 1\n")
    for old, new in values.get("replace", []):
        text = text.replace(old, new, 1)
    return text


@settings(**SMALL)
@given(nx=st.integers(8, 16), start=st.floats(0.01, 0.09), length=st.floats(0.02, 0.08),
       mu=st.floats(0.0, 1.0), face=st.floats(2e-4, 2e-3))
def test_random_valid_scenes_build(nx, start, length, mu, face, device):
    text = scene_with(nx=nx, replace=[("start = 0.06", f"start = {start!r}"), ("length = 0.06", f"length = {length!r}"),
                                      ("mu = 0.3", f"mu = {mu!r}"), ("thickness = 1.0e-3", f"thickness = {face!r}")])
    try:
        built = build_scene(parse_scene(text, "random.toml"), device=device)
    except SceneError as exc:  # e.g. a delamination end on the beam end: must be a clear scene error
        assert "random.toml" in str(exc)
        return
    # node lines are put at the delamination ends, which may move nx by one per segment
    assert abs(built.model.element_count / 4 - nx) <= 2
    assert built.crack is not None and built.crack.twins.shape[0] > 0


BAD_VALUES = st.sampled_from(['-1.0', '0', '"text"', '[1, 2]', 'true', 'nan', '1e400', '{ a = 1 }', '-0.0'])
KEYS = st.sampled_from(["length = 0.2 ", "width = 0.025", "thickness = 4.0e-3", "elements = 2", "start = 0.06",
                        "mu = 0.3", "end = 0.06 ", "history_interval = 2.0e-5", "duration = 1.0e-4",
                        "width_fraction = 1.0", "safety = 0.9"])


@settings(**SMALL)
@given(key=KEYS, bad=BAD_VALUES)
def test_random_invalid_values_give_scene_errors(key, bad):
    name = key.split("=")[0].strip()
    text = scene_with(replace=[(key, f"{name} = {bad} ")])
    try:
        build_scene(parse_scene(text, "bad.toml"))
    except SceneError as exc:
        assert "bad.toml" in str(exc)
        return
    # a zero is valid for a few keys (no friction; a delamination that starts at the clamp)
    assert bad in ("0", "-0.0") and name in ("mu", "start")


@settings(**SMALL)
@given(x0=st.floats(-0.02, 0.12), dx=st.floats(0.0, 0.12), y0=st.floats(-0.005, 0.02), dy=st.floats(0.0, 0.03),
       z=st.sampled_from([0.0, 0.001, 0.0015, 0.002, 0.004, 0.005]))
def test_random_crack_regions_split_or_refuse(x0, dx, y0, dy, z, device):
    steel = MATERIALS["steel"]
    mesh = box_mesh(0.1, 0.01, [Layer(0.002, 1, "a", steel), Layer(0.002, 2, "b", steel)], 10, 2)
    region = wc.PlaneRegion.box(axis="z", value=z, x=(x0, x0 + dx), y=(y0, y0 + dy))
    try:
        split, crack = wc.split_crack(mesh, region)
    except MeshError as exc:
        assert "split_crack" in str(exc)
        return
    assert split.node_count == mesh.node_count + crack.twins.shape[0]
    assert np.allclose(split.points[crack.twins[:, 0]], split.points[crack.twins[:, 1]])
    b = split.to_builder(element="hex8i")
    b.fix("clamp")
    model = b.finalize(device)
    assert model.total_mass() == pytest.approx(steel.rho * 0.1 * 0.01 * 0.004, rel=1e-9)
