"""Undamped (or damped) free spin of the 20 mm steel cube of ``examples/spinning_block.py`` with the finite-strain
elements (PHYSICS §1.16, VERIFICATION rung 24): hex8r on each of its three kernel paths and tet4.

The example's cube and its measures (objective strain energy in float64 with per-element polar rotations, the solver's
energy record, angular momentum Σ m x × v), with the mesh made here so that the general hex8r path (one interior
node moved off the grid) and tet4 (gmsh's six tetrahedra per cell) run the same motion.

    python benchmarks/spinning_finite.py --revolutions 10
    python benchmarks/spinning_finite.py --cases tet4 --damping-ratio 0.02
"""

from __future__ import annotations

import argparse
import json
import os
import sys

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(ROOT, "examples"))

import spinning_block as sb  # noqa: E402

CASES = {  # name: (element, element_shape, move the centre node off the grid)
    "hex8r-axis-aligned": ("hex8r", "hexahedron", False),
    "hex8r-general": ("hex8r", "hexahedron", True),
    "tet4": ("tet4", "tetra", False),
}


def build_model(case: str, damping_ratio: float, rotated: bool = False, kinematics: str = "finite",
                edge_speed: float = sb.EDGE_SPEED_OVER_WAVE_SPEED, device="cpu"):
    """The example's cube for ``case`` spun about z at ``edge_speed`` (of c_d) (``rotated``: the cube turned 30°
    about x first, so that the butterfly takes its parallelepiped, not axis-aligned, path); returns (model, ω)."""
    element, shape, general = CASES[case]
    mesh = sb.cube_mesh(element_shape=shape)
    if general:
        centre = np.argmin(np.linalg.norm(mesh.points, axis=1))
        mesh.points[centre] += [1e-4, 2e-4, -1e-4]
    if rotated:
        th = np.radians(30.0)
        Rx = np.array([[1.0, 0.0, 0.0], [0.0, np.cos(th), -np.sin(th)], [0.0, np.sin(th), np.cos(th)]])
        mesh.points = mesh.points @ Rx.T
    return sb.build_model(kinematics, element, damping_ratio=damping_ratio, device=device, mesh=mesh,
                          edge_speed=edge_speed)


def run(case: str, revolutions: int, damping_ratio: float, rotated: bool = False, dt_factor: float = 0.9,
        kinematics: str = "finite", edge_speed: float = sb.EDGE_SPEED_OVER_WAVE_SPEED):
    """The example's spin (``spinning_block.spin``: 8 samples per revolution) for one case; returns its numbers."""
    model, omega = build_model(case, damping_ratio, rotated, kinematics, edge_speed)
    a = model.blocks[0].arrays
    path = ("axis-aligned" if getattr(a, "axis_aligned", False) else
            "parallelepiped" if getattr(a, "parallelepiped", False) else "general")
    return {"case": case, "kinematics": kinematics, "edge_speed": edge_speed,
            "path": path if case != "tet4" else "tet4", "damping_ratio": damping_ratio,
            **sb.spin(model, omega, revolutions, dt_factor)}


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--cases", nargs="+", default=["hex8r-axis-aligned", "hex8r-parallelepiped", "hex8r-general",
                                                  "tet4"])
    p.add_argument("--revolutions", type=int, default=10)
    p.add_argument("--damping-ratio", type=float, default=0.0)
    p.add_argument("--dt-factor", type=float, default=0.9, help="Δt / stable Δt")
    p.add_argument("--kinematics", default="finite", help="finite, or corotational (tet4) for comparison")
    p.add_argument("--edge-speed", type=float, default=sb.EDGE_SPEED_OVER_WAVE_SPEED, help="ω (side/√2) / c_d")
    p.add_argument("--json")
    args = p.parse_args(argv)
    rows = []
    for name in args.cases:
        case, rotated = (("hex8r-axis-aligned", True) if name == "hex8r-parallelepiped" else (name, False))
        r = run(case, args.revolutions, args.damping_ratio, rotated, args.dt_factor, args.kinematics,
                args.edge_speed)
        rows.append(r)
        print(f"{name:22s} {args.kinematics:12s} path {r['path']:15s} v/c {args.edge_speed:<7g} "
              f"xi {args.damping_ratio:<5g} revs {args.revolutions:3d}  "
              f"strain/kinetic {r['max_strain_over_kinetic']:.3e}  solver {r['max_solver_strain_over_kinetic']:.3e}"
              f"  L drift {r['angular_momentum_drift']:.2e}  ΔE_total/KE {r['total_energy_change']:.2e}", flush=True)
    if args.json:
        with open(args.json, "w") as f:
            json.dump(rows, f, indent=1)
    return rows


if __name__ == "__main__":
    main()
