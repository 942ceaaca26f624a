"""Off-screen renders and animations of a run directory's field frames (ARCHITECTURE §2.5, "Outputs").

A run directory holds ``fields.pvd``, a ParaView collection whose ``DataSet`` entries point (relative to the run
directory) at ``fields/frame_XXXXX.vtu``: the whole mesh at one time, reference coordinates as points, point data
``displacement`` (n, 3) [m], ``velocity`` (n, 3) [m/s], optionally ``crack_opening`` (n,) [m], and cell data
``layer``. This module turns those frames into engineering figures:

- ``read_frames`` and ``most_open_frame`` find the frames;
- ``render_deformed`` draws one frame warped by an exaggerated displacement, coloured by a field, over a grey outline
  of the undeformed shape, with a scalar bar and the time and exaggeration factor stated;
- ``render_animation`` writes a GIF and/or MP4 of the frames with one scale and one colour range throughout;
- ``image_stats`` and ``is_informative`` test a PNG for the project's rule that a blank or single-coloured image is a
  bug.

pyvista, imageio and meshio are imported inside the functions that need them, so ``import warpcrack`` stays free of
them.
"""

from __future__ import annotations

import contextlib
import logging
import math
import os
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np

logger = logging.getLogger(__name__)

__all__ = [
    "RenderError", "read_frames", "most_open_frame", "render_deformed", "render_animation", "image_stats",
    "is_informative",
]

#: Fraction of the mesh's largest extent that the largest displacement spans when the scale is automatic.
AUTO_DEFORMATION_FRACTION = 0.08

#: Camera views: (direction of projection, view-up). ``iso`` is a 3/4 view from +x, −y, +z with x running to the
#: right; ``xz`` looks along +y from the −y side (x right, z up: the beam side view); ``xy`` looks down −z.
VIEWS = {
    "iso": ((-1.0, 1.5, -1.0), (0.0, 0.0, 1.0)),
    "xz": ((0.0, 1.0, 0.0), (0.0, 0.0, 1.0)),
    "xy": ((0.0, 0.0, -1.0), (0.0, 1.0, 0.0)),
}

# Normalised viewport rectangle (x0, x1, y0, y1) the mesh is fitted into: the title sits above it, the scalar bar to
# its right.
_DATA_RECT = (0.03, 0.83, 0.05, 0.80)
_BACKGROUND = "white"
_OUTLINE_COLOR = "#8c8c8c"
_EDGE_COLOR = "#303030"
_BELOW_COLOR = "#d9d9d9"
_SCALARS = "_render_field"


class RenderError(RuntimeError):
    """A run directory, frame or image cannot be rendered as asked."""


@dataclass(frozen=True)
class _FieldSpec:
    """How a field is shown.

    Attributes:
        name: Field name as asked (a point or cell array of the frames).
        label: Scalar-bar label, e.g. ``"displacement"`` (no ``|``: VTK then hands the text to matplotlib's
            mathtext, which changes the font and raises letters).
        unit: SI unit, e.g. ``"m"``; empty when unknown.
        cmap: Matplotlib colour-map name.
        zero_distinct: Values at or below zero get a grey "below range" colour (crack opening: closed faces and
            nodes off the crack stand apart from a small opening).
    """

    name: str
    label: str
    unit: str
    cmap: str
    zero_distinct: bool = False

    @property
    def bar_title(self) -> str:
        """Scalar-bar title with the unit."""
        # Parentheses, not brackets: VTK's embedded Arial draws "[" and "]" as "(" and ")" anyway.
        return f"{self.label} ({self.unit})" if self.unit else self.label


_KNOWN_FIELDS = {
    "displacement": _FieldSpec("displacement", "displacement", "m", "viridis"),
    "velocity": _FieldSpec("velocity", "velocity", "m/s", "viridis"),
    "crack_opening": _FieldSpec("crack_opening", "crack opening", "m", "plasma", zero_distinct=True),
}

_FIELD_TITLES = {
    "displacement": "Displacement magnitude",
    "velocity": "Velocity magnitude",
    "crack_opening": "Crack opening (normal gap)",
}


# ----------------------------------------------------------------------------------------------------------------
# Run directories


def _pvd_path(run_dir) -> Path:
    path = Path(run_dir)
    if path.is_file() and path.suffix.lower() == ".pvd":
        return path
    if not path.exists():
        raise RenderError(f"run directory {str(path)!r} does not exist; give the directory a run wrote its field "
                          "frames to (it holds fields.pvd).")
    if not path.is_dir():
        raise RenderError(f"{str(path)!r} is neither a run directory nor a .pvd file.")
    pvd = path / "fields.pvd"
    if not pvd.is_file():
        present = sorted(p.name for p in path.iterdir())[:10]
        raise RenderError(f"no fields.pvd in {str(path)!r} (it holds {present}); was the run written with field "
                          "output enabled?")
    return pvd


def _parse_pvd(pvd: Path) -> list[tuple[float, str]]:
    try:
        root = ET.parse(pvd).getroot()
    except (ET.ParseError, OSError) as exc:
        raise RenderError(f"{pvd}: not a readable ParaView collection ({exc}).") from exc
    frames = []
    for i, dataset in enumerate(root.iter("DataSet")):
        file = dataset.get("file")
        if file is None:
            raise RenderError(f"{pvd}: DataSet entry {i} has no 'file' attribute.")
        try:
            time = float(dataset.get("timestep", i))
        except ValueError as exc:
            raise RenderError(f"{pvd}: DataSet entry {i} ({file}) has timestep {dataset.get('timestep')!r}, "
                              "not a number.") from exc
        frames.append((time, str((pvd.parent / file).resolve())))
    return frames


def read_frames(run_dir) -> list[tuple[float, str]]:
    """The field frames of a run, in time order.

    Args:
        run_dir: The run directory (holding ``fields.pvd``) or the ``.pvd`` file itself.

    Returns:
        ``(time [s], absolute path of the frame's .vtu)`` per frame, sorted by time (stable for equal times).

    Raises:
        RenderError: The directory does not exist, has no ``fields.pvd``, the collection is unreadable or empty, or
            it lists files that are missing.
    """
    pvd = _pvd_path(run_dir)
    frames = _parse_pvd(pvd)
    if not frames:
        raise RenderError(f"{pvd} lists no DataSet frames; the run wrote no field output.")
    missing = [path for _, path in frames if not os.path.isfile(path)]
    if missing:
        shown = ", ".join(missing[:3]) + (f" and {len(missing) - 3} more" if len(missing) > 3 else "")
        raise RenderError(f"{pvd} lists {len(missing)} of {len(frames)} frame files that are missing: {shown}.")
    frames.sort(key=lambda frame: frame[0])
    return frames


def _read_grid(path: str):
    import pyvista as pv

    try:
        with _quiet_vtk():
            grid = pv.read(path)
    except Exception as exc:  # noqa: BLE001 - VTK/pyvista raise many types; all mean "cannot read".
        raise RenderError(f"cannot read frame {path!r}: {exc}") from exc
    if grid.n_points == 0:
        raise RenderError(f"frame {path!r} has no points.")
    return grid


def most_open_frame(run_dir) -> int:
    """Index (into ``read_frames``) of the frame where the crack is most open.

    The frame with the largest ``max(crack_opening)``; if no frame has a ``crack_opening`` array, the frame with the
    largest ``max |displacement|``. Ties go to the earliest frame.

    Args:
        run_dir: The run directory (holding ``fields.pvd``) or the ``.pvd`` file.

    Returns:
        The frame index.

    Raises:
        RenderError: As ``read_frames``; or no frame has ``crack_opening`` nor ``displacement``.
    """
    frames = read_frames(run_dir)
    openings = np.full(len(frames), -np.inf)
    displacements = np.full(len(frames), -np.inf)
    for i, (_, path) in enumerate(frames):
        grid = _read_grid(path)
        if "crack_opening" in grid.point_data:
            opening = np.asarray(grid.point_data["crack_opening"], dtype=float)
            openings[i] = np.nanmax(opening) if opening.size else -np.inf
        if "displacement" in grid.point_data:
            displacements[i] = np.nanmax(_magnitude(grid.point_data["displacement"]))
    if np.isfinite(openings).any():
        return int(np.argmax(openings))
    if np.isfinite(displacements).any():
        return int(np.argmax(displacements))
    raise RenderError(f"no frame of {str(run_dir)!r} has a 'crack_opening' or 'displacement' point array.")


# ----------------------------------------------------------------------------------------------------------------
# Fields and scales


def _magnitude(array) -> np.ndarray:
    array = np.asarray(array, dtype=float)
    return np.linalg.norm(array, axis=1) if array.ndim == 2 else np.abs(array)


def _field_spec(field: str) -> _FieldSpec:
    if not isinstance(field, str) or not field:
        raise RenderError(f"field = {field!r}; give 'displacement', 'velocity', 'crack_opening' or another array "
                          "name of the frames.")
    return _KNOWN_FIELDS.get(field, _FieldSpec(field, field, "", "viridis"))


def _field_values(grid, field: str, where: str) -> tuple[np.ndarray, str]:
    """The scalar shown for ``field`` on ``grid``: (values, "point" | "cell").

    Vectors are shown by their magnitude. ``displacement``, ``velocity`` and ``crack_opening`` missing from a frame
    read as zero (a frame before the crack opens, or a run without crack output); other names must exist.
    """
    if field in grid.point_data:
        values = np.asarray(grid.point_data[field], dtype=float)
        return (np.linalg.norm(values, axis=1) if values.ndim == 2 else values.reshape(-1)), "point"
    if field in grid.cell_data:
        values = np.asarray(grid.cell_data[field], dtype=float)
        return (np.linalg.norm(values, axis=1) if values.ndim == 2 else values.reshape(-1)), "cell"
    if field in _KNOWN_FIELDS:
        if field != "crack_opening":
            logger.warning("%s has no %r array; showing it as zero.", where, field)
        return np.zeros(grid.n_points), "point"
    raise RenderError(f"{where} has no array {field!r}; point arrays: {list(grid.point_data.keys())}, cell arrays: "
                      f"{list(grid.cell_data.keys())}.")


def _displacement(grid, where: str) -> np.ndarray:
    if "displacement" not in grid.point_data:
        logger.warning("%s has no 'displacement' array; drawing the undeformed shape.", where)
        return np.zeros((grid.n_points, 3))
    u = np.asarray(grid.point_data["displacement"], dtype=float)
    if u.shape != (grid.n_points, 3):
        raise RenderError(f"{where}: 'displacement' has shape {u.shape}; expected ({grid.n_points}, 3).")
    return u


def _largest_extent(points: np.ndarray) -> float:
    return float(np.max(points.max(axis=0) - points.min(axis=0))) if len(points) else 0.0


def _auto_scale(u_max: float, extent: float) -> float:
    """Deformation scale that makes ``u_max`` span ``AUTO_DEFORMATION_FRACTION`` of ``extent``, to 2 significant
    figures so that the stated factor reads cleanly; 1 when there is no displacement."""
    if not (u_max > 0.0 and math.isfinite(u_max)) or extent <= 0.0:
        return 1.0
    raw = AUTO_DEFORMATION_FRACTION * extent / u_max
    return float(f"{raw:.2g}")


def _check_scale(scale) -> float:
    try:
        value = float(scale)
    except (TypeError, ValueError) as exc:
        raise RenderError(f"scale = {scale!r}; give a non-negative number or None (automatic).") from exc
    if not (value >= 0.0 and math.isfinite(value)):
        raise RenderError(f"scale = {scale!r}; give a non-negative finite number or None (automatic).")
    return value


def _color_limits(spec: _FieldSpec, vmin: float, vmax: float, clim=None) -> tuple[float, float]:
    if clim is not None:
        try:
            lo, hi = (float(c) for c in clim)
        except (TypeError, ValueError) as exc:
            raise RenderError(f"clim = {clim!r}; give (min, max).") from exc
        if not hi > lo:
            raise RenderError(f"clim = {clim!r}; the maximum must exceed the minimum.")
        return lo, hi
    if spec.zero_distinct or spec.name in ("displacement", "velocity"):
        vmin = 0.0  # magnitudes and gaps start from zero
    if not math.isfinite(vmin) or not math.isfinite(vmax):
        raise RenderError(f"field {spec.name!r} has non-finite values (NaN or inf); the run likely diverged.")
    if vmax <= vmin:
        # A uniform field: any non-empty range draws it in the colour map's lowest colour.
        return vmin, vmin + (abs(vmin) if vmin else 1.0)
    return vmin, vmax


def _format_scale(scale: float, u_max: float) -> str:
    if u_max == 0.0:
        return "undeformed (u = 0)"
    if scale == 0.0:
        return "undeformed (scale 0)"
    if scale == 1.0:
        return "deformation ×1 (true scale)"
    return f"deformation ×{scale:.3g}" if scale < 1e5 else f"deformation ×{scale:.2e}"


def _time_unit(reference: float) -> tuple[str, float]:
    reference = abs(reference)
    if reference == 0.0 or reference >= 1.0:
        return "s", 1.0
    if reference >= 1e-3:
        return "ms", 1e3
    return "µs", 1e6


def _format_time(time: float, reference: float | None = None) -> str:
    unit, factor = _time_unit(time if reference is None else reference)
    return f"t = {time * factor:.4g} {unit}"


def _time_from_pvd(vtu_path: Path) -> float | None:
    """The time a run directory's ``fields.pvd`` gives the frame ``vtu_path``, or None."""
    target = str(vtu_path.resolve())
    for pvd in (vtu_path.parent.parent / "fields.pvd", vtu_path.parent / "fields.pvd"):
        if pvd.is_file():
            with contextlib.suppress(RenderError):
                for time, path in _parse_pvd(pvd):
                    if path == target:
                        return time
    return None


def _time_from_field_data(grid) -> float | None:
    for key in ("time", "TimeValue", "TIME"):
        if key in grid.field_data:
            with contextlib.suppress(TypeError, ValueError, IndexError):
                return float(np.asarray(grid.field_data[key]).reshape(-1)[0])
    return None


# ----------------------------------------------------------------------------------------------------------------
# Scene


@contextlib.contextmanager
def _quiet_vtk():
    """Silence VTK's logger below errors (the off-screen 'bad X server connection' warning), then restore it."""
    import pyvista as pv

    with pv.vtk_verbosity("error"):
        yield


def _as_grid(source):
    """A pyvista dataset from a VTU path, a pyvista dataset or a meshio mesh; and the source path (or None)."""
    import pyvista as pv

    if isinstance(source, (str, os.PathLike)):
        path = Path(source)
        if path.is_dir():
            raise RenderError(f"{str(path)!r} is a directory; give one frame's .vtu (see read_frames and "
                              "most_open_frame).")
        if not path.is_file():
            raise RenderError(f"frame file {str(path)!r} does not exist.")
        return _read_grid(str(path)), path
    if isinstance(source, pv.DataSet):
        return source, None
    if type(source).__module__.split(".")[0] == "meshio":
        return pv.from_meshio(source), None
    raise RenderError(f"source is a {type(source).__name__}; give a .vtu path, a pyvista dataset or a meshio mesh.")


def _surface(grid):
    """The boundary surface of ``grid`` with the ids of its points and cells in ``grid``.

    ``dataset_surface`` (vtkDataSetSurfaceFilter) keeps coincident points apart, so the two faces of a crack stay
    separate surfaces that open when warped; pyvista's ``geometry`` algorithm merges points and would glue them.
    """
    surface = grid.extract_surface(pass_pointid=True, pass_cellid=True, algorithm="dataset_surface")
    if surface.n_points == 0:
        raise RenderError("the mesh has no boundary surface to draw (no 3D or 2D cells).")
    point_ids = np.asarray(surface.point_data["vtkOriginalPointIds"], dtype=np.int64)
    cell_ids = np.asarray(surface.cell_data["vtkOriginalCellIds"], dtype=np.int64)
    return surface, point_ids, cell_ids


def _outline(surface):
    """Feature edges (creases, boundaries) of the undeformed surface: the thin grey reference shape."""
    edges = surface.extract_feature_edges(feature_angle=30.0, boundary_edges=True, non_manifold_edges=False,
                                          feature_edges=True, manifold_edges=False)
    return edges if edges.n_points else surface.outline()


def _camera_basis(view: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    if view not in VIEWS:
        raise RenderError(f"view = {view!r}; choose one of {sorted(VIEWS)}.")
    direction, up = (np.asarray(v, dtype=float) for v in VIEWS[view])
    direction /= np.linalg.norm(direction)
    up = up - direction * (up @ direction)
    up /= np.linalg.norm(up)
    right = np.cross(direction, up)
    return direction, up, right


def _projected_range(points: np.ndarray, view: str) -> np.ndarray:
    """[[r_min, r_max], [u_min, u_max], [d_min, d_max]] of ``points`` along the view's right, up and depth axes."""
    direction, up, right = _camera_basis(view)
    coords = points @ np.stack([right, up, direction], axis=1)
    return np.stack([coords.min(axis=0), coords.max(axis=0)], axis=1)


def _fit_camera(plotter, ranges: np.ndarray, view: str, window_size, zoom: float | None) -> None:
    """Parallel projection that fits ``ranges`` (from ``_projected_range``) into ``_DATA_RECT`` of the window.

    pyvista's ``reset_camera`` fits the whole window, under the title and scalar bar; fitting by hand keeps the
    mesh clear of both and keeps one camera for every frame of an animation.
    """
    direction, up, right = _camera_basis(view)
    width_px, height_px = window_size
    aspect = width_px / height_px
    x0, x1, y0, y1 = _DATA_RECT
    (r_lo, r_hi), (u_lo, u_hi), (d_lo, d_hi) = ranges
    size = max(r_hi - r_lo, u_hi - u_lo, d_hi - d_lo, 1e-30)
    r_span = max(r_hi - r_lo, 1e-9 * size)
    u_span = max(u_hi - u_lo, 1e-9 * size)
    # Half the visible height in world units: the larger of what the width and the height need.
    half_height = max(r_span / ((x1 - x0) * 2.0 * aspect), u_span / ((y1 - y0) * 2.0))
    if zoom is not None:
        if not (float(zoom) > 0.0):
            raise RenderError(f"zoom = {zoom!r}; give a positive factor (2 = twice as large).")
        half_height /= float(zoom)
    # Put the data's centre at the rectangle's centre rather than the window's.
    r_focal = 0.5 * (r_lo + r_hi) - (0.5 * (x0 + x1) - 0.5) * 2.0 * half_height * aspect
    u_focal = 0.5 * (u_lo + u_hi) - (0.5 * (y0 + y1) - 0.5) * 2.0 * half_height
    d_mid = 0.5 * (d_lo + d_hi)
    focal = r_focal * right + u_focal * up + d_mid * direction
    distance = 4.0 * size
    camera = plotter.camera
    camera.parallel_projection = True
    camera.focal_point = tuple(focal)
    camera.position = tuple(focal - distance * direction)
    camera.up = tuple(up)
    camera.parallel_scale = half_height
    plotter.renderer.ResetCameraClippingRange()


@dataclass
class _Scene:
    """A plotter with the deformed surface, the undeformed outline, the scalar bar and the annotation."""

    plotter: object
    surface: object
    text: object
    association: str
    zero_value: float | None = None


def _build_scene(surface, outline, spec: _FieldSpec, association: str, clim, *, window_size, show_edges: bool,
                 font_scale: float) -> _Scene:
    import pyvista as pv

    with _quiet_vtk():
        plotter = pv.Plotter(off_screen=True, window_size=[int(window_size[0]), int(window_size[1])])
    plotter.set_background(_BACKGROUND)
    lo, hi = clim
    # Zero (closed faces, nodes off the crack) shows in grey: ``_set_frame`` moves values <= 0 just below the range.
    below_color = _BELOW_COLOR if spec.zero_distinct else None
    zero_value = lo - 1e-3 * (hi - lo) if spec.zero_distinct else None
    title_size = max(8, int(round(17 * font_scale)))
    label_size = max(8, int(round(15 * font_scale)))
    scalar_bar_args = {
        "title": spec.bar_title, "vertical": True, "position_x": 0.875, "position_y": 0.10, "width": 0.045,
        "height": 0.68, "color": "black", "title_font_size": title_size, "label_font_size": label_size,
        "fmt": "%.2e", "n_labels": 5, "font_family": "arial",
    }
    if below_color is not None:
        scalar_bar_args["below_label"] = "closed"
    plotter.add_mesh(
        surface, scalars=_SCALARS, preference=association, clim=(lo, hi), cmap=spec.cmap, below_color=below_color,
        show_edges=show_edges, edge_color=_EDGE_COLOR, line_width=0.6, edge_opacity=0.55, lighting=True,
        ambient=0.25, diffuse=0.75, specular=0.0, smooth_shading=False, scalar_bar_args=scalar_bar_args,
        reset_camera=False)
    # Room between the title and the top label, which VTK centres on the bar's end.
    plotter.scalar_bar.SetVerticalTitleSeparation(int(round(10 * font_scale)))
    plotter.add_mesh(outline, color=_OUTLINE_COLOR, line_width=1.5, lighting=False, reset_camera=False,
                     pickable=False)
    text = plotter.add_text(" ", position=(0.012, 0.975), viewport=True, font_size=max(8, int(round(14 * font_scale))),
                            color="black", font="arial")
    text.GetTextProperty().SetVerticalJustificationToTop()
    plotter.enable_anti_aliasing("msaa")
    return _Scene(plotter, surface, text, association, zero_value)


def _set_frame(scene: _Scene, reference_points: np.ndarray, displacement: np.ndarray, scale: float,
               values: np.ndarray, text: str) -> None:
    surface = scene.surface
    surface.points = reference_points + scale * displacement
    if scene.zero_value is not None:
        values = np.where(values > 0.0, values, scene.zero_value)
    arrays = surface.point_data if scene.association == "point" else surface.cell_data
    arrays[_SCALARS] = values  # replaces the array the mapper colours by, same name and association
    surface.Modified()
    scene.text.input = text


def _annotation(title: str, time: float | None, time_reference: float | None, scale: float, u_max: float,
                extra: str = "") -> str:
    parts = [_format_time(time, time_reference)] if time is not None else []
    parts.append(_format_scale(scale, u_max))
    if extra:
        parts.append(extra)
    return f"{title}\n" + "     ".join(parts)


def _font_scale(window_size) -> float:
    # Fonts sized for a 1600 × 700 window; scale with the window's height so smaller renders keep proportions.
    return float(np.clip(window_size[1] / 700.0, 0.6, 2.0))


def _check_window(window_size) -> tuple[int, int]:
    try:
        width, height = (int(v) for v in window_size)
    except (TypeError, ValueError) as exc:
        raise RenderError(f"window_size = {window_size!r}; give (width, height) in pixels.") from exc
    if width < 64 or height < 64:
        raise RenderError(f"window_size = {window_size!r}; give at least 64 × 64 pixels.")
    return width, height


# ----------------------------------------------------------------------------------------------------------------
# Public renders


def render_deformed(source, png_path, *, field: str = "displacement", scale: float | None = None,
                    window_size=(1600, 700), view: str = "iso", show_edges: bool = True, title: str | None = None,
                    clim=None, zoom: float | None = None, time: float | None = None) -> str:
    """Render one frame, warped by its exaggerated displacement and coloured by a field, to a PNG.

    The boundary surface is moved to ``X + scale·u`` and coloured by ``field``; a thin grey wireframe of the
    undeformed shape's edges shows what moved. The annotation states the time (when known) and the deformation
    factor; the scalar bar states the unit.

    Args:
        source: A frame's ``.vtu`` path, a pyvista dataset or a meshio mesh, with point data ``displacement``
            (n, 3) [m] (missing: drawn undeformed).
        png_path: Where to write the PNG; parent directories are created.
        field: ``"displacement"`` (|u| [m]), ``"velocity"`` (|v| [m/s]), ``"crack_opening"`` (normal gap [m];
            zero, i.e. closed or off the crack, in grey), or any other point/cell array (vectors by magnitude).
        scale: Deformation factor; None picks one so that the largest displacement spans 8 % of the mesh's largest
            extent (rounded to 2 significant figures). 0 draws the reference shape.
        window_size: Image size (width, height) in pixels.
        view: ``"iso"`` (3/4 view), ``"xz"`` (side view along +y: x right, z up — the beam view) or ``"xy"`` (top).
            All views use a parallel projection.
        show_edges: Draw the element edges on the deformed surface.
        title: First line of the annotation; default names the field.
        clim: Colour range (min, max); default the field's range on the frame (from 0 for magnitudes and gaps).
        zoom: Magnify about the mesh's centre (2 = twice as large); for slender beams in the ``xz`` view, where the
            fitted image shows the whole length and the thickness is thin.
        time: Time of the frame [s] for the annotation; default from the run's ``fields.pvd`` (when ``source`` is a
            frame path in a run directory) or the mesh's ``time`` field data.

    Returns:
        ``png_path`` as a string.

    Raises:
        RenderError: The source cannot be read, the field is not there, or an argument is invalid.
    """
    window_size = _check_window(window_size)
    spec = _field_spec(field)
    grid, path = _as_grid(source)
    where = str(path) if path is not None else "the mesh"
    if time is None:
        time = (_time_from_pvd(path) if path is not None else None)
        if time is None:
            time = _time_from_field_data(grid)

    reference = np.asarray(grid.points, dtype=float)
    u = _displacement(grid, where)
    u_max = float(np.max(np.linalg.norm(u, axis=1))) if len(u) else 0.0
    if not math.isfinite(u_max):
        raise RenderError(f"{where}: the displacement has NaN or inf values; the run likely diverged.")
    scale = _auto_scale(u_max, _largest_extent(reference)) if scale is None else _check_scale(scale)
    values, association = _field_values(grid, spec.name, where)
    finite = values[np.isfinite(values)]
    clim = _color_limits(spec, float(finite.min()) if finite.size else 0.0,
                         float(finite.max()) if finite.size else 0.0, clim)

    surface, point_ids, cell_ids = _surface(grid)
    surface_reference = reference[point_ids]
    surface_u = u[point_ids]
    surface_values = values[point_ids] if association == "point" else values[cell_ids]
    (surface.point_data if association == "point" else surface.cell_data)[_SCALARS] = surface_values
    outline = _outline(surface.copy())

    extra = f"max {spec.label} = {float(values.max()):.3g} {spec.unit}".rstrip() if values.size else ""
    text = _annotation(title if title is not None else _FIELD_TITLES.get(spec.name, spec.name), time, None, scale,
                       u_max, extra)
    png_path = Path(png_path)
    png_path.parent.mkdir(parents=True, exist_ok=True)
    with _quiet_vtk():
        scene = _build_scene(surface, outline, spec, association, clim, window_size=window_size,
                             show_edges=show_edges, font_scale=_font_scale(window_size))
        try:
            _set_frame(scene, surface_reference, surface_u, scale, surface_values, text)
            ranges = _projected_range(np.vstack([np.asarray(surface.points), np.asarray(outline.points)]), view)
            _fit_camera(scene.plotter, ranges, view, window_size, zoom)
            scene.plotter.render()
            scene.plotter.screenshot(str(png_path), transparent_background=False)
        finally:
            scene.plotter.close()
    logger.info("rendered %s (%s, view %s, scale %g) to %s", where, spec.name, view, scale, png_path)
    return str(png_path)


def _subsample(count: int, max_frames: int) -> np.ndarray:
    if max_frames < 1:
        raise RenderError(f"max_frames = {max_frames!r}; give at least 1.")
    if count <= max_frames:
        return np.arange(count)
    return np.unique(np.round(np.linspace(0, count - 1, max_frames)).astype(np.int64))


def _pad_even(image: np.ndarray) -> np.ndarray:
    """Pad an RGB frame with background to even width and height (H.264 with yuv420p needs both even)."""
    height, width = image.shape[:2]
    pad_h, pad_w = height % 2, width % 2
    if not (pad_h or pad_w):
        return image
    return np.pad(image, ((0, pad_h), (0, pad_w), (0, 0)), constant_values=255)


def _open_mp4(mp4_path: Path, size, fps: float):
    try:
        import imageio_ffmpeg
    except ImportError as exc:
        raise RenderError("MP4 output needs the imageio-ffmpeg package (pip install imageio imageio-ffmpeg); "
                          "GIF output works without it.") from exc
    try:
        writer = imageio_ffmpeg.write_frames(str(mp4_path), size, fps=fps, codec="libx264", pix_fmt_in="rgb24",
                                             pix_fmt_out="yuv420p", quality=7, macro_block_size=2)
        writer.send(None)  # start ffmpeg
    except Exception as exc:  # noqa: BLE001 - ffmpeg start-up fails in many ways (binary, codec, path).
        raise RenderError(f"cannot start ffmpeg to write {mp4_path}: {exc}") from exc
    return writer


def render_animation(run_dir, gif_path=None, mp4_path=None, *, field: str = "displacement",
                     scale: float | None = None, fps: float = 20, max_frames: int = 150, view: str = "iso",
                     window_size=(1200, 520), show_edges: bool = True, title: str | None = None,
                     zoom: float | None = None) -> dict:
    """Animate a run's field frames as a GIF and/or an MP4 with one scale, one colour range and one camera.

    The scale comes from the largest displacement over the frames shown, the colour range from the field's range
    over them, and the camera fits every frame's deformed shape, so motion and colour compare across frames. One
    plotter is reused: each frame updates the surface's points and scalars in place.

    Args:
        run_dir: The run directory (holding ``fields.pvd``) or the ``.pvd`` file.
        gif_path: Where to write the GIF; with neither path given, ``<run_dir>/animation_<field>.gif``.
        mp4_path: Where to write the MP4 (H.264, needs imageio-ffmpeg).
        field: As ``render_deformed``.
        scale: Deformation factor; None: 8 % of the mesh's largest extent over the largest displacement.
        fps: Frames per second.
        max_frames: Most frames to show; more are subsampled evenly (first and last kept).
        view: As ``render_deformed``.
        window_size: Frame size (width, height) in pixels.
        show_edges: Draw the element edges.
        title: First line of the annotation; default names the field.
        zoom: As ``render_deformed``.

    Returns:
        ``{"gif": path or None, "mp4": path or None, "frames": frames written, "scale": deformation factor,
        "clim": (min, max)}``.

    Raises:
        RenderError: As ``read_frames``; frames with different point counts; MP4 asked for but imageio-ffmpeg
            missing (raised before any rendering) or ffmpeg failing (raised after the GIF is complete).
    """
    window_size = _check_window(window_size)
    spec = _field_spec(field)
    if not (float(fps) > 0.0):
        raise RenderError(f"fps = {fps!r}; give a positive frame rate.")
    frames = read_frames(run_dir)
    selected = [frames[i] for i in _subsample(len(frames), int(max_frames))]
    gif_path, mp4_path = _animation_paths(run_dir, gif_path, mp4_path, spec)

    # Pass 1: global displacement and field ranges; keep only the surface's data per frame.
    data = _read_animation_frames(selected, spec)
    if not math.isfinite(data.u_max):
        raise RenderError(f"the displacement in {str(run_dir)!r} has NaN or inf values; the run likely diverged.")
    scale = _auto_scale(data.u_max, _largest_extent(data.reference)) if scale is None else _check_scale(scale)
    clim = _color_limits(spec, data.v_lo if math.isfinite(data.v_lo) else 0.0,
                         data.v_hi if math.isfinite(data.v_hi) else 0.0)
    ranges = _animation_ranges(data, scale, view)

    # Pass 2: one plotter; each frame moves the points and swaps the scalars.
    heading = title if title is not None else _FIELD_TITLES.get(spec.name, spec.name)
    gif_frames, count, mp4_error = _render_animation_frames(
        data, spec, clim, scale, ranges, heading, selected[-1][0], view=view, window_size=window_size,
        show_edges=show_edges, zoom=zoom, gif=gif_path is not None, mp4_path=mp4_path, fps=float(fps))

    if gif_path is not None:
        _save_gif(gif_path, gif_frames, fps)
        logger.info("wrote %d-frame GIF %s (scale %g, %s in [%g, %g])", count, gif_path, scale, spec.name, *clim)
    if mp4_error is not None:
        written = f"; the GIF {gif_path} was written" if gif_path is not None else ""
        raise RenderError(f"writing the MP4 {mp4_path} failed: {mp4_error}{written}.") from mp4_error
    if mp4_path is not None:
        logger.info("wrote %d-frame MP4 %s", count, mp4_path)
    return {"gif": str(gif_path) if gif_path is not None else None,
            "mp4": str(mp4_path) if mp4_path is not None else None,
            "frames": count, "scale": scale, "clim": clim}


def _animation_paths(run_dir, gif_path, mp4_path, spec: _FieldSpec) -> tuple[Path | None, Path | None]:
    """The GIF and MP4 paths (with neither given, ``<run_dir>/animation_<field>.gif``); an MP4 without
    imageio-ffmpeg is refused here, before any rendering."""
    if gif_path is None and mp4_path is None:
        gif_path = Path(_pvd_path(run_dir)).parent / f"animation_{spec.name}.gif"
    gif_path = Path(gif_path) if gif_path is not None else None
    mp4_path = Path(mp4_path) if mp4_path is not None else None
    if mp4_path is not None:
        try:
            import imageio_ffmpeg  # noqa: F401 - fail before rendering, not after
        except ImportError as exc:
            raise RenderError("MP4 output needs the imageio-ffmpeg package (pip install imageio imageio-ffmpeg); "
                              "pass mp4_path=None to write only the GIF.") from exc
    return gif_path, mp4_path


@dataclass
class _AnimationFrames:
    """The frames of an animation reduced to the boundary surface, and their ranges."""

    surface: object  # the boundary surface of the first frame (pyvista PolyData)
    reference: np.ndarray  # all points of the first frame [m], (n, 3)
    surface_reference: np.ndarray  # the surface's points [m], (s, 3)
    frames: list  # (time [s], surface displacement (s, 3) float32, surface values float32) per frame
    association: str  # "point" or "cell" data
    u_max: float  # largest displacement over the frames [m]
    v_lo: float  # smallest finite field value (inf when none)
    v_hi: float  # largest finite field value (−inf when none)


def _read_animation_frames(selected: list, spec: _FieldSpec) -> _AnimationFrames:
    """Read every selected frame once: the surface's displacement and field values, the global ranges."""
    first = _read_grid(selected[0][1])
    surface, point_ids, cell_ids = _surface(first)
    reference = np.asarray(first.points, dtype=float)
    cached = []
    u_max, v_lo, v_hi = 0.0, math.inf, -math.inf
    association = None
    for time, path in selected:
        grid = first if path == selected[0][1] else _read_grid(path)
        if grid.n_points != first.n_points or grid.n_cells != first.n_cells:
            raise RenderError(f"frame {path} has {grid.n_points} points and {grid.n_cells} cells, the first frame "
                              f"{first.n_points} and {first.n_cells}; frames of one run must share the mesh.")
        u = _displacement(grid, path)
        values, frame_association = _field_values(grid, spec.name, path)
        if association is None:
            association = frame_association
        elif frame_association != association:
            raise RenderError(f"frame {path}: {spec.name!r} is {frame_association} data, {association} data in "
                              "earlier frames.")
        u_max = max(u_max, float(np.max(np.linalg.norm(u, axis=1))))
        finite = values[np.isfinite(values)]
        if finite.size:
            v_lo, v_hi = min(v_lo, float(finite.min())), max(v_hi, float(finite.max()))
        ids = point_ids if association == "point" else cell_ids
        cached.append((time, u[point_ids].astype(np.float32), values[ids].astype(np.float32)))
    return _AnimationFrames(surface, reference, reference[point_ids], cached, association, u_max, v_lo, v_hi)


def _animation_ranges(frames: _AnimationFrames, scale: float, view: str) -> np.ndarray:
    """Projected extent over every deformed frame and the reference shape: one camera fits them all."""
    ref = frames.surface_reference
    ranges = np.stack([_projected_range(ref + scale * su, view) for _, su, _ in frames.frames])
    ranges = np.stack([ranges[:, :, 0].min(axis=0), ranges[:, :, 1].max(axis=0)], axis=1)
    return np.stack([np.minimum(ranges[:, 0], _projected_range(ref, view)[:, 0]),
                     np.maximum(ranges[:, 1], _projected_range(ref, view)[:, 1])], axis=1)


def _render_animation_frames(frames: _AnimationFrames, spec: _FieldSpec, clim, scale: float, ranges: np.ndarray,
                             heading: str, time_reference: float, *, view: str, window_size, show_edges: bool,
                             zoom, gif: bool, mp4_path: Path | None, fps: float):
    """Render every frame with one plotter; returns (GIF frames, frames rendered, the MP4 error or None).

    The MP4 is written as the frames come; an ffmpeg failure stops only the MP4 (the GIF goes on) and is returned.
    """
    from PIL import Image

    surface = frames.surface
    (surface.point_data if frames.association == "point" else surface.cell_data)[_SCALARS] = frames.frames[0][2]
    outline = _outline(surface.copy())
    gif_frames = []
    mp4_writer, mp4_error = None, None
    count = 0
    with _quiet_vtk():
        scene = _build_scene(surface, outline, spec, frames.association, clim, window_size=window_size,
                             show_edges=show_edges, font_scale=_font_scale(window_size))
        try:
            _fit_camera(scene.plotter, ranges, view, window_size, zoom)
            for time, su, values in frames.frames:
                _set_frame(scene, frames.surface_reference, su, scale, values,
                           _annotation(heading, time, time_reference, scale, frames.u_max))
                # pyvista's screenshot re-renders only the first time; later frames need an explicit render.
                scene.plotter.render()
                image = _pad_even(np.asarray(scene.plotter.screenshot(return_img=True))[:, :, :3])
                if gif:
                    gif_frames.append(Image.fromarray(image).quantize(colors=256, method=Image.Quantize.FASTOCTREE,
                                                                      dither=Image.Dither.NONE))
                if mp4_path is not None and mp4_error is None:
                    try:
                        if mp4_writer is None:
                            mp4_path.parent.mkdir(parents=True, exist_ok=True)
                            mp4_writer = _open_mp4(mp4_path, (image.shape[1], image.shape[0]), fps)
                        mp4_writer.send(np.ascontiguousarray(image))
                    except Exception as exc:  # noqa: BLE001 - keep the GIF going; report after.
                        mp4_error = exc
                count += 1
        finally:
            scene.plotter.close()
            if mp4_writer is not None:
                try:
                    mp4_writer.close()
                except Exception as exc:  # noqa: BLE001
                    mp4_error = mp4_error or exc
    return gif_frames, count, mp4_error


def _save_gif(gif_path: Path, gif_frames: list, fps: float) -> None:
    """Write the quantized frames as a looping GIF at ``fps``."""
    gif_path.parent.mkdir(parents=True, exist_ok=True)
    # Pillow folds identical consecutive frames into one; the time annotation makes each frame distinct.
    gif_frames[0].save(gif_path, save_all=True, append_images=gif_frames[1:], duration=int(round(1000 / fps)),
                       loop=0, optimize=False, disposal=1)


# ----------------------------------------------------------------------------------------------------------------
# Image checks


def image_stats(png_path) -> dict:
    """Simple statistics that tell a drawn figure from a blank one.

    Args:
        png_path: An image file (PNG; anything Pillow reads).

    Returns:
        ``{"std": grayscale standard deviation (0-255 scale), "colours": number of distinct RGB colours,
        "non_background_fraction": fraction of pixels that differ (by more than 12 in any channel) from the most
        common colour, taken as the background}``.

    Raises:
        RenderError: The file is missing or not an image.
    """
    from PIL import Image, UnidentifiedImageError

    try:
        with Image.open(png_path) as image:
            rgb = np.asarray(image.convert("RGB"), dtype=np.int32)
    except (OSError, UnidentifiedImageError) as exc:
        raise RenderError(f"cannot read image {str(png_path)!r}: {exc}") from exc
    pixels = rgb.reshape(-1, 3)
    if pixels.size == 0:
        return {"std": 0.0, "colours": 0, "non_background_fraction": 0.0}
    packed = (pixels[:, 0] << 16) | (pixels[:, 1] << 8) | pixels[:, 2]
    colours, counts = np.unique(packed, return_counts=True)
    background = colours[np.argmax(counts)]
    background_rgb = np.array([(background >> 16) & 255, (background >> 8) & 255, background & 255])
    gray = 0.299 * pixels[:, 0] + 0.587 * pixels[:, 1] + 0.114 * pixels[:, 2]
    differs = np.max(np.abs(pixels - background_rgb), axis=1) > 12
    return {"std": float(gray.std()), "colours": int(colours.size),
            "non_background_fraction": float(differs.mean())}


def is_informative(png_path, *, min_std: float = 3.0, min_colours: int = 16,
                   min_non_background: float = 0.01) -> bool:
    """False for a blank or near single-coloured image (the project rule: such a PNG is a bug).

    Args:
        png_path: The image.
        min_std: Least grayscale standard deviation.
        min_colours: Least number of distinct RGB colours.
        min_non_background: Least fraction of pixels off the background colour.

    Returns:
        True when the image passes all three thresholds.
    """
    stats = image_stats(png_path)
    informative = (stats["std"] >= min_std and stats["colours"] >= min_colours
                   and stats["non_background_fraction"] >= min_non_background)
    if not informative:
        logger.warning("image %s looks blank: %s", png_path, stats)
    return informative
