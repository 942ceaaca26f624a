"""Amplitude-frequency curves of response histories and peak picking (scipy.signal)."""

from __future__ import annotations

import numpy as np

__all__ = ["amplitude_spectrum", "spectrum_peaks", "resample_uniform"]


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


def spectrum_peaks(f, amp, count: int = 5, fmin: float = 0.0, fmax: float | None = None, rel_height: float = 0.01):
    """Frequencies [Hz] of the ``count`` highest local maxima (parabolic refinement), sorted by frequency.

    Peaks lower than ``rel_height`` × the highest peak in [fmin, fmax] are ignored.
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
    pk = pk[np.argsort(seg[pk])[::-1][:count]]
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
