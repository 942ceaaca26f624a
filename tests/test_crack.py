"""warpcrack.crack: crack regions and splitting a mesh along them (PHYSICS §1.7)."""

import dataclasses

import numpy as np
import pytest

from warpcrack import Isotropic
from warpcrack.crack import LOCAL_FACES, Crack, FaceRegion, NodeSetRegion, PlaneRegion, split_crack
from warpcrack.elements import hexahedron, tet4
from warpcrack.faces import area_vectors, nodal_areas
from warpcrack.mesh import Layer, Mesh, MeshError, box_mesh

LENGTH, WIDTH = 8.0, 2.0  # [m]; unit-ish sizes keep the geometry exact in float64
NX, NY = 8, 4
LAYERS = [Layer(1.0, 1, "bottom"), Layer(1.0, 2, "middle"), Layer(1.0, 1, "top")]
Z_CRACK = 2.0  # the interface between the middle and top layers [m]
AREA_RTOL = 1e-12  # areas and volumes summed in float64
MASS_RTOL = 1e-12
COORD_TOL = 1e-12  # [m]
MATERIAL = Isotropic(E=70e9, nu=0.3, rho=2700.0, name="aluminium")


@pytest.fixture(scope="module", params=["hexahedron", "tetra"])
def beam(request) -> Mesh:
    return box_mesh(LENGTH, WIDTH, LAYERS, NX, NY, element_shape=request.param)


def volumes(mesh: Mesh) -> np.ndarray:
    X = mesh.points[mesh.cells]
    if mesh.cell_type == "hexahedron":
        return hexahedron.volume_and_mean_gradient(X)[0]
    return tet4.geometry(X)[0]


def centroids(mesh: Mesh) -> np.ndarray:
    return mesh.points[mesh.cells].mean(axis=1)


def all_faces(mesh: Mesh):
    """(element, local face) of every element face and their centroids, shapes (m·nf, 2) and (m·nf, 3)."""
    lf = LOCAL_FACES[mesh.cell_type]
    m, nf = mesh.element_count, lf.shape[0]
    pairs = np.stack(np.meshgrid(np.arange(m), np.arange(nf), indexing="ij"), axis=-1).reshape(-1, 2)
    centre = mesh.points[mesh.cells[:, lf]].mean(axis=2).reshape(-1, 3)
    return pairs, centre


def check_split(mesh: Mesh, new: Mesh, crack: Crack, plus_element: np.ndarray, region_area: float):
    """The properties every split must have; plus_element marks the elements expected on the '+' side."""
    n = mesh.node_count
    t = crack.twins.shape[0]
    originals, twins = crack.twins.T
    # counts: elements unchanged, one new node per twin, appended in the order of the originals
    assert new.element_count == mesh.element_count
    assert new.node_count == n + t
    assert np.array_equal(twins, n + np.arange(t))
    assert np.all(np.diff(originals) > 0)
    assert np.array_equal(new.points[:n], mesh.points)
    assert np.array_equal(new.points[twins], mesh.points[originals])
    # nodes: every region node strictly inside is twinned, the front stays shared
    region_nodes = crack.minus_nodes
    assert t == region_nodes.size - crack.front_nodes.size
    assert np.array_equal(np.union1d(originals, crack.front_nodes), region_nodes)
    assert np.array_equal(np.union1d(twins, crack.front_nodes), crack.plus_nodes)
    assert np.intersect1d(originals, crack.front_nodes).size == 0
    # elements: '+' ones use the twins in place of the originals, '−' ones are unchanged
    twin_of = np.arange(n)
    twin_of[originals] = twins
    expected = mesh.cells.copy()
    moved = plus_element[:, None] & np.isin(mesh.cells, originals)
    expected[moved] = twin_of[mesh.cells[moved]]
    assert np.array_equal(new.cells, expected)
    assert np.array_equal(new.cell_layer, mesh.cell_layer)
    assert volumes(new).sum() == pytest.approx(volumes(mesh).sum(), rel=AREA_RTOL)
    # faces: each '+'/'−' pair is one geometric face, seen from its two elements
    lf = LOCAL_FACES[mesh.cell_type]
    assert crack.cell_type == {"hexahedron": "quad", "tetra": "triangle"}[mesh.cell_type]
    assert np.array_equal(crack.plus_faces, new.cells[crack.plus_face_elements[:, None], lf[crack.plus_face_local]])
    assert np.array_equal(crack.minus_faces, new.cells[crack.minus_face_elements[:, None],
                                                       lf[crack.minus_face_local]])
    assert np.all(plus_element[crack.plus_face_elements]) and not np.any(plus_element[crack.minus_face_elements])
    plus_xyz, minus_xyz = new.points[crack.plus_faces], new.points[crack.minus_faces]
    for p, q in zip(plus_xyz, minus_xyz):
        assert np.allclose(np.sort(p, axis=0), np.sort(q, axis=0), rtol=0, atol=COORD_TOL)
    a_plus, a_minus = area_vectors(plus_xyz), area_vectors(minus_xyz)
    assert np.allclose(a_plus, -a_minus, rtol=0, atol=COORD_TOL)
    assert np.all(np.isin(crack.minus_faces, np.union1d(originals, crack.front_nodes)))
    # tributary areas: aligned with the node lists, positive, adding up to the region area on each side
    assert crack.plus_areas.shape == crack.plus_nodes.shape and crack.minus_areas.shape == crack.minus_nodes.shape
    assert np.all(crack.plus_areas > 0) and np.all(crack.minus_areas > 0)
    assert crack.plus_areas.sum() == pytest.approx(region_area, rel=AREA_RTOL)
    assert crack.minus_areas.sum() == pytest.approx(region_area, rel=AREA_RTOL)
    # node sets: the crack's own, and the old ones with the twins of their split nodes
    assert np.array_equal(new.node_sets[f"{crack.name}_plus"], crack.plus_nodes)
    assert np.array_equal(new.node_sets[f"{crack.name}_minus"], crack.minus_nodes)
    assert np.array_equal(new.node_sets[f"{crack.name}_front"], crack.front_nodes)
    for name, ids in mesh.node_sets.items():
        new_ids = new.node_sets[name]
        assert np.array_equal(new_ids[new_ids < n], ids)
        assert np.array_equal(np.sort(new_ids[new_ids >= n]), twin_of[ids[np.isin(ids, originals)]])
    return a_minus


# --- local faces -------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("cell_type", ["hexahedron", "tetra"])
def test_local_faces_point_outward(cell_type):
    rng = np.random.default_rng(3)
    if cell_type == "hexahedron":
        X = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0, 0, 1], [1, 0, 1], [1, 1, 1], [0, 1, 1]], float)
    else:
        X = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], float)
    X = X + 0.1 * rng.standard_normal(X.shape)  # a distorted element, still of positive volume
    assert volumes(Mesh(X, cell_type, np.arange(len(X))[None], [0], ["a"]))[0] > 0
    faces = X[LOCAL_FACES[cell_type]]
    a = area_vectors(faces)
    outward = faces.mean(axis=1) - X.mean(axis=0)
    assert np.all(np.einsum("fi,fi->f", a, outward) > 0)
    assert np.allclose(a.sum(axis=0), 0.0, atol=1e-12)  # a closed surface (exact for the hex's face bivectors)
    # every node appears in the faces as often as it has neighbours on the element's surface
    assert np.array_equal(np.bincount(LOCAL_FACES[cell_type].ravel()), np.full(len(X), 3))


def test_local_faces_point_outward_in_box_meshes(beam):
    X = beam.points[beam.cells[:, LOCAL_FACES[beam.cell_type]]]  # (m, nf, nv, 3)
    a = area_vectors(X.reshape(-1, *X.shape[2:])).reshape(*X.shape[:2], 3)
    outward = X.mean(axis=2) - centroids(beam)[:, None, :]
    assert np.all(np.einsum("mfi,mfi->mf", a, outward) > 0)


def testnodal_areas():
    rectangle = np.array([[[0, 0, 0], [2, 0, 0], [2, 1, 0], [0, 1, 0]]], float)
    assert np.allclose(nodal_areas(rectangle), 0.5)
    trapezoid = np.array([[[0, 0, 0], [2, 0, 0], [1, 1, 0], [0, 1, 0]]], float)
    # x = s (2 − t), y = t on the unit square: ∫ N_I (2 − t) ds dt = 5/12 at the bottom nodes, 1/3 at the top
    assert np.allclose(nodal_areas(trapezoid)[0], [5 / 12, 5 / 12, 1 / 3, 1 / 3], rtol=AREA_RTOL, atol=0)
    triangle = np.array([[[0, 0, 0], [3, 0, 0], [0, 2, 0]]], float)
    assert np.allclose(nodal_areas(triangle), 1.0)


# --- splitting ---------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("extent", ["embedded", "full_width"])
def test_delamination_between_top_and_middle_layer(beam, extent):
    y = (0.5, 1.5) if extent == "embedded" else (0.0, WIDTH)
    region = PlaneRegion.box(axis="z", value=Z_CRACK, x=(2.0, 6.0), y=y)
    new, crack = split_crack(beam, region, name="delam")
    assert crack.name == "delam"
    assert np.allclose(crack.normal, [0, 0, 1], rtol=0, atol=1e-15)
    x, yy, z = beam.points.T
    on_region = (np.abs(z - Z_CRACK) < COORD_TOL) & (x > 2 - COORD_TOL) & (x < 6 + COORD_TOL) \
        & (yy > y[0] - COORD_TOL) & (yy < y[1] + COORD_TOL)
    assert np.array_equal(crack.minus_nodes, np.flatnonzero(on_region))
    rim = on_region & ((np.abs(x - 2) < COORD_TOL) | (np.abs(x - 6) < COORD_TOL))
    if extent == "embedded":
        rim |= on_region & ((np.abs(yy - y[0]) < COORD_TOL) | (np.abs(yy - y[1]) < COORD_TOL))
        assert crack.mouth_nodes.size == 0
    else:  # the edges on the sides y = 0, W are mouth: split, except at the front corners
        side = on_region & ~rim & ((yy < COORD_TOL) | (yy > WIDTH - COORD_TOL))
        assert np.array_equal(crack.mouth_nodes, np.flatnonzero(side))
    assert np.array_equal(crack.front_nodes, np.flatnonzero(rim))

    above = centroids(beam)[:, 2] > Z_CRACK
    a_minus = check_split(beam, new, crack, above, region_area=4.0 * (y[1] - y[0]))
    # the '−' faces (of the elements below) face +n, the '+' faces −n
    unit = a_minus / np.linalg.norm(a_minus, axis=1, keepdims=True)
    assert np.allclose(unit, [0, 0, 1], rtol=0, atol=1e-12)
    if beam.cell_type == "tetra":
        # tetrahedra above the crack that touch it only at a node or along an edge are reconnected too
        touching = above & np.isin(beam.cells, crack.twins[:, 0]).any(axis=1)
        assert np.setdiff1d(np.flatnonzero(touching), crack.plus_face_elements).size > 0


def test_delamination_open_at_the_free_end(beam):
    """A delamination from x = 4 to the tip: its mouth at x = L is split, the front is only the line x = 4."""
    new, crack = split_crack(beam, PlaneRegion.box("z", Z_CRACK, x=(4.0, LENGTH)))
    x = beam.points[:, 0]
    assert crack.front_nodes.size == NY + 1
    assert np.allclose(x[crack.front_nodes], 4.0, rtol=0, atol=COORD_TOL)
    tip_mouth = crack.minus_nodes[np.abs(x[crack.minus_nodes] - LENGTH) < COORD_TOL]
    assert tip_mouth.size == NY + 1
    assert np.all(np.isin(tip_mouth, crack.twins[:, 0])) and np.all(np.isin(tip_mouth, crack.mouth_nodes))
    check_split(beam, new, crack, centroids(beam)[:, 2] > Z_CRACK, region_area=4.0 * WIDTH)
    # the tip set holds both sides of the open end
    assert np.all(np.isin(crack.twins[np.isin(crack.twins[:, 0], tip_mouth), 1], new.node_sets["tip"]))


def same_split(first, second):
    (mesh_a, crack_a), (mesh_b, crack_b) = first, second
    assert np.array_equal(mesh_a.points, mesh_b.points)
    assert np.array_equal(mesh_a.cells, mesh_b.cells)
    for field in dataclasses.fields(Crack):
        a, b = getattr(crack_a, field.name), getattr(crack_b, field.name)
        if isinstance(a, np.ndarray):
            assert np.allclose(a, b, rtol=1e-14, atol=0) if a.dtype.kind == "f" else np.array_equal(a, b), field.name
        else:
            assert a == b, field.name


def test_face_node_set_and_polygon_regions_match_the_plane(beam):
    box = PlaneRegion.box("z", Z_CRACK, x=(2.0, 6.0), y=(0.5, 1.5))
    reference = split_crack(beam, box)
    crack = reference[1]
    from_minus = FaceRegion(np.stack([crack.minus_face_elements, crack.minus_face_local], axis=1))
    from_plus = FaceRegion(np.stack([crack.plus_face_elements, crack.plus_face_local], axis=1))
    from_both = FaceRegion(np.concatenate([from_minus.faces, from_plus.faces[::-1]]))
    for region in (from_minus, from_plus, from_both):
        same_split(reference, split_crack(beam, region))
    with_set = dataclasses.replace(beam, node_sets={**beam.node_sets, "delamination": crack.minus_nodes})
    same_split(reference, split_crack(with_set, NodeSetRegion("delamination")))
    corners = [[2, 0.5, Z_CRACK], [6, 0.5, Z_CRACK], [6, 1.5, Z_CRACK], [2, 1.5, Z_CRACK]]
    same_split(reference, split_crack(beam, PlaneRegion([0, 0, Z_CRACK], [0, 0, 1], polygon=corners)))
    # the normal's sign chooses the sides: flipped, the elements below get the twins
    new, flipped = split_crack(beam, PlaneRegion([0, 0, Z_CRACK], [0, 0, -1], polygon=corners[::-1]))
    assert np.allclose(flipped.normal, [0, 0, -1])
    check_split(beam, new, flipped, centroids(beam)[:, 2] < Z_CRACK, region_area=4.0)
    new, flipped = split_crack(beam, FaceRegion(from_minus.faces, normal=(0, 0, -1)))
    check_split(beam, new, flipped, centroids(beam)[:, 2] < Z_CRACK, region_area=4.0)


def test_bent_face_region():
    """An L-shaped crack (along the interface, then up to the top surface) is oriented across its fold."""
    mesh = box_mesh(LENGTH, WIDTH, LAYERS, NX, NY)
    pairs, centre = all_faces(mesh)
    flat = (np.abs(centre[:, 2] - Z_CRACK) < COORD_TOL) & (centre[:, 0] > 2) & (centre[:, 0] < 4)
    riser = (np.abs(centre[:, 0] - 4.0) < COORD_TOL) & (centre[:, 2] > Z_CRACK)
    new, crack = split_crack(mesh, FaceRegion(pairs[flat | riser]))
    c = centroids(mesh)
    flap = (c[:, 2] > Z_CRACK) & (c[:, 0] > 2) & (c[:, 0] < 4)
    check_split(mesh, new, crack, flap, region_area=2 * WIDTH + 1 * WIDTH)
    # the mean outward normal of the '−' faces: +z under the flap (area 2W), −x from the riser's far side (area W)
    assert np.allclose(crack.normal, np.array([-1.0, 0.0, 2.0]) / np.sqrt(5.0), rtol=0, atol=1e-12)
    assert np.allclose(mesh.points[crack.front_nodes, 0], 2.0)


def test_split_mesh_builds_with_the_same_mass(beam, device):
    new, crack = split_crack(beam, PlaneRegion.box("z", Z_CRACK, x=(4.0, LENGTH)))
    kind = "hex8i" if beam.cell_type == "hexahedron" else "tet4"
    materials = {name: MATERIAL for name in beam.layer_names}
    intact = beam.to_builder(element=kind, materials=materials).finalize(device)
    builder = new.to_builder(element=kind, materials=materials)
    builder.fix("clamp")
    cracked = builder.finalize(device)
    assert cracked.node_count == beam.node_count + crack.twins.shape[0]
    assert cracked.total_mass() == pytest.approx(intact.total_mass(), rel=MASS_RTOL)
    assert cracked.total_mass() == pytest.approx(MATERIAL.rho * LENGTH * WIDTH * 3.0, rel=MASS_RTOL)
    assert np.all(cracked.mass_host[crack.twins[:, 1]] > 0)


# --- errors ------------------------------------------------------------------------------------------------------
def test_region_on_the_outer_surface(beam):
    with pytest.raises(MeshError, match="outer surface"):
        split_crack(beam, PlaneRegion.box("z", 0.0))
    pairs, centre = all_faces(beam)
    with pytest.raises(MeshError, match=r"outer surface.*element \d+ face \d+ at"):
        split_crack(beam, FaceRegion(pairs[np.abs(centre[:, 0] - LENGTH) < COORD_TOL][:1]))


def test_region_that_touches_nothing(beam):
    with pytest.raises(MeshError, match=r"touches nothing.*z = 2 and z = 3.*z = 2 \(interface_middle_top\)"):
        split_crack(beam, PlaneRegion.box("z", 2.4))
    with pytest.raises(MeshError, match=r"touches nothing.*none has its centroid inside"):
        split_crack(beam, PlaneRegion.box("z", Z_CRACK, x=(20.0, 30.0)))
    with pytest.raises(MeshError, match="holds all the nodes of no element face"):
        split_crack(beam, NodeSetRegion("tip_top_centre"))


def test_region_that_cuts_the_body_apart(beam):
    cut = PlaneRegion.box("x", 4.0)  # the whole cross-section
    with pytest.raises(MeshError, match=r"cut the body into 2 separate pieces \(it has 1\)"):
        split_crack(beam, cut)
    new, crack = split_crack(beam, cut, allow_separation=True)
    assert crack.front_nodes.size == 0
    assert crack.twins.shape[0] == (NY + 1) * (sum(layer.elements for layer in LAYERS) + 1)
    check_split(beam, new, crack, centroids(beam)[:, 0] > 4.0, region_area=WIDTH * 3.0)
    assert np.intersect1d(new.cells[centroids(beam)[:, 0] < 4.0], new.cells[centroids(beam)[:, 0] > 4.0]).size == 0
    # the top layer cut off over its full length by a delamination of the whole interface
    with pytest.raises(MeshError, match="separate pieces"):
        split_crack(beam, NodeSetRegion("interface_middle_top"))


def test_bad_regions():
    mesh = box_mesh(LENGTH, WIDTH, LAYERS, NX, NY)
    with pytest.raises(MeshError, match=r"out of range.*0\.\.5"):
        split_crack(mesh, FaceRegion([[0, 6]]))
    with pytest.raises(MeshError, match=r"out of range.*element ids run 0\.\.127"):
        split_crack(mesh, FaceRegion([[mesh.element_count, 0]]))
    with pytest.raises(MeshError, match="no node set 'nope'"):
        split_crack(mesh, NodeSetRegion("nope"))
    with pytest.raises(MeshError, match="not both"):
        PlaneRegion([0, 0, 0], [0, 0, 1], polygon=[[0, 0, 0], [1, 0, 0], [0, 1, 0]], rectangle=((0, 1), (0, 1)))
    with pytest.raises(MeshError, match="off the plane"):
        PlaneRegion([0, 0, 0], [0, 0, 1], polygon=[[0, 0, 0], [1, 0, 0], [0, 1, 0.5]])
    with pytest.raises(MeshError, match="bound only x and y"):
        PlaneRegion.box("z", 1.0, z=(0, 1))
    pairs, centre = all_faces(mesh)
    one = pairs[(np.abs(centre[:, 2] - Z_CRACK) < COORD_TOL) & (np.linalg.norm(centre[:, :2] - [3.5, 0.75], axis=1)
                                                               < COORD_TOL)]
    with pytest.raises(MeshError, match="no node lies strictly inside"):
        split_crack(mesh, FaceRegion(one))
    # a fin: the interface faces meet the faces of a vertical plane along an edge in their middle
    flat = (np.abs(centre[:, 2] - Z_CRACK) < COORD_TOL) & (centre[:, 0] > 2) & (centre[:, 0] < 6)
    fin = (np.abs(centre[:, 0] - 4.0) < COORD_TOL) & (centre[:, 2] > Z_CRACK)
    with pytest.raises(MeshError, match="T-junctions"):
        split_crack(mesh, FaceRegion(pairs[flat | fin]))
    new, _ = split_crack(mesh, PlaneRegion.box("z", Z_CRACK, x=(2.0, 6.0)))
    with pytest.raises(MeshError, match="already has node set"):
        split_crack(new, PlaneRegion.box("z", 1.0, x=(2.0, 6.0)))
    # the faces of a crack are on the outer surface of the split mesh
    with pytest.raises(MeshError, match="outer surface"):
        split_crack(new, PlaneRegion.box("z", Z_CRACK, x=(2.0, 6.0)), name="again")


def test_two_cracks_in_turn():
    mesh = box_mesh(LENGTH, WIDTH, LAYERS, NX, NY)
    once, first = split_crack(mesh, PlaneRegion.box("z", Z_CRACK, x=(4.0, LENGTH)), name="upper")
    twice, second = split_crack(once, PlaneRegion.box("z", 1.0, x=(1.0, 5.0), y=(0.5, 1.5)), name="lower")
    assert twice.node_count == mesh.node_count + first.twins.shape[0] + second.twins.shape[0]
    assert second.twins[0, 1] == once.node_count
    assert volumes(twice).sum() == pytest.approx(LENGTH * WIDTH * 3.0, rel=AREA_RTOL)
    assert {"upper_plus", "upper_minus", "upper_front", "lower_plus", "lower_minus", "lower_front"} \
        <= set(twice.node_sets)
