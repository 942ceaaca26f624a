"""Bad input gets a clear error that says what is wrong and where (a first set; reliability grows it)."""


import numpy as np
import pytest

import warpcrack as wc
from conftest import beam_builder


@pytest.mark.parametrize("kwargs, match", [
    (dict(E=210e9, nu=0.5, rho=7850), "Poisson"),
    (dict(E=210e9, nu=-1.2, rho=7850), "Poisson"),
    (dict(E=-1.0, nu=0.3, rho=7850), "E = -1.0 must be > 0"),
    (dict(E=210e9, nu=0.3, rho=0.0), "rho = 0.0 must be > 0"),
    (dict(E=float("nan"), nu=0.3, rho=7850), "not a finite number"),
])
def test_isotropic_rejects_invalid_constants(kwargs, match):
    with pytest.raises(wc.MaterialError, match=match):
        wc.Isotropic(**kwargs, name="bad")


def test_orthotropic_rejects_non_positive_definite():
    with pytest.raises(wc.MaterialError, match="not positive definite"):
        wc.Orthotropic(10e9, 10e9, 10e9, 0.9, 0.9, 0.9, 4e9, 4e9, 4e9, 1500.0, name="ply")


def test_unknown_and_empty_node_sets(device):
    builder, _ = beam_builder("hex8r", n=(2, 1, 1), size=(0.02, 0.01, 0.01), clamp=False)
    builder.fix("clmap")
    with pytest.raises(wc.ModelError, match="unknown node set 'clmap'.*known sets: .*clamp"):
        builder.finalize(device)
    builder, _ = beam_builder("hex8r", n=(2, 1, 1), size=(0.02, 0.01, 0.01))
    builder.add_node_set("nothing", [])
    builder.add_nodal_load("nothing", force=(0, 0, 1.0))
    with pytest.raises(wc.ModelError, match="'nothing' is empty"):
        builder.finalize(device)


def test_inverted_element_is_reported_with_its_id(device):
    builder, mesh = beam_builder("hex8i", n=(2, 1, 1), size=(0.02, 0.01, 0.01))
    builder.blocks[0].connectivity[1] = builder.blocks[0].connectivity[1][[4, 5, 6, 7, 0, 1, 2, 3]]
    with pytest.raises(wc.ElementError, match=r"non-positive Jacobian.*first ids \[1\]"):
        builder.finalize(device)


def test_unused_node_and_bad_connectivity(device):
    b = wc.ModelBuilder()
    b.add_nodes(np.vstack([np.eye(3), np.zeros(3), [[5.0, 5.0, 5.0]]]))
    b.add_elements("tet4", [[3, 0, 1, 2]], wc.Isotropic(1e9, 0.3, 1000))
    with pytest.raises(wc.ModelError, match="belong to no element.*\\[4\\]"):
        b.finalize(device)
    b = wc.ModelBuilder()
    b.add_nodes(np.vstack([np.eye(3), np.zeros(3)]))
    b.add_elements("tet4", [[3, 0, 1, 7]], wc.Isotropic(1e9, 0.3, 1000))
    with pytest.raises(wc.ModelError, match="outside 0..3"):
        b.finalize(device)


def test_nan_coordinates_and_loads_are_rejected():
    b = wc.ModelBuilder()
    with pytest.raises(wc.ModelError, match="NaN/Inf coordinates"):
        b.add_nodes([[0.0, np.nan, 0.0]])
    with pytest.raises(wc.LoadError, match="not finite"):
        b.add_nodal_load("tip", force=(0, np.inf, 0))
    with pytest.raises(wc.LoadError, match="duration"):
        wc.HalfSine(-1e-3)


def test_unknown_element_type_and_missing_material():
    b = wc.ModelBuilder()
    with pytest.raises(wc.ElementError, match="unknown element type 'hex27'"):
        b.add_elements("hex27", np.zeros((1, 8), dtype=int), wc.Isotropic(1e9, 0.3, 1000))
    with pytest.raises(wc.MaterialError, match="every element needs a material"):
        b.add_elements("hex8", np.zeros((1, 8), dtype=int), None)


def test_unconstrained_loaded_model_warns(device):
    builder, _ = beam_builder("hex8r", n=(2, 1, 1), size=(0.02, 0.01, 0.01), clamp=False)
    builder.add_nodal_load("tip", force=(0, 0, 1.0))
    with pytest.warns(UserWarning, match="drift"):
        builder.finalize(device)
