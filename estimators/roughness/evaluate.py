"""Held-out evaluation of the roughness summary on simulated logs: is Gd(n0), the class and the IRI unbiased?

Protocol (the issue's): 60 s logs of the paper's full car, Gd(n0) drawn log-uniformly inside each ISO class
A–E, speed uniform in 30–100 km/h, 5 % sensor noise. Gd(n0) truth is the drawn value; IRI truth is
:func:`estimators.evaluation.metrics.iri` of the true front-left road of the whole log, sampled every ``v·dt``.
``road_env.simulate`` draws roads by class letter; the record is then scaled by ``√(Gd/Gd_class)`` (road, channels
and noise alike), which is exact for the linear car with noise proportional to the channel RMS.

Methods compared (``METHODS``):

``estimate_fit``
    What ``road-env estimate`` reports today: the shipped estimator's road estimate, its Welch PSD fitted by least
    squares in log (w = 2) over 1–8 Hz at the log's speed after a 5 s warm-up, and the IRI of the estimated
    profile.
``estimate_calibrated``
    (a) The same estimate with its temporal PSD divided by the estimator's per-frequency power gain
    ``E[G_est]/E[G_road]``, measured on simulations of the nominal car at 30, 40, …, 100 km/h with seeds disjoint
    from the evaluation's (``fit_seed``) and interpolated linearly in speed; Gd(n0) is the mean of the calibrated
    levels over 1–8 Hz, IRI the ISO road's of that Gd(n0).
``acceleration_logfit``
    (b) Gd(n0) from the acceleration spectra through the car's transfer function: the Welch-averaged levels S/P
    fitted by least squares in log (their geometric mean over bins and channels, as ``road_env.road.fit_gd_n0``
    fits a PSD), the IRI of the ISO road of that Gd(n0).
``acceleration_spectra``
    (b, shipped) :func:`estimators.roughness.roughness_summary`: the arithmetic mean of the levels S/P, which is
    unbiased, with its jackknife interval and the IRI of the ISO road of that Gd(n0).

Run ``road-env evaluate-roughness --help``.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.signal

from road_env.road import DEFAULT_BAND, class_bounds, classify, gd_n0, iso_psd
from road_env.simulate import simulate
from road_env.validation import kmh_to_m_s
from road_env.vehicle import FullCarParams

from .iri_spectral import iri_from_gd
from .spectral_fit import level_windows
from .summary import RoughnessResult, roughness_summary

__all__ = [
    "METHODS",
    "SimulatedLogs",
    "evaluate_roughness",
    "fit_estimate_gain",
    "format_table",
    "simulate_logs",
]

METHODS = ("estimate_fit", "estimate_calibrated", "acceleration_logfit", "acceleration_spectra")
CHANNELS = ("heave_acc", "roll_acc", "pitch_acc")
DT = 0.01
BAND_HZ = (1.0, 8.0)
WARMUP_S = 5.0
_GAIN_NPERSEG = 512
_GAIN_SPEEDS_KMH = tuple(range(30, 101, 10))


@dataclass(frozen=True, eq=False)
class SimulatedLogs:
    """``u`` (n, T, 3) heave, roll, pitch [SI] with noise; ``road`` (n, T) true front-left road [m]; ``gd`` (n,)
    [m³]; ``speed`` (n,) [m/s]; ``road_class`` (n,); ``iri`` (n,) IRI truth [m/km]."""

    u: np.ndarray
    road: np.ndarray
    gd: np.ndarray
    speed: np.ndarray
    road_class: np.ndarray
    iri: np.ndarray


def simulate_logs(
    n_per_class: int,
    seed: int,
    *,
    classes: str = "ABCDE",
    speed_kmh: tuple[float, float] = (30.0, 100.0),
    noise: float = 0.05,
    duration_s: float = 60.0,
    vehicle: FullCarParams | None = None,
) -> SimulatedLogs:
    """Simulated logs of the module docstring's protocol, reproducible from ``seed``."""
    from estimators.evaluation.metrics import iri

    rng = np.random.default_rng(seed)
    cls = np.repeat(np.array(list(classes)), n_per_class)
    lo = np.array([class_bounds(c)[0] for c in cls])
    hi = np.array([class_bounds(c)[1] for c in cls])
    gd = np.exp(rng.uniform(np.log(lo), np.log(hi)))
    v_kmh = rng.uniform(*speed_kmh, cls.size)
    sim = simulate(
        "full",
        vehicle=vehicle,
        road_class=list(cls),
        speed_kmh=list(v_kmh),
        duration_s=duration_s,
        channels=CHANNELS,
        sensor_noise=noise,
        n_records=cls.size,
        seed=int(rng.integers(2**31)),
    )
    scale = np.sqrt(gd / np.array([gd_n0(c) for c in cls]))
    road = sim.road[:, :, 0] * scale[:, None]
    v = kmh_to_m_s(v_kmh)
    truth = np.array([iri(road[i], v[i] * DT) for i in range(cls.size)])
    return SimulatedLogs(sim.channels * scale[:, None, None], road, gd, v, cls, truth)


def _estimates(estimator: Any, logs: SimulatedLogs) -> np.ndarray:
    idx = [CHANNELS.index(s) for s in estimator.sensors]
    est = estimator.predict_batch(logs.u[:, :, idx])
    est[:, : round(WARMUP_S / DT)] = np.nan
    return est


def _finite_psd(e: np.ndarray, nperseg: int) -> tuple[np.ndarray, np.ndarray]:
    ok = np.isfinite(e)
    return scipy.signal.welch(e[ok], fs=1.0 / DT, nperseg=nperseg)


def fit_estimate_gain(
    estimator: Any, seed: int, n_per_speed: int = 20
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Method (a)'s calibration: power gain ``E[G_est(f)] / E[G_road(f)]`` of ``estimator`` per speed.

    Simulates ``n_per_speed`` 60 s logs (class C; the gain does not depend on the class for a linear estimator
    and noise proportional to the signal) at each speed of 30, 40, …, 100 km/h. Returns the speeds [m/s], the
    frequencies [Hz] and the gains (n_speeds, n_f).
    """
    idx = [CHANNELS.index(s) for s in estimator.sensors]
    gains = []
    for j, vk in enumerate(_GAIN_SPEEDS_KMH):
        sim = simulate(
            "full",
            road_class="C",
            speed_kmh=float(vk),
            duration_s=60.0,
            channels=CHANNELS,
            sensor_noise=0.05,
            n_records=n_per_speed,
            seed=seed + j,
        )
        est = estimator.predict_batch(sim.channels[:, :, idx])
        est[:, : round(WARMUP_S / DT)] = np.nan
        num = den = 0.0
        for i in range(n_per_speed):
            ok = np.isfinite(est[i])
            f, ge = scipy.signal.welch(est[i][ok], fs=1.0 / DT, nperseg=_GAIN_NPERSEG)
            _, gr = scipy.signal.welch(sim.road[i, ok, 0], fs=1.0 / DT, nperseg=_GAIN_NPERSEG)
            num, den = num + ge, den + gr
        gains.append(num / np.maximum(den, 1e-300))
    return kmh_to_m_s(np.array(_GAIN_SPEEDS_KMH)), f, np.array(gains)


def _estimate_fit(est: np.ndarray, logs: SimulatedLogs) -> tuple[np.ndarray, np.ndarray]:
    from estimators.evaluation.metrics import iri, iso_class_of_estimate

    gd, ir = [], []
    for i, v in enumerate(logs.speed):
        dx = v * DT
        band = (max(BAND_HZ[0] / v, DEFAULT_BAND[0]), min(BAND_HZ[1] / v, DEFAULT_BAND[1], 0.5 / dx))
        gd.append(iso_class_of_estimate(est[i], dx, band)[1])
        ir.append(iri(est[i][np.isfinite(est[i])], dx))
    return np.array(gd), np.array(ir)


def _estimate_calibrated(
    est: np.ndarray, logs: SimulatedLogs, gain: tuple[np.ndarray, np.ndarray, np.ndarray]
) -> tuple[np.ndarray, np.ndarray]:
    vg, _, g = gain
    gd, ir = [], []
    for i, v in enumerate(logs.speed):
        f, G = _finite_psd(est[i], _GAIN_NPERSEG)
        sel = (f >= BAND_HZ[0]) & (f <= BAND_HZ[1])
        gi = np.array([np.interp(v, vg, g[:, k]) for k in np.flatnonzero(sel)])
        level = float(np.mean(G[sel] * v / gi / iso_psd(f[sel] / v, 1.0)))  # spatial PSD = v · temporal
        gd.append(level)
        ir.append(iri_from_gd(level, v * DT))
    return np.array(gd), np.array(ir)


def _acceleration(logs: SimulatedLogs, sensors: Sequence[str], log_fit: bool) -> dict[str, np.ndarray]:
    idx = [CHANNELS.index(s) for s in sensors]
    out: dict[str, list] = {k: [] for k in ("gd", "iri", "gd_lo", "gd_hi", "iri_lo", "iri_hi")}
    for i, v in enumerate(logs.speed):
        u, speed = logs.u[i][:, idx], np.full(logs.u.shape[1], v)
        if log_fit:
            lw = level_windows(u, speed, sensors, DT, band_hz=BAND_HZ, road_sample_dt=DT)
            count = np.isfinite(lw.ratio).sum(axis=0)
            welch = np.nansum(lw.ratio, axis=0)[count > 0] / count[count > 0]  # Welch mean, then the log fit
            g = float(np.exp(np.mean(np.log(welch))))
            out["gd"].append(g)
            out["iri"].append(iri_from_gd(g, v * DT))
            continue
        res = roughness_summary(
            u, speed, sensors, DT, options={"iri_spacing_m": v * DT, "road_sample_dt": DT}
        )
        out["gd"].append(res.gd_n0_m3)
        out["iri"].append(res.iri_m_per_km)
        out["gd_lo"].append(res.gd_n0_interval_m3[0])
        out["gd_hi"].append(res.gd_n0_interval_m3[1])
        out["iri_lo"].append(res.iri_interval_m_per_km[0])
        out["iri_hi"].append(res.iri_interval_m_per_km[1])
        seg_ratio, seg_cover, seg_class = _segment_scores(res, logs, i)
        out.setdefault("seg_iri_ratio", []).extend(seg_ratio)
        out.setdefault("seg_iri_cover", []).extend(seg_cover)
        out.setdefault("seg_class", []).extend(seg_class)
    return {k: np.array(v) for k, v in out.items()}


def _segment_scores(res: RoughnessResult, logs: SimulatedLogs, i: int) -> tuple[list, list, list]:
    """Per evaluated 100 m segment: estimated / true IRI (the true road's IRI over the same samples), whether
    the interval covers it, and whether the segment's class is the log's."""
    from estimators.evaluation.metrics import iri

    v = logs.speed[i]
    distance = v * DT * np.arange(logs.road.shape[1])
    seg = res.segments
    length = seg["end_m"][0] - seg["start_m"][0]
    k = np.minimum((distance / length).astype(int), seg["start_m"].size - 1)
    ratio, cover, cls = [], [], []
    for j in np.flatnonzero(np.isfinite(seg["iri_m_per_km"])):
        truth = iri(logs.road[i, k == j], v * DT)
        ratio.append(seg["iri_m_per_km"][j] / truth)
        cover.append(seg["iri_lo"][j] <= truth <= seg["iri_hi"][j])
        cls.append(seg["iso_class"][j] == logs.road_class[i])
    return ratio, cover, cls


def _scores(
    name: str, gd: np.ndarray, ir: np.ndarray, logs: SimulatedLogs, extra: dict | None = None
) -> dict:
    rg, ri = gd / logs.gd, ir / logs.iri
    row = {
        "method": name,
        "n_logs": int(gd.size),
        "class_correct": float(np.mean([classify(g) == c for g, c in zip(gd, logs.road_class, strict=True)])),
        "gd_ratio_median": float(np.median(rg)),
        "gd_ratio_p5": float(np.percentile(rg, 5)),
        "gd_ratio_p95": float(np.percentile(rg, 95)),
        "gd_within_25pct": float(np.mean(np.abs(rg - 1) <= 0.25)),
        "iri_ratio_median": float(np.median(ri)),
        "iri_ratio_p5": float(np.percentile(ri, 5)),
        "iri_ratio_p95": float(np.percentile(ri, 95)),
        "iri_within_10pct": float(np.mean(np.abs(ri - 1) <= 0.10)),
    }
    return {**row, **(extra or {})}


def evaluate_roughness(
    n_per_class: int = 40,
    seed: int = 2024,
    fit_seed: int = 1,
    sensors: Sequence[str] = CHANNELS,
    lag_s: float = 0.5,
    methods: Sequence[str] = METHODS,
    vehicle: FullCarParams | None = None,
) -> dict[str, Any]:
    """Score the ``methods`` on ``5 × n_per_class`` held-out logs (``seed``); (a) is calibrated on ``fit_seed``.

    ``vehicle``: the *true* car of the simulated logs (the methods always assume the paper's car). Returns
    ``{"config": ..., "rows": [one dict per method]}`` with class accuracy, Gd(n0) and IRI ratio statistics
    and, for ``acceleration_spectra``, the coverage of its intervals.
    """
    bad = [m for m in methods if m not in METHODS]
    if bad:
        raise ValueError(f"unknown method(s) {bad}; valid methods: {list(METHODS)}")
    if seed == fit_seed:
        raise ValueError(f"seed and fit_seed must differ (held-out evaluation), both are {seed}")
    t0 = time.perf_counter()
    logs = simulate_logs(n_per_class, seed, vehicle=vehicle)
    sensors = tuple(sensors)
    rows = []
    est = None
    if any(m.startswith("estimate") for m in methods):
        import estimators

        estimator = estimators.default_estimator(sensors=sensors, lag_s=lag_s)
        est = _estimates(estimator, logs)
    if "estimate_fit" in methods:
        rows.append(_scores("estimate_fit", *_estimate_fit(est, logs), logs))
    if "estimate_calibrated" in methods:
        gain = fit_estimate_gain(estimator, fit_seed * 1000)
        rows.append(_scores("estimate_calibrated", *_estimate_calibrated(est, logs, gain), logs))
    if "acceleration_logfit" in methods:
        r = _acceleration(logs, sensors, log_fit=True)
        rows.append(_scores("acceleration_logfit", r["gd"], r["iri"], logs))
    if "acceleration_spectra" in methods:
        r = _acceleration(logs, sensors, log_fit=False)
        sr = r["seg_iri_ratio"]
        cover = {
            "gd_interval_coverage": float(np.mean((r["gd_lo"] <= logs.gd) & (logs.gd <= r["gd_hi"]))),
            "iri_interval_coverage": float(np.mean((r["iri_lo"] <= logs.iri) & (logs.iri <= r["iri_hi"]))),
            "segments_100m": {
                "n": int(sr.size),
                "iri_ratio_median": float(np.median(sr)),
                "iri_ratio_p5": float(np.percentile(sr, 5)),
                "iri_ratio_p95": float(np.percentile(sr, 95)),
                "iri_within_10pct": float(np.mean(np.abs(sr - 1) <= 0.10)),
                "iri_within_20pct": float(np.mean(np.abs(sr - 1) <= 0.20)),
                "iri_interval_coverage": float(np.mean(r["seg_iri_cover"])),
                "class_correct": float(np.mean(r["seg_class"])),
            },
        }
        rows.append(_scores("acceleration_spectra", r["gd"], r["iri"], logs, cover))
    config = {
        "n_logs": int(logs.gd.size),
        "classes": "A-E, Gd(n0) log-uniform inside each class",
        "speed_kmh": [30.0, 100.0],
        "noise": 0.05,
        "duration_s": 60.0,
        "seed": seed,
        "fit_seed": fit_seed,
        "sensors": list(sensors),
        "estimator_lag_s": lag_s,
        "true_vehicle": "paper's car" if vehicle is None else vehicle.to_dict(),
        "interval_confidence": 0.9,
        "seconds": round(time.perf_counter() - t0, 1),
    }
    return {"config": config, "rows": rows}


def format_table(result: dict[str, Any]) -> str:
    """A Markdown table of :func:`evaluate_roughness`'s rows."""
    head = "| method | class correct | Gd ratio median [p5, p95] | Gd within ±25 % | IRI ratio median [p5, p95] | IRI within ±10 % |"
    lines = [head, "|---|---|---|---|---|---|"]
    for r in result["rows"]:
        lines.append(
            f"| {r['method']} | {r['class_correct']:.1%} | {r['gd_ratio_median']:.3f} [{r['gd_ratio_p5']:.2f}, "
            f"{r['gd_ratio_p95']:.2f}] | {r['gd_within_25pct']:.1%} | {r['iri_ratio_median']:.3f} "
            f"[{r['iri_ratio_p5']:.2f}, {r['iri_ratio_p95']:.2f}] | {r['iri_within_10pct']:.1%} |"
        )
    return "\n".join(lines)


def detail_lines(result: dict[str, Any]) -> list[str]:
    """The segment and interval-coverage figures of :func:`evaluate_roughness`, one line per method."""
    lines = []
    for r in result["rows"]:
        if "segments_100m" in r:
            sg = r["segments_100m"]
            lines.append(
                f"{r['method']}: {sg['n']} segments of 100 m — IRI ratio median {sg['iri_ratio_median']:.3f} "
                f"[{sg['iri_ratio_p5']:.2f}, {sg['iri_ratio_p95']:.2f}], within ±10 % {sg['iri_within_10pct']:.1%}, "
                f"±20 % {sg['iri_within_20pct']:.1%}, 90 % interval coverage {sg['iri_interval_coverage']:.1%}, "
                f"class = log's class {sg['class_correct']:.1%}"
            )
        if "gd_interval_coverage" in r:
            lines.append(
                f"{r['method']}: 90 % interval coverage — Gd(n0) {r['gd_interval_coverage']:.1%}, "
                f"IRI {r['iri_interval_coverage']:.1%}"
            )
    return lines
