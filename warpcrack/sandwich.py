"""Parametric layered (sandwich) cantilever with a delamination between two adjacent layers (PHYSICS §1: the
method study's scene).

The beam runs along x from the clamp (x = 0) to the free end (x = length), the layers stack along z from the
bottom. The mesh is structured hexahedra from gmsh (``warpcrack.mesh.box_mesh``) with node lines at the
delamination's ends, then split along the delaminated part of the interface (``warpcrack.crack.split_crack``).

Node sets, besides those of ``box_mesh`` (clamp, tip, faces, interfaces) and of the crack (``delamination_plus``,
``delamination_minus``, ``delamination_front``):

- ``load_point``: the node at the free end on the top face, mid-width (where the pulse strikes);
- ``sensor_tip``: the node at the free end on the bottom face, mid-width (the accelerometer);
- ``sensor_mid``: bottom face, mid-length, mid-width;
- ``sensor_delamination``: top face above the middle of the delamination, mid-width;
- ``delamination_points``: '−'-face nodes at a quarter, half and three quarters of the delamination's length,
  mid-width, whose crack opening and sliding a run records (``crack.csv``).
"""

from __future__ import annotations

import dataclasses
import logging
import math

import numpy as np

from .crack import PlaneRegion, split_crack
from .materials import axial_modulus
from .mesh import Mesh, MeshError, box_mesh

__all__ = ["Delamination", "sandwich_beam", "SandwichBeam", "section_properties", "euler_bernoulli_frequencies"]

log = logging.getLogger(__name__)


@dataclasses.dataclass(frozen=True)
class Delamination:
    """A delamination on the interface between two adjacent layers.

    Attributes:
        start: Distance of its near end from the clamp [m].
        length: Its length along the beam [m].
        interface: Index k of the interface between layer k and k+1 (from the bottom); None: the top one
            (between the top and middle layers).
        width_fraction: Fraction of the width it covers, centred (1: the whole width).
    """

    start: float
    length: float
    interface: int | None = None
    width_fraction: float = 1.0


@dataclasses.dataclass
class SandwichBeam:
    """A generated beam: its mesh, the crack (None if intact) and the geometry it was made from."""

    mesh: Mesh
    crack: object | None
    length: float
    width: float
    layers: list
    delamination: Delamination | None


def _segments(total, cuts, count, name):
    """Uniform-ish segments between sorted cut positions, ``count`` elements in all, ≥ 1 per segment."""
    edges = [0.0] + sorted(cuts) + [total]
    lengths = np.diff(edges)
    if np.any(lengths <= 1e-12 * total):
        raise MeshError(f"sandwich_beam: the delamination {name} ends coincide with each other or with the beam ends "
                        f"({edges}); move or shorten it.")
    counts = np.maximum(1, np.round(count * lengths / total)).astype(int)
    return [(float(a), int(b)) for a, b in zip(lengths, counts)]


def sandwich_beam(length: float, width: float, layers, nx: int, ny: int, delamination: Delamination | None = None,
                  element_shape: str = "hexahedron") -> SandwichBeam:
    """Mesh a layered cantilever, optionally with a delamination.

    Args:
        length, width: Beam length (x) and width (y) [m].
        layers: ``Layer`` objects from the bottom up (thickness, element count, name, material).
        nx, ny: Target element counts along x and y (adjusted by a few so that node lines fall on the
            delamination's ends and edges).
        delamination: Where the layers are separated, or None for the intact beam.
        element_shape: 'hexahedron' or 'tetra'.
    """
    layers = list(layers)
    if len(layers) < 2 and delamination is not None:
        raise MeshError("sandwich_beam: a delamination needs at least two layers.")
    x_cuts, y_cuts = [], []
    if delamination is not None:
        d = delamination
        if not (np.isfinite(d.start) and np.isfinite(d.length)) or d.start < 0 or d.length <= 0 \
                or d.start + d.length > length * (1 + 1e-12):
            raise MeshError(f"sandwich_beam: delamination from x = {d.start} m over {d.length} m does not fit in the "
                            f"beam [0, {length}] m; give 0 ≤ start and start + length ≤ length, length > 0.")
        if not (0 < d.width_fraction <= 1):
            raise MeshError(f"sandwich_beam: delamination width_fraction = {d.width_fraction}; give 0 < f ≤ 1.")
        k = len(layers) - 2 if d.interface is None else int(d.interface)
        if not 0 <= k < len(layers) - 1:
            raise MeshError(f"sandwich_beam: delamination interface {k} does not exist; interfaces are 0 (between "
                            f"'{layers[0].name}' and '{layers[1].name}') to {len(layers) - 2}.")
        x_cuts = [c for c in (d.start, d.start + d.length) if 1e-12 * length < c < length * (1 - 1e-12)]
        if d.width_fraction < 1:
            y0 = 0.5 * width * (1 - d.width_fraction)
            y_cuts = [y0, width - y0]
    mesh = box_mesh(length, width, layers, _segments(length, x_cuts, nx, "length"),
                    _segments(width, y_cuts, ny, "width"), element_shape=element_shape)
    crack = None
    if delamination is not None:
        z = sum(layer.thickness for layer in layers[: k + 1])
        y0 = 0.5 * width * (1 - d.width_fraction)
        region = PlaneRegion.box(axis="z", value=z, x=(d.start, d.start + d.length), y=(y0, width - y0))
        mesh, crack = split_crack(mesh, region, name="delamination")
        log.info("delamination: %d face pairs, %d split nodes, %d front nodes", crack.plus_faces.shape[0],
                 crack.twins.shape[0], crack.front_nodes.size)
    _add_sensor_sets(mesh, length, width, sum(layer.thickness for layer in layers), delamination)
    return SandwichBeam(mesh, crack, length, width, layers, delamination)


def _nearest(points, target, among=None):
    ids = np.arange(points.shape[0]) if among is None else np.asarray(among)
    return ids[np.argmin(np.linalg.norm(points[ids] - np.asarray(target), axis=1))]


def _add_sensor_sets(mesh: Mesh, length, width, height, delamination) -> None:
    p = mesh.points
    original = np.arange(p.shape[0])
    if "delamination_plus" in mesh.node_sets:  # prefer the body's own nodes over crack twins at equal positions
        twins = np.setdiff1d(mesh.node_sets["delamination_plus"], mesh.node_sets.get("delamination_minus", []))
        original = np.setdiff1d(original, twins)
    mesh.node_sets["load_point"] = np.array([_nearest(p, (length, 0.5 * width, height), original)])
    mesh.node_sets["sensor_tip"] = np.array([_nearest(p, (length, 0.5 * width, 0.0), original)])
    mesh.node_sets["sensor_mid"] = np.array([_nearest(p, (0.5 * length, 0.5 * width, 0.0), original)])
    if delamination is not None:
        x = delamination.start + 0.5 * delamination.length
        mesh.node_sets["sensor_delamination"] = np.array([_nearest(p, (x, 0.5 * width, height), original)])
        minus = mesh.node_sets.get("delamination_minus")
        front = mesh.node_sets.get("delamination_front", [])
        if minus is not None:
            inner = np.setdiff1d(minus, front)
            if inner.size:
                z = p[inner[0], 2]
                picks = {_nearest(p, (delamination.start + f * delamination.length, 0.5 * width, z), inner)
                         for f in (0.25, 0.5, 0.75)}
                mesh.node_sets["delamination_points"] = np.array(sorted(picks))


def section_properties(width: float, layers) -> dict:
    """VERIFICATION rung 9: EI_eff = Σ E_i (b h_i³/12 + b h_i (z_i − z̄)²), z̄ = Σ E_i A_i z_i / Σ E_i A_i,
    ρA = Σ ρ_i b h_i, with each layer's axial modulus (E, or E1 of a ply along the beam)."""
    z0, EA, EAz, rhoA, parts = 0.0, 0.0, 0.0, 0.0, []
    for layer in layers:
        E = axial_modulus(layer.material)
        h = layer.thickness
        zc = z0 + 0.5 * h
        parts.append((E, h, zc))
        EA += E * width * h
        EAz += E * width * h * zc
        rhoA += layer.material.rho * width * h
        z0 += h
    zbar = EAz / EA
    EI = sum(E * (width * h**3 / 12 + width * h * (zc - zbar) ** 2) for E, h, zc in parts)
    return {"EI": EI, "rhoA": rhoA, "z_neutral": zbar, "EA": EA}


def euler_bernoulli_frequencies(length, width, layers, modes=2) -> list[float]:
    """Cantilever frequencies [Hz] of the layered section as an Euler–Bernoulli beam (no core shear)."""
    p = section_properties(width, layers)
    roots = (1.875104, 4.694091, 7.854757, 10.995541)[:modes]
    return [r**2 / (2 * math.pi * length**2) * math.sqrt(p["EI"] / p["rhoA"]) for r in roots]
