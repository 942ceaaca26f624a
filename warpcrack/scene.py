"""Scene files (TOML): everything the Python API says, in a file a run can be reproduced from (DESIGN §2.5).

A scene has these tables (all lengths in m, times in s, forces in N, moduli in Pa, densities in kg/m³); see
README.md for the full reference and ``examples/scenes/`` for complete files::

    [scene]      name, description
    [geometry]   type = "sandwich_beam" | "box", length, width, nx, ny, [[geometry.layers]] (name, thickness,
                 elements, material, orientation), [geometry.delamination] (start, length, interface,
                 width_fraction)
    [mesh]       file (gmsh .msh, ABAQUS .inp, VTU, ...: anything meshio reads), materials = {layer = "name"},
                 crack = {node_set = "..."} or {plane = "z", value, x = [..], y = [..]}   (instead of [geometry])
    [materials.NAME]  type = "isotropic" (E, nu, rho) | "orthotropic" (E1 E2 E3 nu12 nu13 nu23 G12 G13 G23 rho)
    [element]    type = "hex8i" | "hex8r" | "hex8" | "hex8_bbar" | "tet4", hourglass, hourglass_kappa
    [[bc]]       set, fix = "xyz"  |  set, velocity = [vx, vy, vz], dofs, amplitude
    [[load]]     set, force = [Fx, Fy, Fz] (resultant on the set) | force_per_node, amplitude = {type, ...}
    [initial]    velocity = [..], set
    [body]       gravity = [gx, gy, gz]
    [contact]    method = "kinematic" | "penalty" | "off", mu, weighting, sliding, penalty, skin, tolerance,
                 max_iterations
    [damping]    alpha, beta, bulk_viscosity
    [time]       end, dt, safety, solver = "explicit" (default) | "implicit" (Newmark + Lagrange multipliers,
                 the comparison method; dt defaults to 10 × the explicit stable step)
    [output]     history_sets, history_interval, field_interval, energy_interval, check_interval,
                 checkpoint_interval (default: a tenth of the run)
    [run]        device
    [quick]      end, nx, ny, field_interval, history_interval (overrides for ``--quick``)

Unknown keys, wrong types and values that cannot be right (negative thickness, a load on a set that does not
exist, ...) raise ``SceneError`` naming the file, the line, the key and what was expected.
"""

from __future__ import annotations

import copy
import dataclasses
import logging
import math
import os
import re

from .elements import ELEMENT_TYPES

__all__ = ["SceneError", "Scene", "load_scene", "parse_scene"]

log = logging.getLogger(__name__)

try:  # Python ≥ 3.11
    import tomllib
except ModuleNotFoundError:  # pragma: no cover
    import tomli as tomllib


class SceneError(ValueError):
    """A scene file that cannot be run: what is wrong, where (file, line, key) and what to do."""


# --- schema ------------------------------------------------------------------------------------------------------
# A field spec: (type, required, check) with type one of: float, int, str, bool, "vec3", "strlist", "table",
# "tables", "any"; check is None, a tuple of allowed strings, or a callable returning an error text or None.

def _positive(v):
    return None if v > 0 else "must be > 0"


def _nonneg(v):
    return None if v >= 0 else "must be ≥ 0"


def _unit_interval(v):
    return None if 0 < v <= 1 else "must be in (0, 1]"


def _poisson(v):
    return None if -1 < v < 0.5 else "must be in (−1, 0.5)"


ELEMENTS = tuple(ELEMENT_TYPES)
AMPLITUDES = ("half_sine", "triangle", "step", "smooth_step", "tabular", "constant")

SCHEMA = {
    "scene": {"name": (str, False, None), "description": (str, False, None)},
    "geometry": {
        "type": (str, True, ("sandwich_beam", "box")),
        "length": (float, True, _positive), "width": (float, True, _positive),
        "nx": (int, True, _positive), "ny": (int, True, _positive),
        "element_shape": (str, False, ("hexahedron", "tetra")),
        "layers": ("tables", True, {
            "name": (str, True, None), "thickness": (float, True, _positive), "elements": (int, True, _positive),
            "material": (str, True, None), "orientation": ("table", False, {
                "axis1": ("vec3", True, None), "axis2": ("vec3", True, None)}),
        }),
        "delamination": ("table", False, {
            "start": (float, True, _nonneg), "length": (float, True, _positive),
            "interface": (int, False, _nonneg), "between": ("strlist", False, None),
            "width_fraction": (float, False, _unit_interval),
        }),
    },
    "mesh": {
        "file": (str, True, None), "materials": ("any", True, None),
        "crack": ("table", False, {
            "node_set": (str, False, None), "plane": (str, False, ("x", "y", "z")), "value": (float, False, None),
            "x": ("any", False, None), "y": ("any", False, None), "z": ("any", False, None),
            "name": (str, False, None),
        }),
    },
    "materials": ("any", False, None),
    "element": {"type": (str, False, ELEMENTS), "hourglass": (str, False, ("stiffness", "viscous")),
                "hourglass_kappa": (float, False, _nonneg)},
    "bc": ("tables", False, {"set": (str, True, None), "fix": (str, False, None), "velocity": ("vec3", False, None),
                             "dofs": (str, False, None), "amplitude": ("table", False, "amplitude")}),
    "load": ("tables", False, {"set": (str, True, None), "force": ("vec3", False, None),
                               "force_per_node": ("vec3", False, None), "amplitude": ("table", False, "amplitude")}),
    "initial": {"velocity": ("vec3", True, None), "set": (str, False, None)},
    "body": {"gravity": ("vec3", False, None)},
    "contact": {"method": (str, False, ("kinematic", "penalty", "off")), "mu": (float, False, _nonneg),
                "weighting": (str, False, ("balanced", "master_slave")), "penalty": (float, False, _positive),
                "sliding": (str, False, ("finite", "small")),
                "skin": (float, False, _positive), "tolerance": (float, False, _positive),
                "max_iterations": (int, False, _positive), "friction_iterations": (int, False, _positive)},
    "damping": {"alpha": (float, False, _nonneg), "beta": (float, False, _nonneg),
                "bulk_viscosity": (float, False, _nonneg)},
    "time": {"end": (float, True, _positive), "dt": (float, False, _positive), "safety": (float, False, _unit_interval),
             "solver": (str, False, ("explicit", "implicit"))},
    "output": {"history_sets": ("strlist", False, None), "history_interval": (float, False, _positive),
               "field_interval": (float, False, _nonneg), "energy_interval": (float, False, _positive),
               "check_interval": (int, False, _positive), "checkpoint_interval": (float, False, _positive),
               "crack_points": (str, False, None)},
    "run": {"device": (str, False, None)},
    "quick": {"end": (float, False, _positive), "nx": (int, False, _positive), "ny": (int, False, _positive),
              "field_interval": (float, False, _nonneg), "history_interval": (float, False, _positive)},
}

AMPLITUDE_SCHEMA = {
    "type": (str, True, AMPLITUDES), "duration": (float, False, _positive), "t0": (float, False, _nonneg),
    "t1": (float, False, _positive), "times": ("any", False, None), "values": ("any", False, None),
}

MATERIAL_SCHEMA = {
    "isotropic": {"type": (str, True, None), "E": (float, True, _positive), "nu": (float, True, _poisson),
                  "rho": (float, True, _positive)},
    "orthotropic": {"type": (str, True, None), **{k: (float, True, _positive) for k in
                                                  ("E1", "E2", "E3", "G12", "G13", "G23", "rho")},
                    **{k: (float, True, None) for k in ("nu12", "nu13", "nu23")}},
}


class _Checker:
    """Validates a parsed TOML dict against SCHEMA, with file/line-aware messages."""

    def __init__(self, path: str, text: str):
        self.path = path
        self.lines = text.splitlines()

    def line_of(self, keys: list) -> int | None:
        """Best-effort line number of a key path such as ['geometry', 'layers', 1, 'thickness']."""
        section = [k for k in keys if isinstance(k, str)]
        index = next((k for k in keys if isinstance(k, int)), None)
        best = None
        # look for the deepest table header that matches a prefix, then the key below it
        for depth in range(len(section), 0, -1):
            head = ".".join(section[:depth])
            pat = re.compile(r"^\s*\[\[?\s*" + re.escape(head) + r"\s*\]\]?\s*(#.*)?$")
            hits = [i for i, line in enumerate(self.lines) if pat.match(line)]
            if hits:
                start = hits[min(index, len(hits) - 1)] if (index is not None and len(hits) > 1) else hits[0]
                best = start
                if depth < len(section):
                    key = section[depth]
                    kp = re.compile(r"^\s*" + re.escape(key) + r"\s*=")
                    for j in range(start + 1, len(self.lines)):
                        if re.match(r"^\s*\[", self.lines[j]):
                            break
                        if kp.match(self.lines[j]):
                            return j + 1
                return best + 1
        if section:
            kp = re.compile(r"^\s*" + re.escape(section[-1]) + r"\s*=")
            for j, line in enumerate(self.lines):
                if kp.match(line):
                    return j + 1
        return None

    def error(self, keys: list, message: str) -> SceneError:
        name = ".".join(str(k) if isinstance(k, str) else f"[{k}]" for k in keys).replace(".[", "[")
        line = self.line_of(keys)
        where = f"{self.path}:{line}" if line else self.path
        return SceneError(f"{where}: {name}: {message}")

    def check_table(self, data: dict, schema: dict, keys: list) -> None:
        if not isinstance(data, dict):
            raise self.error(keys, f"expected a table, got {type(data).__name__} {data!r}")
        for key in data:
            if key not in schema:
                close = _close_matches(key, schema)
                hint = f"; did you mean '{close}'?" if close else ""
                raise self.error(keys + [key], f"unknown key{hint} Allowed here: {', '.join(sorted(schema))}.")
        for key, spec in schema.items():
            if isinstance(spec, dict):
                if key in data:
                    self.check_table(data[key], spec, keys + [key])
                continue
            kind, required, check = spec
            if key not in data:
                if required:
                    raise self.error(keys + [key], f"missing; this key is required ({_describe(kind, check)}).")
                continue
            self.check_value(data[key], kind, check, keys + [key])

    def check_value(self, value, kind, check, keys) -> None:
        if kind == "any":
            return
        if kind == "table":
            sub = AMPLITUDE_SCHEMA if check == "amplitude" else check
            self.check_table(value, sub, keys)
            if check == "amplitude":
                _check_amplitude(self, value, keys)
            return
        if kind == "tables":
            if not isinstance(value, list) or not all(isinstance(v, dict) for v in value):
                raise self.error(keys, "expected an array of tables ([[...]] sections)")
            for i, v in enumerate(value):
                self.check_table(v, check, keys + [i])
            return
        if kind == "vec3":
            if not (isinstance(value, list) and len(value) == 3 and all(_is_number(v) for v in value)):
                raise self.error(keys, f"expected three numbers [x, y, z], got {value!r}")
            if not all(math.isfinite(float(v)) for v in value):
                raise self.error(keys, f"values must be finite, got {value!r}")
            return
        if kind == "strlist":
            if not (isinstance(value, list) and all(isinstance(v, str) for v in value)):
                raise self.error(keys, f"expected a list of strings, got {value!r}")
            return
        if kind is float:
            if not _is_number(value):
                raise self.error(keys, f"expected a number, got {type(value).__name__} {value!r}")
            if not math.isfinite(float(value)):
                raise self.error(keys, f"must be finite, got {value!r}")
        elif kind is int:
            if isinstance(value, bool) or not isinstance(value, int):
                raise self.error(keys, f"expected an integer, got {type(value).__name__} {value!r}")
        elif kind is str:
            if not isinstance(value, str):
                raise self.error(keys, f"expected a string, got {type(value).__name__} {value!r}")
        if isinstance(check, tuple):
            if value not in check:
                raise self.error(keys, f"{value!r} is not one of {', '.join(map(repr, check))}")
        elif callable(check):
            problem = check(value)
            if problem:
                raise self.error(keys, f"{value!r} {problem}")


def _is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _describe(kind, check) -> str:
    names = {float: "a number", int: "an integer", str: "a string", "vec3": "[x, y, z]", "strlist": "a list of "
             "strings", "table": "a table", "tables": "[[...]] tables", "any": "a value"}
    text = names.get(kind, str(kind))
    if isinstance(check, tuple):
        text += f", one of {', '.join(map(repr, check))}"
    return text


def _close_matches(key, schema):
    import difflib

    m = difflib.get_close_matches(key, list(schema), n=1, cutoff=0.6)
    return m[0] if m else None


def _check_amplitude(checker, value, keys):
    kind = value["type"]
    need = {"half_sine": ("duration",), "triangle": ("duration",), "smooth_step": ("t0", "t1"),
            "tabular": ("times", "values"), "step": (), "constant": ()}[kind]
    for k in need:
        if k not in value:
            raise checker.error(keys + [k], f"missing; amplitude type '{kind}' needs {', '.join(need)}.")


@dataclasses.dataclass
class Scene:
    """A validated scene: the data (with the file's directory for relative paths) and its source."""

    data: dict
    path: str
    text: str

    @property
    def name(self) -> str:
        return self.data.get("scene", {}).get("name") or os.path.splitext(os.path.basename(self.path))[0]

    @property
    def folder(self) -> str:
        return os.path.dirname(os.path.abspath(self.path))

    def error(self, keys, message) -> SceneError:
        return _Checker(self.path, self.text).error(list(keys), message)

    def quick(self) -> "Scene":
        """The scene with its [quick] overrides applied (``warpcrack run --quick``)."""
        q = self.data.get("quick", {})
        data = copy.deepcopy(self.data)
        if "end" in q:
            data["time"]["end"] = q["end"]
        for k in ("nx", "ny"):
            if k in q and "geometry" in data:
                data["geometry"][k] = q[k]
        for k in ("field_interval", "history_interval"):
            if k in q:
                data.setdefault("output", {})[k] = q[k]
        return Scene(data, self.path, self.text)


def parse_scene(text: str, path: str = "<scene>") -> Scene:
    """Parse and validate scene text (TOML)."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise SceneError(f"{path}: not valid TOML: {exc}") from None
    checker = _Checker(path, text)
    checker.check_table(data, SCHEMA, [])
    if ("geometry" in data) == ("mesh" in data):
        raise SceneError(f"{path}: give exactly one of [geometry] (a generated beam) or [mesh] (a mesh file).")
    for name, mat in data.get("materials", {}).items():
        if not isinstance(mat, dict) or mat.get("type") not in MATERIAL_SCHEMA:
            raise checker.error(["materials", name, "type"], "expected type = \"isotropic\" or \"orthotropic\"")
        checker.check_table(mat, MATERIAL_SCHEMA[mat["type"]], ["materials", name])
    for i, bc in enumerate(data.get("bc", [])):
        if ("fix" in bc) == ("velocity" in bc):
            raise checker.error(["bc", i], "give exactly one of fix = \"xyz\" or velocity = [vx, vy, vz]")
    for i, load in enumerate(data.get("load", [])):
        if ("force" in load) == ("force_per_node" in load):
            raise checker.error(["load", i], "give exactly one of force (resultant) or force_per_node")
    geo = data.get("geometry")
    names = [layer["name"] for layer in (geo or {}).get("layers", [])]
    for i, name in enumerate(names):
        if name in names[:i]:
            raise checker.error(["geometry", "layers", i, "name"], f"layer name '{name}' repeats; give every layer "
                                                                    "its own name")
    if geo and "delamination" in geo and "interface" in geo["delamination"] and "between" in geo["delamination"]:
        raise checker.error(["geometry", "delamination"], "give interface (an index) or between (two layer names), "
                                                           "not both")
    return Scene(data, path, text)


def load_scene(path: str) -> Scene:
    """Read and validate a scene file."""
    if not os.path.isfile(path):
        raise SceneError(f"{path}: no such scene file.")
    with open(path, encoding="utf-8") as fh:
        text = fh.read()
    return parse_scene(text, path)


# --- building a model from a scene -------------------------------------------------------------------------------
@dataclasses.dataclass
class BuiltScene:
    """What a scene turns into: the model and the mesh/crack it was made from."""

    scene: Scene
    model: object
    mesh: object
    crack: object | None
    contact_method: str


def _material(scene: Scene, name: str, keys):
    from .materials import MATERIALS, Isotropic, MaterialError, Orthotropic

    user = scene.data.get("materials", {})
    try:
        if name in user:
            m = dict(user[name])
            kind = m.pop("type")
            return Isotropic(name=name, **m) if kind == "isotropic" else Orthotropic(name=name, **m)
        if name in MATERIALS:
            return MATERIALS[name]
    except MaterialError as exc:
        raise scene.error(["materials", name], str(exc)) from None
    raise scene.error(keys, f"unknown material '{name}'; define [materials.{name}] or use one of the library's: "
                            f"{', '.join(sorted(MATERIALS))}")


def _amplitude(spec):
    from . import loads

    if spec is None:
        return None
    kind = spec["type"]
    t0 = float(spec.get("t0", 0.0))
    if kind == "half_sine":
        return loads.HalfSine(float(spec["duration"]), t0=t0)
    if kind == "triangle":
        return loads.Triangle(float(spec["duration"]), t0=t0)
    if kind == "step":
        return loads.Step(t0)
    if kind == "smooth_step":
        return loads.SmoothStep(t0, float(spec["t1"]))
    if kind == "tabular":
        return loads.Tabular(tuple(spec["times"]), tuple(spec["values"]))
    return None


def build_scene(scene: Scene, device: str | None = None, contact: str | None = None) -> BuiltScene:
    """Mesh, materials, boundary conditions, loads and contact of a scene → a finalized Model.

    Args:
        scene: The validated scene.
        device: Overrides [run] device.
        contact: Overrides [contact] method ('kinematic', 'penalty' or 'off').
    """
    from .crack import NodeSetRegion, PlaneRegion, split_crack
    from .loads import LoadError
    from .materials import orientation_matrix
    from .mesh import Layer, MeshError, read_mesh
    from .model import ModelError

    d = scene.data
    device = device or d.get("run", {}).get("device", "cpu")
    element = d.get("element", {}).get("type", "hex8i")
    crack = None
    orientations = {}
    if "geometry" in d:
        from .sandwich import Delamination, sandwich_beam

        g = d["geometry"]
        layers = []
        for i, spec in enumerate(g["layers"]):
            mat = _material(scene, spec["material"], ["geometry", "layers", i, "material"])
            layers.append(Layer(spec["thickness"], spec["elements"], spec["name"], mat))
            if "orientation" in spec:
                orientations[spec["name"]] = orientation_matrix(spec["orientation"]["axis1"],
                                                                spec["orientation"]["axis2"])
        names = [layer.name for layer in layers]
        delam = None
        if "delamination" in g:
            spec = g["delamination"]
            interface = spec.get("interface")
            if "between" in spec:
                pair = spec["between"]
                if len(pair) != 2 or pair[0] not in names or pair[1] not in names or \
                        abs(names.index(pair[0]) - names.index(pair[1])) != 1:
                    raise scene.error(["geometry", "delamination", "between"],
                                      f"{pair!r} must name two adjacent layers of {names}")
                interface = min(names.index(pair[0]), names.index(pair[1]))
            delam = Delamination(spec["start"], spec["length"], interface, spec.get("width_fraction", 1.0))
        try:
            beam = sandwich_beam(g["length"], g["width"], layers, g["nx"], g["ny"], delam,
                                 element_shape=g.get("element_shape", "hexahedron"))
        except MeshError as exc:
            raise scene.error(["geometry"], str(exc)) from None
        mesh, crack = beam.mesh, beam.crack
        materials = None
    else:
        m = d["mesh"]
        path = m["file"] if os.path.isabs(m["file"]) else os.path.join(scene.folder, m["file"])
        try:
            mesh = read_mesh(path)
        except MeshError as exc:
            raise scene.error(["mesh", "file"], str(exc)) from None
        if not isinstance(m["materials"], dict):
            raise scene.error(["mesh", "materials"], "expected a table {layer_name = \"material\"}")
        materials = {}
        for layer, name in m["materials"].items():
            if layer not in mesh.layer_names:
                raise scene.error(["mesh", "materials", layer], f"the mesh has no layer (cell group) '{layer}'; it has "
                                                                f"{mesh.layer_names}")
            materials[layer] = _material(scene, name, ["mesh", "materials", layer])
        if "crack" in m:
            c = m["crack"]
            try:
                if "node_set" in c:
                    region = NodeSetRegion(c["node_set"])
                elif "plane" in c:
                    bounds = {k: tuple(c[k]) for k in ("x", "y", "z") if k in c}
                    region = PlaneRegion.box(axis=c["plane"], value=float(c["value"]), **bounds)
                else:
                    raise scene.error(["mesh", "crack"], "give node_set = \"...\" or plane = \"z\" with value")
                mesh, crack = split_crack(mesh, region, name=c.get("name", "delamination"))
            except MeshError as exc:
                raise scene.error(["mesh", "crack"], str(exc)) from None
    el = d.get("element", {})
    hourglass = ELEMENT_TYPES[element].hourglass_control
    kwargs = {k: el[k] for k in ("hourglass", "hourglass_kappa") if k in el and hourglass}
    try:
        builder = mesh.to_builder(element=element, materials=materials, **kwargs)
    except MeshError as exc:
        raise scene.error(["element", "type"], str(exc)) from None
    for block in builder.blocks:
        if block.name in orientations:
            block.orientation = orientations[block.name]
    sets = set(mesh.node_sets)

    def need_set(name, keys):
        if name not in sets:
            raise scene.error(keys, f"no node set '{name}' in the mesh; it has {', '.join(sorted(sets))}")
        return name

    for i, bc in enumerate(d.get("bc", [])):
        nodes = need_set(bc["set"], ["bc", i, "set"])
        try:
            if "fix" in bc:
                builder.fix(nodes, dofs=bc["fix"])
            else:
                builder.prescribe_velocity(nodes, bc["velocity"], dofs=bc.get("dofs", "xyz"),
                                           amplitude=_amplitude(bc.get("amplitude")))
        except (ModelError, LoadError) as exc:
            raise scene.error(["bc", i], str(exc)) from None
    for i, load in enumerate(d.get("load", [])):
        nodes = need_set(load["set"], ["load", i, "set"])
        amp = _amplitude(load.get("amplitude"))
        if "force" in load:
            builder.add_nodal_load(nodes, total_force=load["force"], amplitude=amp)
        else:
            builder.add_nodal_load(nodes, force=load["force_per_node"], amplitude=amp)
    if "initial" in d:
        ini = d["initial"]
        builder.set_initial_velocity(ini["velocity"], nodes=need_set(ini["set"], ["initial", "set"])
                                     if "set" in ini else None)
    if "gravity" in d.get("body", {}):
        builder.set_gravity(d["body"]["gravity"])
    damp = d.get("damping", {})
    builder.set_rayleigh_damping(damp.get("alpha", 0.0), damp.get("beta", 0.0))
    builder.set_bulk_viscosity(damp.get("bulk_viscosity", 0.0))
    for i, name in enumerate(d.get("output", {}).get("history_sets", [])):
        need_set(name, ["output", "history_sets"])
    if "crack_points" in d.get("output", {}):
        need_set(d["output"]["crack_points"], ["output", "crack_points"])
    c = dict(d.get("contact", {}))
    method = contact or c.pop("method", "kinematic")
    c.pop("method", None)
    if crack is not None and method != "off":
        try:
            builder.add_crack_contact(crack, method=method, **c)
        except ValueError as exc:
            raise scene.error(["contact"], str(exc)) from None
    elif crack is None and "contact" in d and d["contact"].get("method", "kinematic") != "off":
        log.info("scene '%s': [contact] given but the mesh has no crack; nothing to enforce", scene.name)
    try:
        model = builder.finalize(device)
    except (ModelError, LoadError, ValueError) as exc:
        raise SceneError(f"{scene.path}: {exc}") from None
    return BuiltScene(scene, model, mesh, crack, method if crack is not None else "off")
