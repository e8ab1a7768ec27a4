"""The model cache of ``road-env evaluate`` (:mod:`estimators.evaluation.deployable`): every estimator a P2 / P3 row
needs, loaded from ``estimators/shipped`` where one is shipped, else trained once here (small in ``quick``)."""

from __future__ import annotations

import dataclasses
from typing import Any

from estimators.defaults import default_entries, default_estimator
from estimators.models.arx import ARXEstimator
from estimators.models.base import torch_single_thread
from estimators.models.bp import BPEstimator
from estimators.models.narx import NARXEstimator
from estimators.models.wiener import WienerEstimator
from estimators.training.wiener import TrainConfig, chunk_records, train_estimator
from road_env.vehicle import FullCarParams

__all__ = ["Models"]

DT = 0.01
ALL_BODY = ("heave_acc", "roll_acc", "pitch_acc")


def _shipped(kind: str, sensors: tuple[str, ...], lag: float) -> bool:
    return any(
        e.get("kind", "wiener") == kind and tuple(e["sensors"]) == sensors and abs(e["lag_s"] - lag) < 1e-9
        for e in default_entries()
    )


class Models:
    """Trains (or loads) each model once and caches it."""

    def __init__(self, quick: bool, seed: int, progress: bool, cache: Any = None) -> None:
        self.quick, self.seed, self.progress = quick, seed, progress
        self.cache: Any = {} if cache is None else cache  # a SharedCache on Ray workers

    def wiener(self, sensors, lag, vehicle=None, tag="nominal") -> WienerEstimator:
        key = ("wiener", sensors, lag, tag)
        if key not in self.cache:
            if vehicle is None and _shipped("wiener", sensors, lag):
                est = default_estimator(sensors, lag, kind="wiener")
            else:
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

    def retrained(self, sensors, lag, cls, speed, noise) -> WienerEstimator:
        """The nonlinear car's reference: the linear filter retrained on that car at exactly this class, speed
        and noise (train-split records, 0.2 h; one simulation of all three body channels shared by the sensor
        sets and lags — the noise is independent per channel, so a subset of the columns is a valid record)."""
        key = ("retrained", sensors, lag, cls, speed, noise)
        if key not in self.cache:
            cfg = TrainConfig(
                sensors=ALL_BODY,
                lag_s=lag,
                hours=0.05 if self.quick else 0.2,
                record_s=30.0 if self.quick else 60.0,
                seed=self.seed + 13,
                road_classes=(cls,),
                speeds_kmh=(speed, speed),
                noises=(noise,),
            )
            dkey = ("retrained-data", cls, speed, noise)
            if dkey not in self.cache:
                self.cache[dkey] = [
                    chunk_records(cfg, i, min(cfg.chunk, cfg.n_records - i * cfg.chunk), vehicle="nonlinear")[
                        :3
                    ]
                    for i in range(cfg.n_chunks)
                ]
            cols = [ALL_BODY.index(c) for c in sensors]
            est = dataclasses.replace(cfg, sensors=tuple(sensors)).estimator()
            stats = est.new_stats()
            for u, y, v in self.cache[dkey]:
                est.accumulate(stats, u[:, :, cols], y, speed=v)
            self.cache[key] = est.fit_stats(stats)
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

    def learned(self, kind: str, sensors, lag) -> Any:
        """The ``neural`` or ``bank`` estimator: the shipped one, in ``quick`` a small one trained here, else
        None (no row: training one takes minutes)."""
        key = ("learned", kind, sensors, lag)
        if key not in self.cache:
            est = None
            if _shipped(kind, sensors, lag):
                est = default_estimator(sensors, lag, kind=kind)
            elif self.quick:
                from estimators.training.residual import (
                    ResidualTrainConfig,
                    train_bank,
                    train_neural,
                    training_data,
                )

                cfg = ResidualTrainConfig(
                    sensors=sensors,
                    lag_s=lag,
                    hours_linear=0.02,
                    hours_nonlinear=0.03,
                    record_s=30.0,
                    chunk=3,
                    epochs=2,
                    seed=self.seed + 17,
                )
                dkey = ("learned-data", sensors)  # one small data set for every kind and lag
                if dkey not in self.cache:
                    self.cache[dkey] = training_data(cfg, sensors, progress=False)
                train = train_neural if kind == "neural" else train_bank
                est = train(cfg, progress=False, data=self.cache[dkey])[0]
            self.cache[key] = est
        return self.cache[key]


def _train_on(
    cfg: TrainConfig, vehicle: FullCarParams | str | None = None, weighting: str = "band"
) -> WienerEstimator:
    """Fit a WienerEstimator on ``cfg``'s training chunks (optionally simulated with another vehicle)."""
    if vehicle is None and weighting == "band":
        est, _ = train_estimator(cfg, None, progress=False)
        return est
    est = cfg.estimator().set_params(weighting=weighting)
    stats = est.new_stats()
    for i in range(cfg.n_chunks):
        n = min(cfg.chunk, cfg.n_records - i * cfg.chunk)
        u, y, v, _ = chunk_records(cfg, i, n, vehicle=vehicle)
        est.accumulate(stats, u, y, speed=v)
    return est.fit_stats(stats)


def _train_baseline(kind: str, sensors, lag: float, quick: bool, seed: int):
    """The paper's NARX (closed loop), BP and ARX trained on mixed driving (A–E, 30–100 km/h, 5 % noise)."""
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
        u, y, _, _ = chunk_records(cfg, i, min(cfg.chunk, cfg.n_records - i * cfg.chunk))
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
