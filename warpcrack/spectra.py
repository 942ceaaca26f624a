"""Amplitude-frequency curves of response histories, FRFs, peak and harmonic picking, spectrum plots.

Built on numpy FFTs and scipy.signal windows. A breathing crack (PHYSICS §1.11) makes the response of a mode sit
between its crack-open and crack-closed modal frequencies, near the bilinear frequency ``2 f_o f_c / (f_o + f_c)``,
and adds harmonics ``k f_0``: ``bilinear_frequency`` and ``find_harmonics`` check exactly that, ``plot_spectra``
draws it and ``compare_spectra_table`` prints it. matplotlib is imported only inside ``plot_spectra``.
"""

from __future__ import annotations

import logging
import os

import numpy as np

__all__ = [
    "amplitude_spectrum", "spectrum_peaks", "resample_uniform", "frf", "bilinear_frequency", "find_harmonics",
    "read_history_column", "spectrum_of_history", "plot_spectra", "compare_spectra_table",
]

log = logging.getLogger(__name__)


def resample_uniform(t: np.ndarray, x: np.ndarray):
    """Linear resampling of a history onto a uniform grid with the median sampling interval."""
    t = np.asarray(t, dtype=float)
    x = np.asarray(x, dtype=float)
    if t.size < 4:
        raise ValueError(f"a spectrum needs at least 4 samples, got {t.size}; run longer or sample more often.")
    dt = float(np.median(np.diff(t)))
    tu = t[0] + dt * np.arange(int(np.floor((t[-1] - t[0]) / dt)) + 1)
    return tu, np.interp(tu, t, x)


def amplitude_spectrum(t, x, window: str = "hann", pad: int = 8, detrend: bool = True):
    """One-sided amplitude spectrum of a sampled history.

    Args:
        t: Sample times [s] (resampled to uniform spacing if needed).
        x: Samples (any unit U).
        window: A scipy.signal window name ('hann', 'boxcar', ...); the amplitude is corrected for its coherent
            gain, so a sinusoid of amplitude X shows a peak of height ≈ X.
        pad: Zero-padding factor (interpolates the spectrum; does not add resolution).
        detrend: Remove the mean first.

    Returns:
        (f [Hz], amplitude [U], bin width of the unpadded record [Hz]).
    """
    from scipy.signal import get_window

    t = np.asarray(t, dtype=float)
    if t.size >= 2 and np.ptp(np.diff(t)) > 1e-6 * np.median(np.diff(t)):
        t, x = resample_uniform(t, x)
    x = np.asarray(x, dtype=float)
    if x.size < 4:
        raise ValueError(f"a spectrum needs at least 4 samples, got {x.size}; run longer or sample more often.")
    dt = float(t[1] - t[0])
    if detrend:
        x = x - x.mean()
    w = get_window(window, x.size)
    nfft = int(2 ** np.ceil(np.log2(x.size * max(1, pad))))
    X = np.fft.rfft(x * w, nfft)
    amp = 2.0 * np.abs(X) / w.sum()
    f = np.fft.rfftfreq(nfft, dt)
    return f, amp, 1.0 / (x.size * dt)


SIDELOBE_BINS = 3.5  # a Hann window's sidelobes lie within ~3 bins of their peak …
SIDELOBE_HEIGHT = 0.03  # … and 31 dB (2.7 %) below it


def spectrum_peaks(f, amp, count: int = 5, fmin: float = 0.0, fmax: float | None = None, rel_height: float = 0.01,
                   bin_hz: float | None = None):
    """Frequencies [Hz] of the ``count`` highest local maxima (parabolic refinement), sorted by frequency.

    Peaks lower than ``rel_height`` × the highest peak in [fmin, fmax] are ignored. With ``bin_hz`` (the unpadded
    bin width from ``amplitude_spectrum``), window sidelobes are dropped too: maxima within 3.5 bins of a peak more
    than 1/0.03 times higher.
    """
    from scipy.signal import find_peaks

    f = np.asarray(f)
    amp = np.asarray(amp)
    sel = (f >= fmin) & (f <= (fmax if fmax is not None else f[-1]))
    idx = np.flatnonzero(sel)
    if idx.size < 3:
        return np.zeros(0)
    seg = amp[idx]
    pk, _ = find_peaks(seg, height=rel_height * seg.max())
    pk = pk[np.argsort(seg[pk])[::-1]]
    if bin_hz:
        kept = []
        for p in pk:  # strongest first: a weaker maximum next to a much stronger one is its sidelobe
            near = [q for q in kept if abs(f[idx[q]] - f[idx[p]]) < SIDELOBE_BINS * bin_hz]
            if not any(seg[p] < SIDELOBE_HEIGHT * seg[q] for q in near):
                kept.append(p)
        pk = np.asarray(kept, dtype=int)
    pk = pk[:count]
    out = []
    for p in pk:
        i = idx[p]
        if 0 < i < f.size - 1:
            a, b, c = np.log(amp[i - 1:i + 2] + 1e-300)
            denom = a - 2 * b + c
            shift = 0.5 * (a - c) / denom if denom != 0 else 0.0
            out.append(f[i] + shift * (f[1] - f[0]))
        else:
            out.append(f[i])
    return np.sort(np.array(out))


def _uniform_pair(t, x, y):
    """(t, x, y) on one uniform grid: both histories are resampled together if the sampling is not uniform."""
    t = np.asarray(t, dtype=float)
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    if not (t.shape == x.shape == y.shape and t.ndim == 1):
        raise ValueError(f"t, response and force must be 1-D and of one length; got shapes {t.shape}, {x.shape}, "
                         f"{y.shape}.")
    if t.size >= 2 and np.ptp(np.diff(t)) > 1e-6 * np.median(np.diff(t)):
        tu, xu = resample_uniform(t, x)
        return tu, xu, np.interp(tu, t, y)
    if t.size < 4:
        raise ValueError(f"an FRF needs at least 4 samples, got {t.size}; run longer or sample more often.")
    return t, x, y


def _record_window(window, n: int, exp_end: float) -> np.ndarray:
    """Window samples: 'exponential' decays from 1 at the first sample to ``exp_end`` at the last."""
    if isinstance(window, str) and window in ("exponential", "exp"):
        if not 0.0 < exp_end <= 1.0:
            raise ValueError(f"exp_end must be in (0, 1], got {exp_end}.")
        return np.exp(np.log(exp_end) * np.arange(n) / max(n - 1, 1))
    from scipy.signal import get_window

    return get_window(window, n)


def frf(t, response, force, window="exponential", pad: int = 8, exp_end: float = 0.01):
    """Single-record frequency-response-function magnitude ``|X(f) / F(f)|`` of a pulse (or any) excitation.

    The same window multiplies response and force before the zero-padded FFT. The default one-sided exponential
    window ``w = exp(-t/τ)`` (τ such that w = ``exp_end`` at the record end) is the one window for which this is
    exact for a transient: ``w·(h ⋆ f) = (w·h) ⋆ (w·f)``, so the result is the true FRF with an added damping
    σ = 1/τ [1/s] (a modal damping ratio of σ/ω_n more); peak frequencies and the static compliance are kept and
    leakage from a response that has not decayed by the record end is suppressed. Symmetric windows ('hann', ...)
    nearly zero a pulse at the record start and give a wrong FRF; they are accepted (any scipy.signal window name)
    for excitation that lasts the whole record, and a warning is logged when the window removes most of the
    force. 'boxcar' is exact when the response has decayed by the record end.

    The spectrum of a pulse has zeros (a half-sine of duration T_p: at (2j+1)/(2 T_p), j ≥ 1); there the ratio is
    meaningless, so ``H`` is NaN wherever ``|F(f)|`` is below 1e-6 × its maximum. Near those zeros, and above the
    pulse's bandwidth, H is noisy even where it is finite.

    Args:
        t: Sample times [s], shared by both histories (resampled to a uniform grid if needed).
        response: Response samples (unit U: m, m/s or m/s² for a receptance, mobility or accelerance).
        force: Force samples [N].
        window: 'exponential' (default), 'boxcar', or a scipy.signal window name or tuple.
        pad: Zero-padding factor (interpolates the curve; does not add resolution).
        exp_end: Value of the exponential window at the last sample (only for window='exponential').

    Returns:
        (f [Hz], H [U/N] with NaN where the force spectrum is too small, bin width of the unpadded record [Hz]).
    """
    t, x, p = _uniform_pair(t, response, force)
    w = _record_window(window, x.size, exp_end)
    p_energy = float(np.sum(p * p))
    if p_energy > 0.0 and np.sum((p * w) ** 2) < 0.5 * p_energy * float(np.max(w)) ** 2:
        log.warning("frf: window %r keeps less than half the force energy (a pulse where the window is small); "
                    "the FRF is not reliable -- use window='exponential' (or 'boxcar') for pulse excitation.",
                    window)
    dt = float(t[1] - t[0])
    nfft = int(2 ** np.ceil(np.log2(x.size * max(1, pad))))
    X = np.fft.rfft(x * w, nfft)
    P = np.fft.rfft(p * w, nfft)
    f = np.fft.rfftfreq(nfft, dt)
    P_abs = np.abs(P)
    if not P_abs.max() > 0.0:
        raise ValueError("frf: the force history is zero (or its windowed spectrum is); nothing to divide by.")
    ok = P_abs >= 1e-6 * P_abs.max()
    H = np.full(f.size, np.nan)
    H[ok] = np.abs(X[ok]) / P_abs[ok]
    return f, H, 1.0 / (x.size * dt)


def bilinear_frequency(f_open, f_closed):
    """Frequency [Hz] of a bilinear (breathing-crack) oscillator: half a period at each stiffness.

    ``1/f = 1/(2 f_o) + 1/(2 f_c)``, i.e. ``2 f_o f_c / (f_o + f_c)`` (exact for a single-dof oscillator with
    stiffness k_o on one side of equilibrium and k_c on the other; PHYSICS §1.11). Works elementwise on arrays.

    Args:
        f_open: Frequency with the crack open [Hz].
        f_closed: Frequency with the crack closed (faces tied) [Hz].
    """
    f_open = np.asarray(f_open, dtype=float)
    f_closed = np.asarray(f_closed, dtype=float)
    out = 2.0 * f_open * f_closed / (f_open + f_closed)
    return float(out) if out.ndim == 0 else out


def _refine_peak(f: np.ndarray, amp: np.ndarray, i: int):
    """(frequency, height) of the local maximum at sample i by a parabola through log(amp) at i-1, i, i+1."""
    if not 0 < i < f.size - 1:
        return float(f[i]), float(amp[i])
    a, b, c = np.log(amp[i - 1:i + 2] + 1e-300)
    denom = a - 2.0 * b + c
    if not denom < 0.0:
        return float(f[i]), float(amp[i])
    shift = 0.5 * (a - c) / denom
    return float(f[i] + shift * (f[1] - f[0])), float(np.exp(b - 0.125 * (a - c) ** 2 / denom))


def _highest_local_max(amp: np.ndarray, lo: int, hi: int) -> int | None:
    """Index of the highest local maximum of amp with lo <= index <= hi (compared with its true neighbours)."""
    lo = max(lo, 1)
    hi = min(hi, amp.size - 2)
    if hi < lo:
        return None
    i = np.arange(lo, hi + 1)
    mid = amp[i]
    is_max = (mid >= amp[i - 1]) & (mid > amp[i + 1]) & np.isfinite(mid)
    if not is_max.any():
        return None
    cand = i[is_max]
    return int(cand[np.argmax(amp[cand])])


def find_harmonics(f, amp, fundamental_hz: float, max_order: int = 6, tol_hz: float | None = None,
                   rel_height: float = 1e-3, bin_hz: float | None = None) -> list[dict]:
    """Harmonics k·f0 (k = 2..max_order) present in an amplitude spectrum, e.g. of a breathing crack.

    For each order the highest local maximum of ``amp`` within ±tol of k·f0 is taken (a maximum at the edge of the
    window that is only the flank of a neighbouring peak does not count) and refined by a log-parabola. The
    fundamental's height is the highest local maximum within ±tol of f0. A harmonic is reported when its height
    exceeds ``rel_height`` × the fundamental's.

    Args:
        f: Frequencies [Hz], uniformly spaced (as from ``amplitude_spectrum``).
        amp: Amplitudes (any unit), same shape as f.
        fundamental_hz: f0 [Hz], e.g. the measured peak from ``spectrum_peaks``.
        max_order: Highest order k looked for; orders whose window passes the last frequency are skipped.
        tol_hz: Half-width of the search window [Hz] for every order. Default per order: max(2 frequency steps of
            f (or 1 × ``bin_hz`` if given, which is wider on a padded spectrum), 1 % of k·f0).
        rel_height: Smallest harmonic height relative to the fundamental's.
        bin_hz: Bin width of the unpadded record [Hz] (the third value ``amplitude_spectrum`` returns); widens
            the default tolerance so that a harmonic of a short record (f0 known to ~bin/10) is not missed.

    Returns:
        One dict per harmonic found, by order: ``order`` (k), ``expected_hz`` (k·f0), ``found_hz``, ``amplitude``
        (same unit as amp), ``ratio_to_fundamental``.

    Raises:
        ValueError: If f0 is outside the spectrum or has no peak within the tolerance.
    """
    f = np.asarray(f, dtype=float)
    amp = np.asarray(amp, dtype=float)
    if f.shape != amp.shape or f.ndim != 1 or f.size < 3:
        raise ValueError(f"f and amp must be 1-D, of one length and at least 3 long; got {f.shape}, {amp.shape}.")
    f0 = float(fundamental_hz)
    if not f[0] < f0 < f[-1]:
        raise ValueError(f"fundamental {f0:g} Hz is outside the spectrum [{f[0]:g}, {f[-1]:g}] Hz.")
    df = float(f[1] - f[0])

    def tol(k: int) -> float:
        if tol_hz is not None:
            return float(tol_hz)
        return max(2.0 * df, float(bin_hz) if bin_hz else 0.0, 0.01 * k * f0)

    def window(k: int):
        return int(np.ceil((k * f0 - tol(k) - f[0]) / df)), int(np.floor((k * f0 + tol(k) - f[0]) / df))

    i0 = _highest_local_max(amp, *window(1))
    if i0 is None:
        raise ValueError(f"no peak within ±{tol(1):g} Hz of the fundamental {f0:g} Hz; pass the measured peak "
                         f"(spectrum_peaks) or a larger tol_hz.")
    _, a0 = _refine_peak(f, amp, i0)
    out = []
    for k in range(2, int(max_order) + 1):
        if k * f0 + tol(k) > f[-1]:
            break
        i = _highest_local_max(amp, *window(k))
        if i is None:
            continue
        fk, ak = _refine_peak(f, amp, i)
        if ak > rel_height * a0:
            out.append({"order": k, "expected_hz": k * f0, "found_hz": fk, "amplitude": ak,
                        "ratio_to_fundamental": ak / a0})
    return out


_HISTORY_UNITS = {"u": "m", "v": "mpers", "a": "mpers2"}


def _history_header(path: str) -> tuple[list[str], int]:
    """Column names of a history CSV and the number of lines before the data."""
    with open(path) as fh:
        for n, line in enumerate(fh):
            if not line.startswith("#"):
                return [c.strip() for c in line.strip().split(",")], n + 1
    raise ValueError(f"{path}: no header line (column names) found; is this a warpcrack history.csv?")


def _history_sets(cols: list[str]) -> list[str]:
    """Set names present in history columns named ``<set>_<q><c>_<unit>``."""
    sets = []
    for q, unit in _HISTORY_UNITS.items():
        for c in "xyz":
            tail = f"_{q}{c}_{unit}"
            sets += [col[:-len(tail)] for col in cols if col.endswith(tail)]
    return sorted(set(sets))


def read_history_column(history_csv: str, set_name: str, quantity: str = "a", component: str = "z",
                        t_min: float = 0.0):
    """One set-mean column of the nodal history CSV the solver writes (``history.csv``).

    The file has '#' comment lines, then the column names ``t_s,<set>_<q><c>_<unit>,...`` with q in u, v, a,
    c in x, y, z and unit m, mpers, mpers2 (per-node columns ``n<id>_<q><c>`` are also found with set_name
    ``n<id>``), then rows.

    Args:
        history_csv: Path of the CSV file.
        set_name: Node-set name (as given to the history output).
        quantity: 'u' [m], 'v' [m/s] or 'a' [m/s²].
        component: 'x', 'y' or 'z'.
        t_min: Drop samples before this time [s] (e.g. the forced part of the response).

    Returns:
        (t [s], values [m, m/s or m/s²]).

    Raises:
        ValueError: Unknown quantity/component, set not in the file (the message lists the sets that are), or
            no samples at t >= t_min.
    """
    if quantity not in _HISTORY_UNITS:
        raise ValueError(f"quantity must be one of {sorted(_HISTORY_UNITS)} (u [m], v [m/s], a [m/s^2]), "
                         f"got {quantity!r}.")
    if component not in ("x", "y", "z"):
        raise ValueError(f"component must be 'x', 'y' or 'z', got {component!r}.")
    path = os.fspath(history_csv)
    cols, skip = _history_header(path)
    if "t_s" not in cols:
        raise ValueError(f"{path}: no 't_s' column in the header {cols[:6]}...; is this a warpcrack history.csv?")
    prefix = f"{set_name}_{quantity}{component}"
    match = [j for j, c in enumerate(cols) if c == prefix or c.startswith(prefix + "_")]
    if not match:
        sets = _history_sets(cols)
        raise ValueError(f"{path}: no column for set '{set_name}', {quantity}{component} (looked for "
                         f"'{prefix}_*'); sets in this file: {', '.join(sets) if sets else '(none)'}.")
    data = np.loadtxt(path, delimiter=",", skiprows=skip, comments="#", ndmin=2)
    if data.shape[0] == 0 or data.shape[1] != len(cols):
        raise ValueError(f"{path}: {data.shape[0]} data rows of {data.shape[1] if data.size else 0} columns for a "
                         f"header of {len(cols)} columns; is the run still writing, or the file truncated?")
    t = data[:, cols.index("t_s")]
    x = data[:, match[0]]
    keep = t >= t_min
    if not keep.any():
        raise ValueError(f"{path}: no samples at t >= t_min = {t_min:g} s (the history ends at {t[-1]:g} s).")
    return t[keep], x[keep]


def spectrum_of_history(history_csv: str, set_name: str, quantity: str = "a", component: str = "z",
                        t_min: float = 0.0, **kw):
    """Amplitude spectrum of one set-mean column of a solver history CSV.

    Args:
        history_csv: Path of ``history.csv``.
        set_name: Node-set name.
        quantity: 'u' [m], 'v' [m/s] or 'a' [m/s²].
        component: 'x', 'y' or 'z'.
        t_min: Drop samples before this time [s], e.g. to keep only the free vibration after a pulse.
        **kw: Passed to ``amplitude_spectrum`` (window, pad, detrend).

    Returns:
        (f [Hz], amplitude [m, m/s or m/s²], bin width of the unpadded record [Hz]).

    Raises:
        ValueError: See ``read_history_column``.
    """
    t, x = read_history_column(history_csv, set_name, quantity, component, t_min)
    return amplitude_spectrum(t, x, **kw)


_CURVE_COLORS = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown", "tab:pink",
                 "tab:olive", "tab:cyan")
_LINE_STYLES = (("tab:red", "--"), ("tab:green", ":"), ("tab:purple", "-."), ("tab:brown", (0, (5, 2, 1, 2))),
                ("tab:gray", (0, (1, 1))), ("tab:olive", (0, (8, 3))))


def plot_spectra(curves, path, *, modal_lines=None, harmonics=None, fmin: float = 0.0, fmax: float | None = None,
                 logy: bool = True, title: str | None = None, ylabel: str = "amplitude",
                 xlabel: str = "frequency [Hz]") -> str:
    """Overlay amplitude spectra (or FRFs) with modal frequencies and harmonics; save a PNG.

    Args:
        curves: List of dicts ``{label, f [Hz], amp, style (optional linestyle), color (optional)}``.
        path: PNG file to write (its directory must exist).
        modal_lines: Dict label → list of frequencies [Hz], drawn as vertical lines, one colour and line style and
            one legend entry per label, e.g. ``{'modal, crack open': [...], 'modal, crack closed': [...]}``.
        harmonics: List of dicts as from ``find_harmonics``; each is marked at (found_hz, amplitude) and
            labelled k·f0.
        fmin: Left end of the frequency axis [Hz].
        fmax: Right end [Hz] (default: the highest frequency of the curves).
        logy: Logarithmic amplitude axis (the lowest 5 decades below the highest value shown are drawn).
        title: Figure title.
        ylabel: Amplitude-axis label (say the unit).
        xlabel: Frequency-axis label.

    Returns:
        The path written, as a string.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if not curves:
        raise ValueError("plot_spectra: no curves given.")
    if fmax is None:
        fmax = max(float(np.max(c["f"])) for c in curves)
    fig, ax = plt.subplots(figsize=(8, 4.5))
    top, bottom = 0.0, np.inf
    for n, c in enumerate(curves):
        f = np.asarray(c["f"], dtype=float)
        a = np.asarray(c["amp"], dtype=float)
        ax.plot(f, a, linestyle=c.get("style", "-"), color=c.get("color", _CURVE_COLORS[n % len(_CURVE_COLORS)]),
                lw=1.3, label=c.get("label"))
        shown = a[(f >= fmin) & (f <= fmax) & np.isfinite(a) & (a > 0)]
        if shown.size:
            top, bottom = max(top, float(shown.max())), min(bottom, float(shown.min()))
    for n, (label, freqs) in enumerate((modal_lines or {}).items()):
        color, style = _LINE_STYLES[n % len(_LINE_STYLES)]
        for j, fr in enumerate(fr for fr in np.atleast_1d(freqs) if fmin <= fr <= fmax):
            ax.axvline(fr, color=color, linestyle=style, lw=1.1, alpha=0.9, label=label if j == 0 else None)
    if harmonics:
        hf = np.array([h["found_hz"] for h in harmonics], dtype=float)
        ha = np.array([h["amplitude"] for h in harmonics], dtype=float)
        f0 = harmonics[0]["expected_hz"] / harmonics[0]["order"]
        ax.plot(hf, ha * (1.5 if logy else 1.05), "v", color="black", ms=6,
                label=f"harmonics $k f_0$ ($f_0$ = {f0:.4g} Hz)")
        for h, x, y in zip(harmonics, hf, ha):
            if fmin <= x <= fmax:
                ax.annotate(f"${h['order']}f_0$", (x, y * (1.5 if logy else 1.05)), textcoords="offset points",
                            xytext=(0, 6), ha="center", fontsize=9)
    ax.set_xlim(fmin, fmax)
    if logy:
        ax.set_yscale("log")
        if top > 0:
            ax.set_ylim(max(bottom, top * 1e-5), top * 4.0)
    elif top > 0:
        ax.set_ylim(0.0, top * 1.15)
    ax.set_xlabel(xlabel, fontsize=11)
    ax.set_ylabel(ylabel, fontsize=11)
    ax.tick_params(labelsize=10)
    ax.grid(True, which="major", alpha=0.3)
    if title:
        ax.set_title(title, fontsize=12)
    ax.legend(fontsize=9, loc="best", framealpha=0.85)
    fig.tight_layout()
    path = os.fspath(path)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def _fmt(x, spec: str = ".2f") -> str:
    return "-" if x is None or not np.isfinite(x) else format(x, spec)


def compare_spectra_table(entries) -> str:
    """Plain-text table of the measured peaks of each curve against modal frequencies (for CLI output).

    With both modal lists, mode i open is paired with mode i closed; each peak is set against the pair nearest to
    it (distance to the interval between the two) and shown with the pair, its bilinear frequency and its position
    ``s = (f - f_o)/(f_c - f_o)`` (0: crack open, 1: closed; a breathing crack gives 0 < s < 1). With one list,
    the nearest modal frequency and the difference in percent are shown.

    Args:
        entries: List of dicts ``{label, peaks_hz, modal_open_hz (optional), modal_closed_hz (optional)}``, all
            frequencies in Hz.

    Returns:
        The table, lines joined with newlines (no trailing newline).
    """
    head = ["curve", "#", "peak [Hz]", "open [Hz]", "d_open %", "closed [Hz]", "d_closed %", "bilinear [Hz]", "s"]
    rows = []
    for e in entries:
        peaks = np.atleast_1d(np.asarray(e.get("peaks_hz", []), dtype=float))
        fo = np.atleast_1d(np.asarray(e["modal_open_hz"], dtype=float)) if e.get("modal_open_hz") is not None \
            else np.zeros(0)
        fc = np.atleast_1d(np.asarray(e["modal_closed_hz"], dtype=float)) if e.get("modal_closed_hz") is not None \
            else np.zeros(0)
        if peaks.size == 0:
            rows.append([str(e.get("label", "")), "-", "(no peaks)"] + ["-"] * 6)
            continue
        for n, p in enumerate(np.sort(peaks)):
            o = c = b = s = None
            if fo.size and fc.size:
                m = min(fo.size, fc.size)
                lo, hi = np.minimum(fo[:m], fc[:m]), np.maximum(fo[:m], fc[:m])
                j = int(np.argmin(np.maximum(lo - p, 0.0) + np.maximum(p - hi, 0.0) + 1e-9 * np.abs(p - lo)))
                o, c = float(fo[j]), float(fc[j])
                b = bilinear_frequency(o, c)
                s = (p - o) / (c - o) if c != o else None
            else:
                if fo.size:
                    o = float(fo[np.argmin(np.abs(fo - p))])
                if fc.size:
                    c = float(fc[np.argmin(np.abs(fc - p))])
            rows.append([str(e.get("label", "")) if n == 0 else "", str(n + 1), _fmt(p), _fmt(o),
                         _fmt(100.0 * (p / o - 1.0) if o else None, "+.2f"), _fmt(c),
                         _fmt(100.0 * (p / c - 1.0) if c else None, "+.2f"), _fmt(b), _fmt(s, ".3f")])
    widths = [max(len(h), *(len(r[i]) for r in rows)) if rows else len(h) for i, h in enumerate(head)]

    def line(cells):
        return "  ".join(cell.ljust(w) if i == 0 else cell.rjust(w) for i, (cell, w) in enumerate(zip(cells, widths)))

    out = [line(head), "  ".join("-" * w for w in widths)] + [line(r) for r in rows]
    return "\n".join(x.rstrip() for x in out)
