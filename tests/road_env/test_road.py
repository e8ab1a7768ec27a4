"""Tests of road_env.road: ISO 8608 classes and PSD, FFT synthesis, the paper's filtered noise, profiles.

Statistical tests are seeded (deterministic), and their tolerances are sized so that they would also pass for
other seeds with overwhelming probability: for FFT synthesis with Gaussian coefficients on a periodic record
the periodogram of bin k is exactly ``P_k·E_k/Δn`` with ``E_k ~ Exp(1)`` independent, so the relative standard
deviation of a power-weighted average over a set of bins and M records is ``sqrt(Σp_k² / (Σp_k)² / M)``.
Each test computes that σ and checks its tolerance is at least ``Z_SAFE`` σ (4.5σ: two-sided p ≈ 7e-6 per
comparison).
"""

from __future__ import annotations

import dataclasses
import math
import pickle

import numpy as np
import pytest
import scipy.fft
import scipy.signal
from scipy.special import k1

from road_env.road import (
    COHERENCE_TF_DEN,
    COHERENCE_TF_NUM,
    DEFAULT_BAND,
    GD_N0,
    ISO_CLASSES,
    N0,
    RoadProfile,
    bin_powers,
    class_bounds,
    classify,
    coherence,
    coherence_state_space,
    coherence_transfer_functions,
    estimate_psd,
    fft_length,
    filtered_white_noise,
    fit_class,
    fit_coherence_tf,
    fit_gd_n0,
    gd_n0,
    generate_road,
    interp_uniform,
    iso_psd,
    synthesize_elevations,
    validate_band,
)

Z_SAFE = 4.5
LO, HI = DEFAULT_BAND
# Octaves [LO·2^k, LO·2^(k+1)] inside the default band: 0.011 … 2.816 cycles/m (8 octaves).
OCTAVES = [(LO * 2**k, LO * 2 ** (k + 1)) for k in range(8)]


def band_integral(gd: float, lo: float = LO, hi: float = HI) -> float:
    """∫_lo^hi Gd(n0)(n/n0)^-2 dn, written out independently of the library."""
    return gd * N0**2 * (1.0 / lo - 1.0 / hi)


def rel_sigma(weights: np.ndarray, m: int) -> float:
    """Relative std of a power-weighted mean of independent Exp(1) variables, over m records."""
    w = np.asarray(weights, dtype=float)
    return math.sqrt(np.sum(w**2) / np.sum(w) ** 2 / m)


# --------------------------------------------------------------------------------------- ISO tables
def test_class_table_and_bounds():
    assert ISO_CLASSES == ("A", "B", "C", "D", "E", "F", "G", "H")
    expected = dict(zip(ISO_CLASSES, [16, 64, 256, 1024, 4096, 16384, 65536, 262144], strict=True))
    for c, v in expected.items():
        assert gd_n0(c) == pytest.approx(v * 1e-6, rel=1e-12)
        assert GD_N0[c] == pytest.approx(v * 1e-6, rel=1e-12)
    assert class_bounds("B") == pytest.approx((32e-6, 128e-6))  # not roadprofile's A = 32e-6
    assert class_bounds("A") == pytest.approx((8e-6, 32e-6))


@pytest.mark.parametrize("c", ISO_CLASSES)
def test_classify_geometric_mean_and_bounds(c):
    lo, hi = class_bounds(c)
    assert classify(gd_n0(c)) == c
    assert classify(lo * 1.0001) == c
    assert classify(hi * 0.9999) == c


def test_classify_edges():
    assert classify(32e-6) == "B"  # half-open bounds: a shared bound belongs to the rougher class
    assert classify(1e-9) == "A"  # below the table
    assert classify(10.0) == "H"  # above the table


def test_iso_psd_line():
    n = np.array([0.011, 0.1, 1.0, 2.83])
    np.testing.assert_allclose(iso_psd(n, "C"), 256e-6 * (n / 0.1) ** -2, rtol=1e-13)
    assert iso_psd(0.1, 3e-5) == pytest.approx(3e-5)
    np.testing.assert_allclose(iso_psd(n, "A", w=3.0), 16e-6 * (n / 0.1) ** -3, rtol=1e-13)


def test_coherence_formula():
    n = np.array([0.0, 0.01, 0.1, 0.5, 2.0])
    x = 2 * np.pi * 1.22 * n[1:]
    g = coherence(n, 1.22)
    assert g[0] == 1.0
    np.testing.assert_allclose(g[1:], x * k1(x), rtol=1e-13)
    assert np.all(np.diff(g) < 0) and np.all(g >= 0)
    assert coherence(-0.1, 1.22) == pytest.approx(coherence(0.1, 1.22))  # even in n


# -------------------------------------------------------------------------------- FFT synthesis PSD
@pytest.mark.parametrize("c", ISO_CLASSES)
def test_fft_psd_follows_iso_per_octave(c):
    """Averaged periodogram within ±10 % of the ISO line in every octave of the band, both tracks."""
    dx, n_points, m = 0.1, 8192, 300
    assert fft_length(n_points, dx) == n_points  # periodic records: the boxcar periodogram is exact per bin
    elev = synthesize_elevations(
        c, n_points, dx, np.random.default_rng(100 + ISO_CLASSES.index(c)), n_records=m
    )
    iso_max_dev = []
    for t in range(2):
        n, G = estimate_psd(elev[:, t], dx, nperseg=n_points, window="boxcar")
        for lo, hi in OCTAVES:
            sel = (n >= lo) & (n < hi)
            ref = iso_psd(n[sel], c)
            assert Z_SAFE * rel_sigma(ref, m) <= 0.10  # the tolerance is statistically safe
            ratio = G[sel].mean() / ref.mean()
            iso_max_dev.append(abs(ratio - 1))
            assert ratio == pytest.approx(1.0, abs=0.10), (c, t, lo, hi)
        # nothing outside the band (up to rounding)
        outside = (n < LO * 0.9) | (n > HI * 1.01)
        assert G[outside].max() < 1e-12 * G[n >= LO].max()
    assert max(iso_max_dev) < 0.10


def test_fft_psd_cropped_records_hann_welch():
    """Cropped (non-periodic) records, Hann-windowed Welch estimate; octaves resolved by the segment."""
    dx, n_points, m, seg = 0.1, 6000, 200, 2048
    assert fft_length(n_points, dx) > n_points  # padded then cropped
    elev = synthesize_elevations("C", n_points, dx, np.random.default_rng(7), n_records=m)
    n, G = estimate_psd(elev, dx, nperseg=seg)
    for lo, hi in OCTAVES[2:]:  # from 0.044 cycles/m: >= 9 Welch bins of 1/(seg·dx) per octave
        sel = (n >= lo) & (n < hi)
        assert G[sel].mean() / iso_psd(n[sel], "C").mean() == pytest.approx(1.0, abs=0.10), (lo, hi)


# ----------------------------------------------------------------------------------------- variance
@pytest.mark.parametrize(("n_fft", "dx", "band"), [(8192, 0.1, DEFAULT_BAND), (7291, 0.02, (0.03, 1.7))])
def test_bin_powers_sum_to_band_integral(n_fft, dx, band):
    p = bin_powers(n_fft, dx, 64e-6, band)
    assert p.sum() == pytest.approx(band_integral(64e-6, *band), rel=1e-12)
    n = np.arange(p.size) / (n_fft * dx)
    assert np.all(p[(n < band[0] - 0.5 / (n_fft * dx)) | (n > band[1] + 0.5 / (n_fft * dx))] == 0)


def test_variance_equals_psd_integral():
    dx, n_points, m = 0.1, 8192, 300
    gd = GD_N0["D"]
    elev = synthesize_elevations(gd, n_points, dx, np.random.default_rng(11), n_records=m, n_tracks=1)
    ref = band_integral(gd)
    # Per periodic record the mean square is Σ P_k E_k: its relative std is rel_sigma(P, 1).
    n = np.arange(1, n_points // 2) / (n_points * dx)
    p = np.where((n >= LO) & (n <= HI), iso_psd(n, gd), 0.0)
    tol = Z_SAFE * rel_sigma(p, m)
    assert tol < 0.06
    var = np.mean(elev**2)
    assert var == pytest.approx(ref, rel=tol)
    # Both tracks, cropped records: expectation is the same at every sample.
    elev2 = synthesize_elevations(gd, 3000, dx, np.random.default_rng(12), n_records=m)
    assert np.mean(elev2**2) == pytest.approx(ref, rel=2 * tol)


def test_nyquist_bin_gets_its_power():
    """A band reaching into the Nyquist cell: that real bin is scaled separately."""
    dx, n_points, m, band, gd = 0.1, 160, 4000, (0.5, 4.9998), 1e-3
    assert fft_length(n_points, dx, band) == n_points
    p = bin_powers(n_points, dx, gd, band)
    assert p[-1] > 0
    elev = synthesize_elevations(
        gd, n_points, dx, np.random.default_rng(3), n_records=m, n_tracks=1, band=band
    )
    X = scipy.fft.rfft(elev[:, 0], axis=-1)
    assert np.abs(X[:, -1].imag).max() < 1e-9 * np.abs(X[:, -1].real).max()
    est = np.mean((X[:, -1].real / n_points) ** 2)
    assert est == pytest.approx(p[-1], rel=Z_SAFE * math.sqrt(2 / m))
    interior = np.mean(np.abs(X[:, 20] / n_points) ** 2) * 2  # |X_k|² = (N/2)²·P_k·(a² + b²)
    assert interior == pytest.approx(p[20], rel=Z_SAFE * math.sqrt(1 / m))


# ---------------------------------------------------------------------------------------- coherence
COH_BANDS = [(0.02, 0.05), (0.05, 0.1), (0.1, 0.2), (0.2, 0.4), (0.4, 0.8)]


def pooled_msc(elev: np.ndarray, dx: float, nperseg: int) -> tuple[np.ndarray, np.ndarray]:
    """Magnitude-squared coherence of track 0 and 1 from cross-spectra averaged over all records and segments.

    (``scipy.signal.coherence`` per record and then averaged would be biased up by ≈ 1/segments.)
    """
    kw = {"fs": 1 / dx, "nperseg": nperseg, "axis": -1}
    n, sxy = scipy.signal.csd(elev[:, 0], elev[:, 1], **kw)
    _, sxx = scipy.signal.welch(elev[:, 0], **kw)
    _, syy = scipy.signal.welch(elev[:, 1], **kw)
    return n, np.abs(sxy.mean(0)) ** 2 / (sxx.mean(0) * syy.mean(0))


def test_fft_coherence_follows_gamma():
    dx, n_points, m, track = 0.1, 8192, 100, 1.22
    elev = synthesize_elevations("B", n_points, dx, np.random.default_rng(5), n_records=m, track=track)
    n, msc = pooled_msc(elev, dx, 1024)
    for lo, hi in COH_BANDS:
        sel = (n >= lo) & (n < hi)
        assert msc[sel].mean() == pytest.approx((coherence(n[sel], track) ** 2).mean(), abs=0.03), (lo, hi)
    # The complex coherency itself is real and equal to γ (isotropic: zero phase, right = γ·left + …).
    kw = {"fs": 1 / dx, "nperseg": 1024, "axis": -1}
    _, sxy = scipy.signal.csd(elev[:, 0], elev[:, 1], **kw)
    _, sxx = scipy.signal.welch(elev[:, 0], **kw)
    _, syy = scipy.signal.welch(elev[:, 1], **kw)
    cohy = sxy.mean(0) / np.sqrt(sxx.mean(0) * syy.mean(0))
    for lo, hi in COH_BANDS:
        sel = (n >= lo) & (n < hi)
        assert cohy[sel].real.mean() == pytest.approx(coherence(n[sel], track).mean(), abs=0.03), (lo, hi)
        assert abs(cohy[sel].imag.mean()) < 0.03, (lo, hi)


# --------------------------------------------------------------------------- paper's filtered noise
def test_coherence_fit_reproduces_constants():
    num, den = fit_coherence_tf()
    np.testing.assert_allclose(num, COHERENCE_TF_NUM, atol=2e-6)
    np.testing.assert_allclose(den, COHERENCE_TF_DEN, atol=2e-6)
    x = np.geomspace(1e-3, 50, 2000)
    p = 1j * x
    g = np.polyval(num[::-1], p) / np.polyval(den[::-1], p)
    assert np.max(np.abs(np.abs(g) - x * k1(x))) < 0.03


def test_coherence_state_space_and_complement():
    num_g, num_c, den = coherence_transfer_functions(1.22)
    s = 1j * np.geomspace(1e-3, 1e3, 500)
    G = np.polyval(num_g[::-1], s) / np.polyval(den[::-1], s)
    H = np.polyval(num_c[::-1], s) / np.polyval(den[::-1], s)
    np.testing.assert_allclose(np.abs(G) ** 2 + np.abs(H) ** 2, 1.0, atol=1e-12)  # power complementary
    for num in (num_g, num_c):
        A, B, C, D = coherence_state_space(num, den)  # eqs. 12–14
        b, a = scipy.signal.ss2tf(A, B, C, D)
        np.testing.assert_allclose(b[0] / a[0], num[::-1] / den[2], atol=1e-12)
        np.testing.assert_allclose(a / a[0], den[::-1] / den[2], atol=1e-12)


def test_filtered_noise_psd_and_coherence():
    dx, n_points, m, seg, track = 0.05, 16384, 50, 8192, 1.22
    gd = GD_N0["C"]
    elev = filtered_white_noise(gd, n_points, dx, np.random.default_rng(21), n_records=m, track=track)
    assert elev.shape == (m, 2, n_points)
    # Exact PSD of the samples: the AR(1) q[k+1] = a·q[k] + σ·ξ[k] (continuous PSD plus its aliases).
    a = math.exp(-2 * math.pi * LO * dx)
    sigma2 = (1 - a * a) * math.pi * N0**2 * gd / (2 * LO)
    for t in range(2):
        n, G = estimate_psd(elev[:, t], dx, nperseg=seg)
        for lo, hi in OCTAVES[1:]:  # from 2·n_lo, where the shaping filter is within 20 % of the line
            sel = (n >= lo) & (n < hi)
            model = 2 * sigma2 * dx / (1 - 2 * a * np.cos(2 * np.pi * n[sel] * dx) + a * a)
            assert G[sel].mean() / iso_psd(n[sel], gd).mean() == pytest.approx(1.0, abs=0.25), (t, lo)
            assert G[sel].mean() / model.mean() == pytest.approx(1.0, abs=0.10), (t, lo)
    assert np.var(elev) == pytest.approx(np.pi * N0**2 * gd / (2 * LO), rel=0.15)
    n, msc = pooled_msc(elev, dx, 1024)
    num_g, _, den = coherence_transfer_functions(track)
    s = 2j * np.pi * n
    g2 = np.abs(np.polyval(num_g[::-1], s) / np.polyval(den[::-1], s)) ** 2
    for lo, hi in COH_BANDS:
        sel = (n >= lo) & (n < hi)
        assert msc[sel].mean() == pytest.approx(g2[sel].mean(), abs=0.03), (lo, hi)
        assert msc[sel].mean() == pytest.approx((coherence(n[sel], track) ** 2).mean(), abs=0.06), (lo, hi)


def test_generate_road_filtered_noise_and_speed():
    a = generate_road("B", 300.0, np.random.default_rng(4), method="filtered_noise")
    b = generate_road("B", 300.0, np.random.default_rng(4), method="filtered_noise", speed=16.7)
    np.testing.assert_array_equal(a.elevation, b.elevation)  # speed only re-expresses the filter in time
    assert a.elevation.shape == (2, 15001)
    c = generate_road("B", 300.0, np.random.default_rng(4))
    assert not np.allclose(a.elevation, c.elevation)


# --------------------------------------------------------------------------------- rear wheel delay
def test_rear_input_is_front_delayed_on_samples():
    dx, wb, v, dt = 0.02, 2.2, 20.0, 0.001  # v·dt = dx and wb/v = 110·dt: everything lands on samples
    road = generate_road("C", 100.0, np.random.default_rng(1), dx=dx, start=-5.0)
    t = np.arange(4000) * dt
    w = road.wheel_inputs(v * t, wb)
    assert w.shape == (4000, 4)
    k = round(wb / v / dt)
    np.testing.assert_allclose(w[k:, 2], w[:-k, 0], rtol=0, atol=1e-12)  # LR(t) = LF(t − wb/v)
    np.testing.assert_allclose(w[k:, 3], w[:-k, 1], rtol=0, atol=1e-12)  # RR(t) = RF(t − wb/v)
    j0 = round(5.0 / dx)  # s = 0 is grid sample j0
    np.testing.assert_allclose(w[:, 0], road.elevation[0, j0 : j0 + 4000], rtol=0, atol=1e-12)
    np.testing.assert_allclose(w[:, 1], road.elevation[1, j0 : j0 + 4000], rtol=0, atol=1e-12)


def test_rear_input_is_front_delayed_interpolated():
    wb, v, dt = 2.199, 60 / 3.6, 0.01
    road = generate_road("B", 250.0, np.random.default_rng(2), start=-wb)
    t = np.arange(1250) * dt
    w = road.wheel_inputs(v * t, wb)
    lf_delayed = road.elevation_at(v * (t - wb / v), 0)
    rf_delayed = road.elevation_at(v * (t - wb / v), 1)
    np.testing.assert_allclose(w[:, 2], lf_delayed, rtol=0, atol=1e-12)
    np.testing.assert_allclose(w[:, 3], rf_delayed, rtol=0, atol=1e-12)
    assert not np.allclose(w[:, 2], w[:, 0])


def test_wheel_inputs_single_track_and_forced_identical():
    road = generate_road("B", 50.0, np.random.default_rng(3))
    w1 = road.wheel_inputs(np.array([10.0, 20.0]), 2.0, n_tracks=1)
    np.testing.assert_array_equal(w1[:, 0], w1[:, 1])
    one = RoadProfile(road.elevation[0], road.dx)
    np.testing.assert_array_equal(one.wheel_inputs(np.array([10.0, 20.0]), 2.0), w1)
    with pytest.raises(ValueError, match=r"n_tracks must be None or an integer in \[1, 1\], got 2"):
        one.wheel_inputs(10.0, 2.0, n_tracks=2)


# -------------------------------------------------------------------------------------- determinism
def test_same_seed_same_road_different_seed_different():
    for method in ("fft", "filtered_noise"):
        a = generate_road("C", 200.0, np.random.default_rng(42), method=method)
        b = generate_road("C", 200.0, np.random.default_rng(42), method=method)
        c = generate_road("C", 200.0, np.random.default_rng(43), method=method)
        np.testing.assert_array_equal(a.elevation, b.elevation)
        assert not np.allclose(a.elevation, c.elevation)
    e1 = synthesize_elevations("A", 1000, 0.05, np.random.default_rng(0), n_records=3)
    e2 = synthesize_elevations("A", 1000, 0.05, np.random.default_rng(0), n_records=3)
    np.testing.assert_array_equal(e1, e2)
    assert not np.allclose(e1[0], e1[1])  # records are independent draws


# ----------------------------------------------------------------------------------- classification
@pytest.mark.parametrize("c", ISO_CLASSES)
def test_fit_class_recovers_class(c):
    road = generate_road(c, 3000.0, np.random.default_rng(ISO_CLASSES.index(c)), dx=0.05)
    cls, g = fit_class(road.elevation, road.dx)
    assert cls == c
    assert g == pytest.approx(gd_n0(c), rel=0.15)


def test_fit_gd_n0_exact_on_the_line():
    n = np.linspace(0.0, 5.0, 501)
    G = np.where(n > 0, 300e-6 * (np.maximum(n, 1e-9) / 0.1) ** -2, 0.0)
    assert fit_gd_n0(n, G) == pytest.approx(300e-6, rel=1e-12)
    with pytest.raises(ValueError, match="no PSD bins"):
        fit_gd_n0(n, G, band=(10.0, 20.0))


# --------------------------------------------------------------------------------------- bad inputs
@pytest.mark.parametrize(
    ("bad", "match"),
    [
        ("Z", r"unknown ISO 8608 road class 'Z'; valid classes: 'A', 'B', 'C', 'D', 'E', 'F', 'G', 'H'"),
        ("b", r"unknown ISO 8608 road class 'b'; valid classes: 'A'.*'H'.*did you mean 'B'\?"),
        (3, r"unknown ISO 8608 road class 3; valid classes: 'A'.*'H'"),
        (None, r"unknown ISO 8608 road class None; valid classes"),
    ],
)
def test_unknown_class(bad, match):
    with pytest.raises(ValueError, match=match):
        gd_n0(bad)
    with pytest.raises(ValueError, match=r"'A', 'B', 'C', 'D', 'E', 'F', 'G', 'H'") as err:
        generate_road(bad, 100.0, np.random.default_rng(0))
    assert repr(bad) in str(err.value)


def test_numeric_gd_range():
    with pytest.raises(ValueError, match=r"Gd\(n0\) must be finite and in \(0, 1\] m\^3.*got 3"):
        generate_road(3, 100.0, np.random.default_rng(0))
    with pytest.raises(ValueError, match=r"Gd\(n0\) must be finite and in \(0, 1\] m\^3.*got -1e-05"):
        iso_psd(0.1, -1e-5)
    with pytest.raises(ValueError, match=r"Gd\(n0\) must be finite.*got nan"):
        synthesize_elevations(float("nan"), 100, 0.05, np.random.default_rng(0))
    road = generate_road(64e-6, 10.0, np.random.default_rng(0))
    assert road.road_class is None and road.gd_n0 == 64e-6


@pytest.mark.parametrize(
    ("dx", "match"),
    [
        (0.0, r"dx must be finite and > 0 \[m\], got 0\.0"),
        (-0.02, r"dx must be finite and > 0 \[m\], got -0\.02"),
        (float("nan"), r"dx must be finite and > 0 \[m\], got nan"),
        (0.2, r"dx = 0\.2 m is too coarse for the band's upper edge 2\.83 cycles/m: need 0 < dx < .*0\.176"),
    ],
)
def test_bad_dx(dx, match):
    with pytest.raises(ValueError, match=match):
        generate_road("B", 100.0, np.random.default_rng(0), dx=dx)
    with pytest.raises(ValueError, match=match):
        filtered_white_noise("B", 100, dx, np.random.default_rng(0))


@pytest.mark.parametrize("length", [0.0, -10.0, float("nan"), float("inf")])
def test_bad_length(length):
    with pytest.raises(ValueError, match=rf"length_m must be finite and > 0 \[m\], got {length!r}"):
        generate_road("B", length, np.random.default_rng(0))


@pytest.mark.parametrize(
    ("band", "match"),
    [
        ((1.0, 1.0), r"band is empty: lo == hi == 1\.0 \[cycles/m\]; need 0 < lo < hi"),
        ((2.83, 0.011), r"band is inverted: lo = 2\.83 > hi = 0\.011 \[cycles/m\]; need 0 < lo < hi"),
        (
            (-0.1, 2.0),
            r"band lower edge must be > 0 \[cycles/m\] \(need 0 < lo < hi\), got band \(-0\.1, 2\.0\)",
        ),
        ((0.0, 2.0), r"band lower edge must be > 0 .*got band \(0\.0, 2\.0\)"),
        ((float("nan"), 2.0), r"band edges must be finite .*0 < lo < hi, got \(nan, 2\.0\)"),
        ((0.011, float("inf")), r"band edges must be finite .*got \(0\.011, inf\)"),
        ((0.011,), r"band must be a pair \(lo, hi\) \[cycles/m\] with 0 < lo < hi, got \(0\.011,\)"),
        (("a", 2.0), r"band lower edge must be a real number \[cycles/m\], got 'a'"),
    ],
)
def test_bad_band(band, match):
    with pytest.raises(ValueError, match=match):
        validate_band(band)
    with pytest.raises(ValueError, match=match):
        generate_road("B", 100.0, np.random.default_rng(0), band=band)


def test_other_bad_arguments():
    rng = np.random.default_rng(0)
    with pytest.raises(ValueError, match=r"unknown road generation method 'ifft'; valid methods: \('fft'"):
        generate_road("B", 10.0, rng, method="ifft")
    with pytest.raises(ValueError, match=r"speed must be finite and > 0 \[m/s\], got -1"):
        generate_road("B", 10.0, rng, speed=-1)
    with pytest.raises(ValueError, match=r"n_tracks must be 1 \(left\) or 2 \(left, right\), got 3"):
        synthesize_elevations("B", 100, 0.05, rng, n_tracks=3)
    with pytest.raises(ValueError, match=r"n_records must be an integer >= 1, got 0"):
        synthesize_elevations("B", 100, 0.05, rng, n_records=0)
    with pytest.raises(ValueError, match=r"n_points must be an integer >= 2, got 1"):
        synthesize_elevations("B", 1, 0.05, rng)
    with pytest.raises(ValueError, match=r"track must be finite and > 0 \[m\], got 0"):
        generate_road("B", 10.0, rng, track=0)
    with pytest.raises(TypeError, match=r"rng must be a numpy\.random\.Generator"):
        generate_road("B", 10.0, 0)
    with pytest.raises(
        ValueError, match=r"spatial frequency n must be finite and > 0 \[cycles/m\].*got 0\.0"
    ):
        iso_psd(np.array([0.0, 1.0]), "B")
    with pytest.raises(ValueError, match=r"gd_n0 must be finite and > 0 \[m\^3\], got -1"):
        classify(-1)


# -------------------------------------------------------------------------- profile & interpolation
def test_elevation_at_shapes_and_values():
    road = generate_road("D", 20.0, np.random.default_rng(8), dx=0.05, start=-1.0)
    assert road.length == pytest.approx(20.0)
    assert road.distance[0] == -1.0 and road.distance[-1] == pytest.approx(19.0)
    assert road.elevation.shape == (2, 401)
    s = np.linspace(-1.0, 19.0, 24).reshape(2, 3, 4)
    for t in range(2):
        z = road.elevation_at(s, track=t)
        assert z.shape == (2, 3, 4)
        np.testing.assert_allclose(
            z.ravel(), np.interp(s.ravel(), road.distance, road.elevation[t]), atol=1e-15
        )
    assert np.shape(road.elevation_at(3.3)) == ()
    assert road.elevation_at(road.distance[7]) == pytest.approx(road.elevation[0, 7], abs=1e-15)
    w = road.wheel_inputs(np.clip(s, 1.0, None), 2.0)  # s >= 1: the rear axle (s − 2) stays on the road
    assert w.shape == (2, 3, 4, 4)
    np.testing.assert_allclose(w[..., 3], road.elevation_at(np.clip(s, 1.0, None) - 2.0, 1), atol=1e-15)


def test_elevation_at_out_of_range():
    road = generate_road("B", 10.0, np.random.default_rng(0), dx=0.05)
    with pytest.raises(
        ValueError, match=r"distance 10\.5 m is outside the road, which covers \[0\.0, 10\.0\d*\] m"
    ):
        road.elevation_at(np.array([1.0, 10.5]))
    with pytest.raises(ValueError, match=r"distance -0\.1 m is outside the road"):
        road.elevation_at(-0.1)
    with pytest.raises(ValueError, match=r"distance nan m is outside the road"):
        road.elevation_at(float("nan"))
    with pytest.raises(ValueError, match=r"outside the road"):  # the rear axle at 1.0 − 2.2 < 0
        road.wheel_inputs(1.0, 2.2)
    with pytest.raises(ValueError, match=r"track must be an integer in \[0, 1\], got 2"):
        road.elevation_at(1.0, track=2)
    assert road.elevation_at(10.0 + 1e-12) == pytest.approx(
        road.elevation[0, -1]
    )  # rounding slack at the end


def test_interp_uniform_broadcasting():
    rng = np.random.default_rng(9)
    elev = rng.standard_normal((5, 2, 50))
    start, dx = 2.0, 0.5
    grid = start + dx * np.arange(50)
    s = rng.uniform(grid[0], grid[-1], size=(5, 2))
    out = interp_uniform(elev, start, dx, s)
    assert out.shape == (5, 2)
    ref = np.array([[np.interp(s[r, t], grid, elev[r, t]) for t in range(2)] for r in range(5)])
    np.testing.assert_allclose(out, ref, atol=1e-14)
    # a scalar distance for every record; one signal at many distances; a linear ramp is reproduced exactly
    assert interp_uniform(elev, start, dx, 7.3).shape == (5, 2)
    assert interp_uniform(elev[0, 0], start, dx, s).shape == (5, 2)
    np.testing.assert_allclose(interp_uniform(3.0 * grid - 1.0, start, dx, s), 3.0 * s - 1.0, atol=1e-12)
    # the batch simulator's layout: per-corner roads (R, 1, C, N) read at distances (R, T, C)
    corners = elev[:, [0, 1, 0, 1]]  # (5, 4, 50): LF, RF, LR, RR
    st = rng.uniform(grid[0], grid[-1], size=(5, 7, 4))
    out = interp_uniform(corners[:, None], start, dx, st)
    assert out.shape == (5, 7, 4)
    r, t, c = 3, 5, 2
    assert out[r, t, c] == pytest.approx(np.interp(st[r, t, c], grid, corners[r, c]), abs=1e-14)
    # corner 0 reads track 0: same as interpolating track 0 directly ((5, 1, N) against (5, 7))
    np.testing.assert_allclose(out[..., 0], interp_uniform(elev[:, :1, :], start, dx, st[..., 0]))


def test_road_profile_is_frozen_and_validated():
    road = generate_road("B", 10.0, np.random.default_rng(0))
    back = pickle.loads(pickle.dumps(road))
    np.testing.assert_array_equal(back.elevation, road.elevation)
    assert (back.dx, back.start, back.road_class, back.track, back.gd_n0) == (0.02, 0.0, "B", 1.22, 64e-6)
    with pytest.raises(dataclasses.FrozenInstanceError):
        road.dx = 0.1  # type: ignore[misc]
    with pytest.raises(ValueError, match="read-only"):
        road.elevation[0, 0] = 1.0
    with pytest.raises(ValueError, match=r"RoadProfile.dx must be finite and > 0 \[m\], got -1"):
        RoadProfile(np.zeros((2, 10)), dx=-1)
    with pytest.raises(ValueError, match=r"RoadProfile.road_class must be None or one of"):
        RoadProfile(np.zeros((2, 10)), dx=0.1, road_class="b")
    with pytest.raises(
        ValueError, match=r"shape \(n_tracks, N\) with n_tracks 1 or 2 and N >= 2, got shape \(2, 1\)"
    ):
        RoadProfile(np.zeros((2, 1)), dx=0.1)
    with pytest.raises(ValueError, match=r"got shape \(3, 10\)"):
        RoadProfile(np.zeros((3, 10)), dx=0.1)
    with pytest.raises(ValueError, match="NaN or inf"):
        RoadProfile(np.full((2, 3), np.nan), dx=0.1)
