"""Steel cantilever struck at the tip: Euler–Bernoulli vs modal vs transient (docs/verification.md rungs 6, 7).

L = 0.3 m, b = 0.02 m, h = 0.01 m, E = 210 GPa, ν = 0.3, ρ = 7850 kg/m³, clamped at x = 0, a short half-sine force
pulse in −z on the tip face. Prints f1, f2 (vertical bending) from Euler–Bernoulli, from the modal analysis of the
same mesh and from the FFT of the transient tip displacement, and writes a spectrum PNG.

    python examples/cantilever.py --element hex8i --mesh 60 4 2
    python examples/cantilever.py --quick --json out.json
"""

from __future__ import annotations

import os

import numpy as np

import warpcrack as wc
from warpcrack import example
from warpcrack.mesh import Layer, box_mesh
from warpcrack.modal import bending_modes, modal_analysis
from warpcrack.spectra import amplitude_spectrum, spectrum_peaks

L, B, H = 0.3, 0.02, 0.01
STEEL = wc.Isotropic(210e9, 0.3, 7850.0, name="steel")
BETA_L = (1.875104, 4.694091, 7.854757, 10.995541)


def euler_bernoulli_hz(mode: int, E=STEEL.E, rho=STEEL.rho, L=L, b=B, h=H) -> float:
    """f_n = (β_n L)² / (2π L²) √(EI/(ρA)) of a clamped-free beam [Hz] (VERIFICATION rung 6)."""
    return BETA_L[mode] ** 2 / (2 * np.pi * L**2) * np.sqrt(E * b * h**3 / 12 / (rho * b * h))


def build_model(element: str, mesh_n, device: str, pulse_s: float = 1e-4):
    nx, ny, nz = mesh_n
    shape = "tetra" if element == "tet4" else "hexahedron"
    mesh = box_mesh(L, B, [Layer(H, nz, "steel", STEEL)], nx, ny, element_shape=shape)
    builder = mesh.to_builder(element=element)
    builder.fix("clamp")
    builder.add_nodal_load("tip", total_force=(0.0, 0.0, -100.0), amplitude=wc.HalfSine(pulse_s))
    return builder.finalize(device), mesh


def vertical_bending_modes(modal) -> np.ndarray:
    """Frequencies of the bending modes in the x–z plane [Hz] (torsion modes left out)."""
    return bending_modes(modal)


def run(element="hex8i", mesh_n=(60, 4, 2), device="cpu", t_end=0.1, out_dir=None, modes=10):
    """Run the modal analysis and the transient; returns the numbers the example prints."""
    model, _ = build_model(element, mesh_n, device)
    modal = modal_analysis(model, modes=modes)
    vert = vertical_bending_modes(modal)
    sim = wc.Simulation(model, outputs=wc.Outputs(history_sets=["tip"], history_interval=2e-5, dir=out_dir))
    result = sim.run(t_end=t_end)
    h = result.history["tip"]
    f, amp, bin_hz = amplitude_spectrum(h["t"], h["u"][:, 2])
    peaks = spectrum_peaks(f, amp, count=6, fmin=0.3 * vert[0], fmax=1.5 * vert[min(1, vert.size - 1)])
    f1_t = float(peaks[np.argmin(np.abs(peaks - vert[0]))]) if peaks.size else float("nan")
    f2_t = float(peaks[np.argmin(np.abs(peaks - vert[1]))]) if peaks.size and vert.size > 1 else float("nan")
    out = {
        "element": element,
        "mesh": list(mesh_n),
        "elements": model.element_count,
        "f1_euler_bernoulli_hz": euler_bernoulli_hz(0),
        "f2_euler_bernoulli_hz": euler_bernoulli_hz(1),
        "f1_modal_hz": float(vert[0]),
        "f2_modal_hz": float(vert[1]) if vert.size > 1 else float("nan"),
        "f1_transient_hz": f1_t,
        "f2_transient_hz": f2_t,
        "fft_bin_hz": bin_hz,
        "dt_s": result.dt,
        "steps": result.steps,
        "wall_s": result.wall_s,
        "energy_balance_error": result.energy_balance_error,
        "device": str(model.device),
    }
    return out, (f, amp)


def plot_spectrum(path, f, amp, numbers):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4))
    fmax = 1.6 * numbers["f2_modal_hz"]
    sel = f <= fmax
    ax.semilogy(f[sel], amp[sel] * 1e3, color="k", lw=1, label="transient tip u_z")
    for key, style, label in (("f1_euler_bernoulli_hz", "--", "Euler–Bernoulli"), ("f1_modal_hz", ":", "modal")):
        ax.axvline(numbers[key], ls=style, color="C0" if "euler" in key else "C3", label=label)
        ax.axvline(numbers[key.replace("f1", "f2")], ls=style, color="C0" if "euler" in key else "C3")
    ax.set_xlabel("frequency [Hz]")
    ax.set_ylabel("amplitude [mm]")
    ax.set_title(f"cantilever {numbers['element']} {'×'.join(map(str, numbers['mesh']))}")
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv=None):
    p = example.parser(__doc__, out="runs/cantilever", out_help="output directory (histories, energy, PNG)",
                       quick_help="coarse mesh and short run (for tests)")
    p.add_argument("--element", default="hex8i", choices=sorted(wc.ELEMENT_TYPES))
    p.add_argument("--mesh", type=int, nargs=3, metavar=("NX", "NY", "NZ"), default=None)
    p.add_argument("--t-end", type=float, default=None, help="simulated time [s] (default 0.1, quick 0.03)")
    args = p.parse_args(argv)
    mesh_n = args.mesh or ((20, 1, 2) if args.quick else (60, 4, 2))
    t_end = args.t_end or (0.03 if args.quick else 0.1)
    with example.on_device(args.device):
        numbers, (f, amp) = run(args.element, mesh_n, args.device, t_end, args.out)
    os.makedirs(args.out, exist_ok=True)
    png = os.path.join(args.out, "spectrum.png")
    plot_spectrum(png, f, amp, numbers)
    numbers["spectrum_png"] = png
    example.print_numbers(numbers, ("f1_euler_bernoulli_hz", "f1_modal_hz", "f1_transient_hz", "f2_euler_bernoulli_hz",
                                    "f2_modal_hz", "f2_transient_hz"), width=24, fmt="10.3f")
    print(f"FFT bin {numbers['fft_bin_hz']:.2f} Hz, dt {numbers['dt_s']:.4g} s, {numbers['steps']} steps in "
          f"{numbers['wall_s']:.2f} s on {numbers['device']}, energy balance error {numbers['energy_balance_error']:.2e}")
    example.write_json(numbers, args.json)
    return numbers


if __name__ == "__main__":
    main()
