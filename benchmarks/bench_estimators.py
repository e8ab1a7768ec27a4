"""Estimator benchmarks: the P1 Levenberg–Marquardt fit, P2 training on one hour of driving, batched inference.

Run: ``python benchmarks/bench_estimators.py`` or ``road-env bench``. Targets (2-core reference machine): P2 training
on one hour of simulated driving < 120 s (simulation included); batched inference >= 1 M samples/s (the linear
default and the neural estimator).
"""

from __future__ import annotations

import time

import numpy as np
import torch


def bench_lm_p1() -> float:
    """Seconds for one paper-protocol NARX fit (850 training samples, LM, open loop)."""
    from estimators import NARXEstimator
    from estimators.models.base import torch_single_thread
    from road_env.simulate import simulate

    sim = simulate("full", road_class="B", speed_kmh=60.0, duration_s=12.5, n_records=1, seed=0)
    u, y = sim.channels[0, :850], sim.road[0, :850, 0]
    with torch_single_thread():
        t0 = time.perf_counter()
        NARXEstimator(epochs=200, seed=0).fit(u, y)
        return time.perf_counter() - t0


def bench_train_1h(hours: float = 1.0) -> float:
    """Seconds to simulate and fit the P2 Wiener estimator (heave+pitch, lag 0.5 s) on ``hours`` of driving."""
    from estimators.training.wiener import TrainConfig, train_estimator

    _, info = train_estimator(TrainConfig(hours=hours), None, progress=False)
    return float(info["train_s"]) * (1.0 / hours)


def bench_inference(n_records: int = 64, duration_s: float = 60.0) -> float:
    """Samples per second of the shipped default's batched ``predict_batch`` ((n_records, T, 2) inputs)."""
    from estimators import default_estimator

    est = default_estimator(("heave_acc", "pitch_acc"), lag_s=0.5, kind="wiener")
    u = np.random.default_rng(0).normal(size=(n_records, round(duration_s / 0.01), 2))
    est.predict_batch(u[:2])
    t0 = time.perf_counter()
    est.predict_batch(u)
    return u.shape[0] * u.shape[1] / (time.perf_counter() - t0)


def bench_neural_inference(n_records: int = 64, duration_s: float = 60.0) -> float:
    """Samples per second of the shipped neural estimator's batched ``predict_batch`` (3 accelerations, lag 0;
    linear FIR + causal TCN residual, float64)."""
    from estimators import default_estimator

    est = default_estimator(("heave_acc", "roll_acc", "pitch_acc"), lag_s=0.0, kind="neural")
    u = np.random.default_rng(0).normal(size=(n_records, round(duration_s / 0.01), 3))
    est.predict_batch(u[:2])
    t0 = time.perf_counter()
    est.predict_batch(u)
    return u.shape[0] * u.shape[1] / (time.perf_counter() - t0)


def run(quick: bool = False) -> dict[str, float]:
    prev = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        return {
            "lm_p1_fit_s": bench_lm_p1(),
            "train_1h_s": bench_train_1h(0.25 if quick else 1.0),
            "inference_samples_per_s": bench_inference(16 if quick else 64),
            "neural_inference_samples_per_s": bench_neural_inference(16 if quick else 64),
        }
    finally:
        torch.set_num_threads(prev)


if __name__ == "__main__":
    for k, v in run().items():
        print(f"{k}: {v:.4g}")
