"""warpcrack.spectra on synthetic signals: amplitude calibration, peak picking, FRF of a single-dof oscillator,
harmonics of a bilinear (breathing-crack) oscillator, history CSV reading and the spectrum plot."""

import numpy as np
import pytest

from warpcrack.spectra import (amplitude_spectrum, bilinear_frequency, compare_spectra_table, find_harmonics, frf,
                               plot_spectra, spectrum_of_history, spectrum_peaks)

PEAK_FREQ_BINS = 0.1  # refined peak frequency within a tenth of the unpadded bin
PEAK_HEIGHT_REL = 0.02  # Hann coherent-gain correction: a sinusoid's peak height within 2 %
STATIC_COMPLIANCE_REL = 0.05  # FRF at low frequency vs 1/k
BILINEAR_REL = 0.01  # measured fundamental vs 2 f_o f_c / (f_o + f_c)
HARMONIC_FLOOR = 1e-3  # relative height below which a "harmonic" is leakage


def test_sine_peak_frequency_and_height():
    """A sinusoid over a non-integer number of periods: frequency within bin/10, height within 2 % of A."""
    fs, f0, amp0 = 2000.0, 47.3, 2.5
    t = np.arange(1537) / fs  # 36.35 periods
    f, amp, bin_hz = amplitude_spectrum(t, amp0 * np.sin(2 * np.pi * f0 * t + 0.4))
    assert bin_hz == pytest.approx(fs / t.size)
    (peak,) = spectrum_peaks(f, amp, count=1)
    assert abs(peak - f0) < PEAK_FREQ_BINS * bin_hz
    near = np.abs(f - f0) < bin_hz
    assert amp[near].max() == pytest.approx(amp0, rel=PEAK_HEIGHT_REL)


def test_two_tones_both_found():
    fs = 5000.0
    t = np.arange(5000) / fs
    x = np.sin(2 * np.pi * 100.0 * t) + 0.1 * np.sin(2 * np.pi * 630.0 * t)
    f, amp, bin_hz = amplitude_spectrum(t, x)
    peaks = spectrum_peaks(f, amp, count=2)
    assert peaks.size == 2
    assert abs(peaks[0] - 100.0) < bin_hz and abs(peaks[1] - 630.0) < bin_hz


def _sdof_half_sine(zeta: float, duration_s: float):
    """Single-dof oscillator (m, c, k) struck by a 2 ms half-sine of 100 N; response by scipy.signal.lsim."""
    from scipy.signal import lsim

    m, fn = 2.0, 50.0
    k = m * (2 * np.pi * fn) ** 2
    c = 2 * zeta * np.sqrt(k * m)
    fs, tp = 10_000.0, 2e-3
    t = np.arange(int(duration_s * fs)) / fs
    force = np.where(t <= tp, 100.0 * np.sin(np.pi * t / tp), 0.0)
    _, y, _ = lsim(([1.0], [m, c, k]), force, t)
    return t, y, force, k, fn


@pytest.mark.parametrize("zeta, duration_s", [(0.02, 2.0), (0.0, 0.3)])
def test_frf_of_single_dof_oscillator(zeta, duration_s):
    """Peak at f_n within one bin and static compliance 1/k within 5 %, also for an undamped response that has
    not decayed by the end of the record (the exponential window handles that)."""
    t, y, force, k, fn = _sdof_half_sine(zeta, duration_s)
    f, H, bin_hz = frf(t, y, force)
    band = (f > 0.2 * fn) & (f < 3 * fn)
    f_peak = f[band][np.nanargmax(H[band])]
    assert abs(f_peak - fn) < bin_hz
    low = np.argmin(np.abs(f - 0.05 * fn))
    assert H[low] == pytest.approx(1.0 / k, rel=STATIC_COMPLIANCE_REL)


def test_frf_is_nan_at_zeros_of_the_pulse_spectrum():
    """With a boxcar window the half-sine's spectral zeros (at (2j+1)/(2 t_p), j >= 1) stay deep, and H is NaN
    where |F| < 1e-6 max |F|; below the first zero it is finite."""
    t, y, force, _, _ = _sdof_half_sine(0.05, 2.0)
    f, H, _ = frf(t, y, force, window="boxcar")
    assert np.isnan(H).any()
    assert np.isfinite(H[(f > 1.0) & (f < 200.0)]).all()


def _bilinear_free_vibration(f_open: float, f_closed: float, fs: float, duration_s: float):
    """Free vibration of m x'' + k(x) x = 0 with k = k_open for x > 0 and k_closed for x < 0 (central
    difference, dt = 1/fs)."""
    w_o2, w_c2 = (2 * np.pi * f_open) ** 2, (2 * np.pi * f_closed) ** 2
    dt = 1.0 / fs
    n = int(duration_s * fs)
    x = np.empty(n)
    x[0], v_half = 0.0, 1.0  # start at equilibrium with unit velocity
    for i in range(n - 1):
        x[i + 1] = x[i] + dt * v_half
        v_half -= dt * (w_o2 if x[i + 1] > 0.0 else w_c2) * x[i + 1]
    return np.arange(n) * dt, x


def test_bilinear_oscillator_frequency_and_harmonics():
    f_o, f_c = 80.0, 120.0
    t, x = _bilinear_free_vibration(f_o, f_c, fs=20_000.0, duration_s=1.0)
    f, amp, bin_hz = amplitude_spectrum(t, x)
    fb = bilinear_frequency(f_o, f_c)
    assert fb == pytest.approx(96.0)
    (f0,) = spectrum_peaks(f, amp, count=1)
    assert f0 == pytest.approx(fb, rel=BILINEAR_REL)
    assert f_o < f0 < f_c
    harmonics = find_harmonics(f, amp, f0, max_order=4, bin_hz=bin_hz)
    orders = [h["order"] for h in harmonics]
    assert 2 in orders and 3 in orders
    for h in harmonics:
        assert abs(h["found_hz"] - h["order"] * f0) < 2 * bin_hz
        assert HARMONIC_FLOOR < h["ratio_to_fundamental"] < 1.0


def test_pure_sine_has_no_harmonics():
    fs, f0 = 5000.0, 96.0
    t = np.arange(int(1.013 * fs)) / fs
    f, amp, bin_hz = amplitude_spectrum(t, np.sin(2 * np.pi * f0 * t))
    (peak,) = spectrum_peaks(f, amp, count=1)
    assert find_harmonics(f, amp, peak, rel_height=HARMONIC_FLOOR, bin_hz=bin_hz) == []


def _write_history(path, t, columns):
    """A history CSV in the solver's format: one '#' line, the column names, then rows."""
    names = ["t_s"] + list(columns)
    with open(path, "w") as fh:
        fh.write("# warpcrack nodal history: set means; units t [s], u [m], v [m/s], a [m/s^2]\n")
        fh.write(",".join(names) + "\n")
        np.savetxt(fh, np.column_stack([t] + [columns[n] for n in columns]), delimiter=",", fmt="%.9g")


def test_spectrum_of_history_reads_solver_csv(tmp_path):
    fs, f0 = 4000.0, 130.0
    t = np.arange(4000) / fs
    cols = {}
    for s in ("tip", "crack_mouth"):
        for q, unit in (("u", "m"), ("v", "mpers"), ("a", "mpers2")):
            for c in "xyz":
                cols[f"{s}_{q}{c}_{unit}"] = np.zeros_like(t)
    cols["crack_mouth_az_mpers2"] = np.where(t < 0.1, 50.0, 0.0) + 3.0 * np.sin(2 * np.pi * f0 * t)
    path = tmp_path / "history.csv"
    _write_history(path, t, cols)

    f, amp, bin_hz = spectrum_of_history(path, "crack_mouth", "a", "z", t_min=0.1)
    assert bin_hz == pytest.approx(fs / 3600, rel=1e-3)  # the forced first 0.1 s is dropped
    (peak,) = spectrum_peaks(f, amp, count=1)
    assert abs(peak - f0) < PEAK_FREQ_BINS * bin_hz
    assert amp.max() == pytest.approx(3.0, rel=PEAK_HEIGHT_REL)

    with pytest.raises(ValueError, match="crack_mouth, tip"):
        spectrum_of_history(path, "root")
    with pytest.raises(ValueError, match="quantity"):
        spectrum_of_history(path, "tip", quantity="s")


def test_plot_spectra_writes_a_nonblank_png(tmp_path):
    from PIL import Image

    f_o, f_c = 80.0, 120.0
    t, x = _bilinear_free_vibration(f_o, f_c, fs=5000.0, duration_s=0.5)
    f, amp, bin_hz = amplitude_spectrum(t, x)
    (f0,) = spectrum_peaks(f, amp, count=1)
    harmonics = find_harmonics(f, amp, f0, bin_hz=bin_hz)
    ts = np.arange(2500) / 5000.0
    fs_, amp_s, _ = amplitude_spectrum(ts, 0.004 * np.sin(2 * np.pi * f_c * ts))
    out = plot_spectra([{"label": "breathing crack", "f": f, "amp": amp},
                        {"label": "crack closed", "f": fs_, "amp": amp_s, "style": "--"}],
                       tmp_path / "spectra.png",
                       modal_lines={"modal, crack open": [f_o, 3.1 * f_o], "modal, crack closed": [f_c]},
                       harmonics=harmonics, fmax=600.0, title="bilinear oscillator", ylabel="amplitude [m]")
    assert out == str(tmp_path / "spectra.png")
    img = Image.open(out).convert("RGB")
    assert np.asarray(img.convert("L")).std() > 5.0
    assert len(img.getcolors(maxcolors=1 << 20)) > 20


def test_compare_spectra_table():
    table = compare_spectra_table([
        {"label": "tip", "peaks_hz": [95.5], "modal_open_hz": [80.0], "modal_closed_hz": [120.0]},
        {"label": "intact", "peaks_hz": [120.3], "modal_closed_hz": [120.0]},
    ])
    lines = table.splitlines()
    assert len(lines) == 4 and "peak [Hz]" in lines[0]
    assert "96.00" in lines[2] and "0.388" in lines[2]  # bilinear frequency and position between open/closed
    assert "+0.25" in lines[3]


def test_window_sidelobes_are_not_peaks():
    """With the bin width given, the Hann sidelobes around a strong peak are not reported as modes."""
    from warpcrack.spectra import amplitude_spectrum, spectrum_peaks

    t = np.arange(0, 0.06, 2e-5)
    x = np.sin(2 * np.pi * 138.7 * t) * np.exp(-t / 0.2) + 0.2 * np.sin(2 * np.pi * 604.0 * t)
    f, amp, bin_hz = amplitude_spectrum(t, x)
    peaks = spectrum_peaks(f, amp, count=8, fmin=2 * bin_hz, fmax=2000.0, bin_hz=bin_hz)
    assert len(peaks) == 2
    assert abs(peaks[0] - 138.7) < 0.2 * bin_hz and abs(peaks[1] - 604.0) < 0.2 * bin_hz
