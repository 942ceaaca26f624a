"""warpcrack.mesh: gmsh box meshes, meshio files and the hand-over to ModelBuilder."""

import collections
import itertools

import meshio
import numpy as np
import pytest

from warpcrack import Isotropic
from warpcrack.elements import hexahedron, tet4
from warpcrack.mesh import Layer, Mesh, MeshError, box_mesh, read_mesh, write_mesh

LENGTH, WIDTH = 0.1, 0.02  # [m]
NX, NY = 4, 3
LAYERS = [Layer(0.002, 2, "bottom"), Layer(0.003, 1, "top")]
NZ = sum(layer.elements for layer in LAYERS)
HEIGHT = sum(layer.thickness for layer in LAYERS)
BOX_VOLUME = LENGTH * WIDTH * HEIGHT
VOLUME_RTOL = 1e-12  # element volumes summed in float64
COORD_TOL = 1e-12  # [m], well below the 1e-9 relative set tolerance


def element_volumes(mesh: Mesh) -> np.ndarray:
    """Element volumes [m³]; raises ElementError on a non-positive Jacobian."""
    X = mesh.points[mesh.cells]
    if mesh.cell_type == "hexahedron":
        return hexahedron.volume_and_mean_gradient(X)[0]
    return tet4.geometry(X)[0]


@pytest.fixture(scope="module", params=["hexahedron", "tetra"])
def box(request):
    return box_mesh(LENGTH, WIDTH, LAYERS, NX, NY, element_shape=request.param)


def test_box_counts_volumes_and_layers(box):
    per_cell = 1 if box.cell_type == "hexahedron" else 6  # gmsh splits each extruded prism in three tetrahedra
    assert box.node_count == (NX + 1) * (NY + 1) * (NZ + 1)
    assert box.element_count == NX * NY * NZ * per_cell
    assert np.unique(box.cells).size == box.node_count  # every node belongs to an element
    V = element_volumes(box)
    assert np.all(V > 0)
    assert V.sum() == pytest.approx(BOX_VOLUME, rel=VOLUME_RTOL)
    # the layer index matches the z-centroid
    z_centre = box.points[box.cells][:, :, 2].mean(axis=1)
    bounds = np.concatenate([[0.0], np.cumsum([layer.thickness for layer in LAYERS])])
    assert np.array_equal(box.cell_layer, np.searchsorted(bounds, z_centre) - 1)
    assert box.layer_names == ["bottom", "top"]
    for k, layer in enumerate(LAYERS):
        ids = box.element_sets[layer.name]
        assert np.array_equal(ids, np.flatnonzero(box.cell_layer == k))
        assert V[ids].sum() == pytest.approx(LENGTH * WIDTH * layer.thickness, rel=VOLUME_RTOL)


def test_box_node_sets(box):
    x, y, z = box.points.T
    sets = box.node_sets
    assert np.array_equal(sets["clamp"], sets["xmin"]) and np.array_equal(sets["tip"], sets["xmax"])
    assert sets["clamp"].size == (NY + 1) * (NZ + 1)
    assert np.all(np.abs(x[sets["clamp"]]) < COORD_TOL)
    face_sizes = {"xmin": (NY + 1) * (NZ + 1), "ymin": (NX + 1) * (NZ + 1), "zmin": (NX + 1) * (NY + 1)}
    for axis, (low, high) in enumerate([(0.0, LENGTH), (0.0, WIDTH), (0.0, HEIGHT)]):
        name = "xyz"[axis]
        assert sets[f"{name}max"].size == face_sizes[f"{name}min"] == sets[f"{name}min"].size
        assert np.all(np.abs(box.points[sets[f"{name}min"], axis] - low) < COORD_TOL)
        assert np.all(np.abs(box.points[sets[f"{name}max"], axis] - high) < COORD_TOL)
    interface = sets["interface_bottom_top"]
    assert interface.size == (NX + 1) * (NY + 1)
    assert np.all(np.abs(z[interface] - LAYERS[0].thickness) < COORD_TOL)
    (tip,) = sets["tip_top_centre"]
    assert abs(x[tip] - LENGTH) < COORD_TOL and abs(z[tip] - HEIGHT) < COORD_TOL
    # NY = 3: two nodes are equally near y = W/2; the one with the smaller y is taken
    assert y[tip] == pytest.approx(WIDTH / 3, abs=COORD_TOL)


def test_tetra_box_is_conforming():
    mesh = box_mesh(LENGTH, WIDTH, LAYERS, NX, NY, element_shape="tetra")
    faces = collections.Counter(tuple(sorted(face)) for tet in mesh.cells.tolist()
                                for face in itertools.combinations(tet, 3))
    assert set(faces.values()) <= {1, 2}
    boundary = [f for f, count in faces.items() if count == 1]
    # two triangles on each boundary quad
    assert len(boundary) == 4 * (NX * NY + NX * NZ + NY * NZ)
    on_box_face = set().union(*(set(mesh.node_sets[s].tolist()) for s in
                                ("xmin", "xmax", "ymin", "ymax", "zmin", "zmax")))
    assert all(set(f) <= on_box_face for f in boundary)


def test_box_origin_shifts_points_and_sets():
    origin = np.array([1.0, -2.0, 0.5])
    mesh = box_mesh(LENGTH, WIDTH, LAYERS, 2, 1, origin=origin)
    assert np.allclose(mesh.points.min(axis=0), origin, atol=COORD_TOL)
    assert np.allclose(mesh.points.max(axis=0), origin + [LENGTH, WIDTH, HEIGHT], atol=COORD_TOL)
    assert mesh.node_sets["clamp"].size == 2 * (NZ + 1)


def test_box_mesh_keeps_callers_gmsh_session():
    import gmsh

    gmsh.initialize(readConfigFiles=False, interruptible=False)
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.model.add("mine")
        gmsh.option.setNumber("Mesh.ElementOrder", 2)
        mesh = box_mesh(LENGTH, WIDTH, [Layer(0.001, 1, "only")], 1, 1)
        assert mesh.element_count == 1
        assert gmsh.isInitialized()
        assert gmsh.model.getCurrent() == "mine"
        assert gmsh.option.getNumber("Mesh.ElementOrder") == 2
    finally:
        gmsh.finalize()


@pytest.mark.parametrize("name, file_format", [("box.vtu", None), ("box.msh", None), ("box41.msh", "gmsh")])
def test_write_read_round_trip(box, tmp_path, name, file_format):
    path = tmp_path / name
    write_mesh(box, path, file_format=file_format)
    back = read_mesh(path)
    assert back.cell_type == box.cell_type
    assert np.array_equal(back.points, box.points)
    assert np.array_equal(back.cells, box.cells)
    assert np.array_equal(back.cell_layer, box.cell_layer)
    assert back.layer_names == box.layer_names
    assert back.node_sets.keys() == box.node_sets.keys()
    for s, ids in box.node_sets.items():
        assert np.array_equal(back.node_sets[s], ids), s
    assert back.element_sets.keys() == box.element_sets.keys()
    for s, ids in box.element_sets.items():
        assert np.array_equal(back.element_sets[s], ids), s


def test_msh22_carries_gmsh_physical_volumes(tmp_path):
    """Other gmsh readers see the layers as named physical volumes."""
    mesh = box_mesh(LENGTH, WIDTH, LAYERS, 2, 1)
    write_mesh(mesh, tmp_path / "box.msh")
    raw = meshio.read(tmp_path / "box.msh", file_format="gmsh")
    assert np.array_equal(raw.cell_data["gmsh:physical"][0], mesh.cell_layer + 1)
    assert {name: int(v[0]) for name, v in raw.field_data.items()} == {"bottom": 1, "top": 2}


def test_read_gmsh_file_with_physical_groups(tmp_path):
    """A file gmsh writes itself: layers from physical volumes, node sets from physical surfaces."""
    import gmsh

    path = tmp_path / "plain.msh"
    gmsh.initialize(readConfigFiles=False, interruptible=False)
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        geo = gmsh.model.geo
        line = geo.extrude([(0, geo.addPoint(0, 0, 0))], 1.0, 0, 0, numElements=[2])[1]
        surface = geo.extrude([line], 0, 1.0, 0, numElements=[2], recombine=True)[1]
        top, volume, *sides = geo.extrude([surface], 0, 0, 1.0, numElements=[2], recombine=True)
        geo.synchronize()
        gmsh.model.addPhysicalGroup(3, [volume[1]], 7, name="core")
        gmsh.model.addPhysicalGroup(2, [top[1]], 3, name="loaded")
        gmsh.model.mesh.generate(3)
        gmsh.write(str(path))
    finally:
        gmsh.finalize()
    mesh = read_mesh(path)
    assert mesh.cell_type == "hexahedron" and mesh.element_count == 8 and mesh.node_count == 27
    assert mesh.layer_names == ["core"] and np.all(mesh.cell_layer == 0)
    assert mesh.element_sets["core"].size == 8
    assert mesh.node_sets["loaded"].size == 9
    assert np.allclose(mesh.points[mesh.node_sets["loaded"], 2], 1.0)
    assert element_volumes(mesh).sum() == pytest.approx(1.0, rel=VOLUME_RTOL)


def test_read_abaqus_inp_without_layers(tmp_path):
    mesh = box_mesh(LENGTH, WIDTH, [Layer(0.002, 1, "ply")], 2, 1)
    clamp = mesh.node_sets["clamp"]
    plain = meshio.Mesh(mesh.points, [("hexahedron", mesh.cells)], point_sets={"CLAMP": clamp},
                        cell_sets={"FIRST": [np.array([0])]})
    meshio.write(tmp_path / "plain.inp", plain)
    back = read_mesh(tmp_path / "plain.inp")
    assert back.layer_names == ["all"] and np.all(back.cell_layer == 0)
    assert np.array_equal(back.node_sets["CLAMP"], clamp)
    assert np.array_equal(back.element_sets["FIRST"], [0])
    assert np.array_equal(back.element_sets["all"], np.arange(mesh.element_count))


def test_read_keeps_only_nodes_of_volume_cells_and_fixes_inverted_cells():
    points = np.array([[0, 0, 0], [9, 9, 9], [1, 0, 0], [0, 1, 0], [0, 0, 1]], dtype=float)
    inverted = np.array([[0, 3, 2, 4]])  # negative volume in VTK order; node 1 is in no volume cell
    from warpcrack.mesh import from_meshio

    mesh = from_meshio(meshio.Mesh(points, [("tetra", inverted), ("vertex", np.array([[1]]))]))
    assert mesh.node_count == 4
    assert element_volumes(mesh)[0] == pytest.approx(1 / 6, rel=VOLUME_RTOL)


def test_read_mesh_errors(tmp_path):
    with pytest.raises(MeshError, match="no file .*missing.vtu"):
        read_mesh(tmp_path / "missing.vtu")
    (tmp_path / "garbage.vtu").write_text("not a mesh")
    with pytest.raises(MeshError, match="could not read .*garbage.vtu"):
        read_mesh(tmp_path / "garbage.vtu")
    points = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], dtype=float)
    meshio.write(tmp_path / "triangles.vtu", meshio.Mesh(points, [("triangle", np.array([[0, 1, 2]]))]))
    with pytest.raises(MeshError, match=r"no volume cells.*\['triangle'\].*hexahedron"):
        read_mesh(tmp_path / "triangles.vtu")
    wedge_points = np.vstack([points[:3], points[:3] + [0, 0, 1]])
    meshio.write(tmp_path / "wedge.vtu", meshio.Mesh(wedge_points, [("wedge", np.arange(6)[None])]))
    with pytest.raises(MeshError, match=r"\['wedge'\].*supported are linear"):
        read_mesh(tmp_path / "wedge.vtu")
    hexes = box_mesh(1.0, 1.0, [Layer(1.0, 1, "a")], 1, 1)
    mixed = meshio.Mesh(hexes.points, [("hexahedron", hexes.cells), ("tetra", np.array([[0, 1, 2, 4]]))])
    meshio.write(tmp_path / "mixed.vtu", mixed)
    with pytest.raises(MeshError, match=r"several types \['hexahedron', 'tetra'\]"):
        read_mesh(tmp_path / "mixed.vtu")


@pytest.mark.parametrize("call, message", [
    (lambda: Layer(-0.001, 1, "skin"), r"layer 'skin': thickness = -0.001 m must be finite and > 0"),
    (lambda: Layer(0.001, 0, "skin"), r"layer 'skin': elements = 0; give .* integer ≥ 1"),
    (lambda: Layer(0.001, 1.5, "skin"), r"layer 'skin': elements = 1.5"),
    (lambda: box_mesh(1.0, 1.0, LAYERS, 0, 1), r"nx = 0; give the element count as an integer ≥ 1"),
    (lambda: box_mesh(-1.0, 1.0, LAYERS, 1, 1), r"length = -1.0 m must be finite and > 0"),
    (lambda: box_mesh(1.0, float("nan"), LAYERS, 1, 1), r"width = nan m must be finite"),
    (lambda: box_mesh(1.0, 1.0, [], 1, 1), r"no layers; give at least one Layer"),
    (lambda: box_mesh(1.0, 1.0, [LAYERS[0], LAYERS[0]], 1, 1), r"\['bottom'\] repeat; give every layer its own"),
    (lambda: box_mesh(1.0, 1.0, LAYERS, 1, 1, element_shape="wedge"), r"use 'hexahedron' or 'tetra'"),
])
def test_input_errors_name_the_problem(call, message):
    with pytest.raises(MeshError, match=message):
        call()


STEEL = Isotropic(210e9, 0.3, 7850.0, name="steel")
CFRP = Isotropic(60e9, 0.3, 1600.0, name="cfrp")


@pytest.mark.parametrize("shape, element", [("hexahedron", "hex8i"), ("hexahedron", "hex8r"), ("tetra", "tet4")])
def test_to_builder_mass(shape, element, device):
    layers = [Layer(0.002, 1, "bottom"), Layer(0.003, 1, "top", material=CFRP)]
    mesh = box_mesh(LENGTH, WIDTH, layers, 2, 1, element_shape=shape)
    model = mesh.to_builder(element, materials={"bottom": STEEL}).finalize(device)
    expected = LENGTH * WIDTH * (0.002 * STEEL.rho + 0.003 * CFRP.rho)
    assert model.total_mass() == pytest.approx(expected, rel=1e-9)
    assert [b.name for b in model.blocks] == ["bottom", "top"]
    assert [b.material.name for b in model.blocks] == ["steel", "cfrp"]
    assert np.array_equal(model.node_sets["tip_top_centre"], mesh.node_sets["tip_top_centre"])


def test_to_builder_errors():
    hexes = box_mesh(LENGTH, WIDTH, LAYERS, 1, 1)
    with pytest.raises(MeshError, match=r"no material for layer\(s\) \['top'\]"):
        hexes.to_builder(materials={"bottom": STEEL})
    with pytest.raises(MeshError, match=r"\['tpo'\], which are not layers"):
        hexes.to_builder(materials={"bottom": STEEL, "tpo": CFRP})
    with pytest.raises(MeshError, match=r"'tet4' does not fit a hexahedron mesh; use one of \['hex8', "):
        hexes.to_builder("tet4", materials={"bottom": STEEL, "top": CFRP})
    tets = box_mesh(LENGTH, WIDTH, LAYERS, 1, 1, element_shape="tetra")
    with pytest.raises(MeshError, match=r"'hex8i' does not fit a tetra mesh; use one of \['tet4'\]"):
        tets.to_builder("hex8i", materials={"bottom": STEEL, "top": CFRP})


def test_import_warpcrack_mesh_does_not_import_gmsh_or_meshio():
    import subprocess
    import sys

    code = "import sys, warpcrack, warpcrack.mesh; print('gmsh' in sys.modules or 'meshio' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip().splitlines()[-1] == "False"
