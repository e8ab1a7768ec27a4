"""``road-env evaluate``: P2 (deployable, at lags 0, wheelbase/speed and 0.5 s) and P3 (offline) on held-out
seeds, for every estimator next to the bounds (DESIGN §7).

Scoring (the choice made here, documented in the report): **P2** band scores apply the 2nd-order Butterworth
30 m high-pass *forward only* (causal) to both estimate and reference (``score_record(..., causal=True)``), so
a causal estimate stays causal; its non-causal bound uses the matching weight |B|² (``physical_limit(...,
passes=1)``). **P3** keeps the zero-phase (forward-backward) filtering and the |B|⁴ bound.

Methods (one row each):

``wiener``        the deployable estimator: one linear long-window model per sensor set and lag, trained on
                  simulated driving across classes A–E, 30–100 km/h, noise 0/5 % (the shipped defaults where one
                  exists for the lag, else trained here the same way).
``causal_bound``  the same estimator fitted on the exact condition (speed, noise) on long data — the empirical
                  best linear causal estimate at the lag (a linear estimator is scale-free, so the class does not
                  matter); it is also the ``R_causal_band`` column of every P2 row.
``kalman``        fixed-lag Kalman filter told the vehicle, speed, class and noise (``KalmanRoadEstimator``).
``narx``          the paper's NARX (input/feedback delays 1:2, 10 logsig), trained closed loop (Adam) on mixed
                  driving; ``bp`` the static MLP and ``arx`` the linear ARX baselines, trained the same way.
P3: ``wiener_offline`` (two-sided window, 2 s of future), ``kalman_rts`` (RTS smoother).
Mismatch rows: true vehicle with masses and stiffnesses ±20 % off nominal; the Kalman filter assumes nominal,
``wiener`` is the nominal-trained model and ``wiener_retrained`` is trained on data logged from the true vehicle.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np
from tqdm.auto import tqdm

from road_env.simulate import simulate
from road_env.vehicle import FullCarParams

from .base import torch_single_thread
from .bound import physical_limit
from .kalman import KalmanRoadEstimator
from .metrics import score_record
from .train import TrainConfig, _chunk_seed, train_estimator
from .window import WienerEstimator

__all__ = ["COLUMNS", "evaluate", "evaluate_figures", "mismatched_vehicle"]

COLUMNS = [
    "protocol",
    "method",
    "sensors",
    "lag_s",
    "road_class",
    "speed_kmh",
    "noise",
    "R_band",
    "R_full",
    "nrmse_band",
    "R_causal_band",
    "R_bound_band",
    "efficiency",
]
SENSOR_SETS = (("heave_acc", "pitch_acc"), ("heave_acc", "roll_acc", "pitch_acc"))
DT = 0.01


def mismatched_vehicle(factor: float = 1.2) -> FullCarParams:
    """The paper's car with sprung mass, inertias and tyre/suspension stiffnesses scaled by ``factor``
    (masses up, stiffnesses down for factor > 1: the "true" car is ±20 % off what the Kalman filter assumes)."""
    p = FullCarParams()
    return dataclasses.replace(
        p,
        m=p.m * factor,
        Ix=p.Ix * factor,
        Iy=p.Iy * factor,
        k_susp=tuple(k / factor for k in p.k_susp),
        k_tire=tuple(k / factor for k in p.k_tire),
    )


def wheelbase_lag(speed_kmh: float) -> float:
    """Wheelbase / speed rounded to the 0.01 s sample [s]."""
    return round(FullCarParams().wheelbase / (speed_kmh / 3.6), 2)


def _records(sensors, cls, speed, noise, n, duration, seed, tag, vehicle=None):
    rng = np.random.default_rng(_chunk_seed(seed, "test", tag))
    sim = simulate(
        "full",
        vehicle=vehicle,
        road_class=cls,
        speed_kmh=speed,
        duration_s=duration,
        dt=DT,
        channels=sensors,
        sensor_noise=noise,
        n_records=n,
        seed=rng,
    )
    return sim.channels, sim.road[..., 0]


def _score(preds: Iterable[np.ndarray], ys: np.ndarray, speed_kmh: float, causal: bool) -> dict[str, float]:
    rows = [
        score_record(p, y, dt=DT, speed=speed_kmh / 3.6, causal=causal)
        for p, y in zip(preds, ys, strict=True)
    ]
    return {
        "R_band": float(np.mean([r["r_band"] for r in rows])),
        "R_full": float(np.mean([r["r_full"] for r in rows])),
        "nrmse_band": float(np.mean([r["nrmse_band"] for r in rows])),
    }


class _Models:
    """Trains (or loads) each model once and caches it."""

    def __init__(self, quick: bool, seed: int, progress: bool) -> None:
        self.quick, self.seed, self.progress = quick, seed, progress
        self.cache: dict[Any, Any] = {}

    def wiener(self, sensors, lag, vehicle=None, tag="nominal") -> WienerEstimator:
        key = ("wiener", sensors, lag, tag)
        if key not in self.cache:
            est = None
            if vehicle is None:
                from .deploy import default_entries, default_estimator

                if any(
                    tuple(e["sensors"]) == sensors and abs(e["lag_s"] - lag) < 1e-9 for e in default_entries()
                ):
                    est = default_estimator(sensors, lag)
            if est is None:
                cfg = TrainConfig(
                    sensors=sensors,
                    lag_s=lag,
                    hours=0.05 if self.quick else 1.0,
                    record_s=30.0 if self.quick else 60.0,
                    seed=self.seed,
                )
                if vehicle is not None:
                    cfg = dataclasses.replace(cfg, extra={"vehicle": tag})
                est = _train_on(cfg, vehicle)
            self.cache[key] = est
        return self.cache[key]

    def causal_bound(self, sensors, lag, speed, noise) -> WienerEstimator:
        key = ("cb", sensors, lag, speed, noise)
        if key not in self.cache:
            cfg = TrainConfig(
                sensors=sensors,
                lag_s=lag,
                hours=0.05 if self.quick else 0.5,
                record_s=30.0 if self.quick else 60.0,
                seed=self.seed + 7,
                road_classes=("C",),
                speeds_kmh=(speed, speed),
                noises=(noise,),
                window_s=12.0,
            )
            self.cache[key] = _train_on(cfg)
        return self.cache[key]

    def offline(self, sensors) -> WienerEstimator:
        key = ("off", sensors)
        if key not in self.cache:
            cfg = TrainConfig(sensors=sensors, lag_s=2.0, hours=0.1 if self.quick else 0.5, seed=self.seed)
            self.cache[key] = _train_on(cfg, weighting="band_zero_phase")
        return self.cache[key]

    def neural(self, kind, sensors, lag):
        key = (kind, sensors, lag)
        if key not in self.cache:
            self.cache[key] = _train_baseline(kind, sensors, lag, self.quick, self.seed)
        return self.cache[key]


def _train_on(
    cfg: TrainConfig, vehicle: FullCarParams | None = None, weighting: str = "band"
) -> WienerEstimator:
    """Fit a WienerEstimator on ``cfg``'s training chunks (optionally simulated with another vehicle)."""
    if vehicle is None and weighting == "band":
        est, _ = train_estimator(cfg, None, progress=False)
        return est
    est = cfg.estimator().set_params(weighting=weighting)
    stats = est.new_stats()
    for i in range(cfg.n_chunks):
        n = min(cfg.chunk, cfg.n_records - i * cfg.chunk)
        rng = np.random.default_rng(_chunk_seed(cfg.seed, "train", i))
        classes = tuple(str(c) for c in rng.choice(cfg.road_classes, size=n))
        speeds = rng.uniform(*cfg.speeds_kmh, size=n)
        sim = simulate(
            "full",
            vehicle=vehicle,
            road_class=classes,
            speed_kmh=tuple(speeds),
            duration_s=cfg.record_s,
            dt=cfg.dt,
            channels=est.sensors,
            sensor_noise=cfg.noises[i % len(cfg.noises)],
            n_records=n,
            seed=rng,
        )
        est.accumulate(stats, sim.channels, sim.road[..., 0], speed=speeds / 3.6)
    return est.fit_stats(stats)


def _train_baseline(kind: str, sensors, lag: float, quick: bool, seed: int):
    """The paper's NARX (closed loop), BP and ARX trained on mixed driving (A–E, 30–100 km/h, 5 % noise)."""
    from .arx import ARXEstimator
    from .bp import BPEstimator
    from .narx import NARXEstimator

    cfg = TrainConfig(
        sensors=sensors,
        lag_s=lag,
        hours=0.03 if quick else 0.25,
        seed=seed + 11,
        noises=(0.05,),
        record_s=30.0,
    )
    us, ys = [], []
    for i in range(cfg.n_chunks):
        n = min(cfg.chunk, cfg.n_records - i * cfg.chunk)
        from .train import chunk_records

        u, y, _, _ = chunk_records(cfg, i, n)
        us += list(u)
        ys += list(y)
    common = {"sensors": tuple(sensors), "dt": DT, "lag_s": lag}
    if kind == "narx":
        est = NARXEstimator(
            training="closed_loop",
            trainer="adam",
            epochs=5 if quick else 60,
            batch_size=8,
            learning_rate=3e-3,
            tbptt_steps=500,
            **common,
        )
    elif kind == "bp":
        est = BPEstimator(trainer="adam", epochs=5 if quick else 30, **common)
    elif kind == "arx":
        est = ARXEstimator(training="closed_loop", ridge=1e-6, **common)
    else:
        raise ValueError(f"unknown baseline {kind!r}; valid: narx, bp, arx")
    with torch_single_thread():
        return est.fit(us, ys)


def _bounds(sensors, cls, speed, noise, vehicle=None) -> tuple[float, float]:
    kw = {"speed_kmh": speed, "road_class": cls, "noise": noise, "vehicle": vehicle, "n_freq": 2000}
    return physical_limit(sensors, passes=1, **kw).R_max, physical_limit(sensors, passes=2, **kw).R_max


def evaluate(
    quick: bool = False,
    seed: int = 0,
    progress: bool = True,
    *,
    classes: tuple[str, ...] | None = None,
    speeds: tuple[float, ...] | None = None,
    noises: tuple[float, ...] | None = None,
) -> list[dict[str, Any]]:
    """All P2/P3 rows (see the module docstring). ``quick``: both sensor sets at class B, 60 km/h, 5 % noise,
    short records, small training sets (CI). ``classes``, ``speeds`` [km/h], ``noises`` restrict the grid."""
    sel = {"classes": classes, "speeds": speeds, "noises": noises}
    models = _Models(quick, seed, progress)
    if quick:
        classes, speeds, noises, sensor_sets = ("B",), (60.0,), (0.05,), SENSOR_SETS
        n_rec, duration, baselines = 2, 30.0, ("narx",)
    else:
        classes, speeds, noises, sensor_sets = (
            ("A", "B", "C", "D", "E"),
            (30.0, 60.0, 100.0),
            (0.0, 0.05),
            SENSOR_SETS,
        )
        n_rec, duration, baselines = 3, 60.0, ("narx", "bp", "arx")
    classes = sel["classes"] or classes
    speeds = sel["speeds"] or speeds
    noises = sel["noises"] or noises
    rows: list[dict[str, Any]] = []
    conds = [(s, c, v, nz) for s in sensor_sets for c in classes for v in speeds for nz in noises]
    tag = 0
    with torch_single_thread():
        for sensors, cls, speed, noise in tqdm(conds, desc="evaluate", disable=not progress):
            tag += 1
            u, y = _records(sensors, cls, speed, noise, n_rec, duration, seed, tag)
            b1, b2 = _bounds(sensors, cls, speed, noise)
            base = {"sensors": ",".join(sensors), "road_class": cls, "speed_kmh": speed, "noise": noise}
            for lag in sorted({0.0, wheelbase_lag(speed), 0.5}):
                cb = _score(models.causal_bound(sensors, lag, speed, noise).predict_batch(u), y, speed, True)
                ests: dict[str, Any] = {
                    "wiener": models.wiener(sensors, lag).predict_batch(u),
                    "causal_bound": None,
                }
                k = KalmanRoadEstimator(
                    sensors, speed_kmh=speed, road_class=cls, noise=noise, lag_s=lag
                ).fit()
                ests["kalman"] = [k.predict(r) for r in u]
                run_baselines = (
                    (cls in ("B", "C")) and (noise == 0.05) and (quick or lag in (0.0, 0.5) or speed == 60.0)
                )
                for kind in baselines if run_baselines else ():
                    ests[kind] = models.neural(kind, sensors, lag).predict(list(u))
                for name, pred in ests.items():
                    sc = cb if pred is None else _score(pred, y, speed, True)
                    rows.append(
                        {
                            "protocol": "P2",
                            "method": name,
                            **base,
                            "lag_s": lag,
                            **sc,
                            "R_causal_band": cb["R_band"],
                            "R_bound_band": b1,
                            "efficiency": sc["R_band"] / cb["R_band"],
                        }
                    )
            # P3 (offline, zero-phase band)
            off = {"wiener_offline": models.offline(sensors).predict_batch(u)}
            ks = KalmanRoadEstimator(
                sensors, speed_kmh=speed, road_class=cls, noise=noise, smoother=True
            ).fit()
            off["kalman_rts"] = [ks.predict(r) for r in u]
            for name, pred in off.items():
                sc = _score(pred, y, speed, False)
                rows.append(
                    {
                        "protocol": "P3",
                        "method": name,
                        **base,
                        "lag_s": math.inf,
                        **sc,
                        "R_causal_band": math.nan,
                        "R_bound_band": b2,
                        "efficiency": sc["R_band"] / b2,
                    }
                )
        # vehicle-parameter mismatch (true car ±20 % off nominal), 60 km/h, class B, 5 % noise
        for factor in (1.2, 1 / 1.2) if not quick else (1.2,):
            veh = mismatched_vehicle(factor)
            vtag = f"x{factor:.3f}"
            for sensors in sensor_sets:
                tag += 1
                u, y = _records(sensors, "B", 60.0, 0.05, n_rec, duration, seed, tag, vehicle=veh)
                b1, _ = _bounds(sensors, "B", 60.0, 0.05, vehicle=veh)
                for lag in (0.0, 0.5):
                    ests = {
                        "kalman_nominal": [
                            KalmanRoadEstimator(sensors, noise=0.05, lag_s=lag).fit().predict(r) for r in u
                        ],
                        "kalman_true_model": [
                            KalmanRoadEstimator(sensors, vehicle=veh, noise=0.05, lag_s=lag).fit().predict(r)
                            for r in u
                        ],
                        "wiener": models.wiener(sensors, lag).predict_batch(u),
                        "wiener_retrained": models.wiener(sensors, lag, vehicle=veh, tag=vtag).predict_batch(
                            u
                        ),
                    }
                    for name, pred in ests.items():
                        sc = _score(pred, y, 60.0, True)
                        rows.append(
                            {
                                "protocol": f"P2-mismatch{vtag}",
                                "method": name,
                                "sensors": ",".join(sensors),
                                "lag_s": lag,
                                "road_class": "B",
                                "speed_kmh": 60.0,
                                "noise": 0.05,
                                **sc,
                                "R_causal_band": math.nan,
                                "R_bound_band": b1,
                                "efficiency": math.nan,
                            }
                        )
    return rows


def evaluate_figures(rows: list[dict[str, Any]], out: str | Path) -> list[Path]:
    """R against lag and against speed (class B, 5 % noise), with both bounds; PNGs in ``out``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    p2 = [r for r in rows if r["protocol"] == "P2" and r["noise"] == 0.05 and r["road_class"] in ("B",)]
    for sensors in sorted({r["sensors"] for r in p2}):
        sub = [r for r in p2 if r["sensors"] == sensors]
        fig, axes = plt.subplots(1, 2, figsize=(10, 4))
        at60 = [r for r in sub if r["speed_kmh"] == 60.0]
        for m in sorted({r["method"] for r in at60}):
            pts = sorted((r["lag_s"], r["R_band"]) for r in at60 if r["method"] == m)
            axes[0].plot(*zip(*pts, strict=True), "o-", label=m)
        if at60:
            axes[0].axhline(at60[0]["R_bound_band"], color="k", ls="--", label="non-causal bound")
        axes[0].set(xlabel="lag [s]", ylabel="R (causal 30 m band)", title=f"{sensors}, 60 km/h, B, 5 %")
        axes[0].legend(fontsize=7)
        lag05 = [r for r in sub if r["lag_s"] == 0.5]
        for m in sorted({r["method"] for r in lag05}):
            pts = sorted((r["speed_kmh"], r["R_band"]) for r in lag05 if r["method"] == m)
            axes[1].plot(*zip(*pts, strict=True), "o-", label=m)
        bpts = sorted({(r["speed_kmh"], r["R_bound_band"]) for r in lag05})
        if bpts:
            axes[1].plot(*zip(*bpts, strict=True), "k--", label="non-causal bound")
        axes[1].set(xlabel="speed [km/h]", ylabel="R (causal 30 m band)", title="lag 0.5 s")
        axes[1].legend(fontsize=7)
        fig.tight_layout()
        path = out / f"p2_{sensors.replace(',', '-')}.png"
        fig.savefig(path, dpi=100)
        plt.close(fig)
        paths.append(path)
    return paths
