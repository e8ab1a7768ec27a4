"""Batch-simulation throughput of the 7-DOF car in vehicle-samples per second (records × time steps / s).

Run: ``python benchmarks/bench_sim.py`` or ``road-env bench``. Target on the 2-core reference machine: ≥ 5 M/s.
The figure includes road synthesis, wheel-input sampling, the time loop and the output channels.
"""

from __future__ import annotations

import time

from road_env.simulate import simulate


def bench_sim_samples_per_s(
    n_records: int = 2048, duration_s: float = 12.5, repeat: int = 3
) -> dict[str, float]:
    simulate("full", n_records=8, duration_s=1.0, seed=0)  # warm-up (imports, caches)
    best = float("inf")
    for r in range(repeat):
        t0 = time.perf_counter()
        res = simulate("full", n_records=n_records, duration_s=duration_s, seed=r, sensor_noise=0.05)
        best = min(best, time.perf_counter() - t0)
    samples = res.channels.shape[0] * res.channels.shape[1]
    return {"sim_samples_per_s": samples / best, "sim_seconds": best, "sim_samples": float(samples)}


def run(quick: bool = False) -> dict[str, float]:
    return bench_sim_samples_per_s(n_records=256 if quick else 2048, repeat=2 if quick else 3)


if __name__ == "__main__":
    for k, v in run().items():
        print(f"{k}: {v:.4g}")
