"""Batch-simulation throughput of the 7-DOF car in vehicle-samples per second, beside this machine's limits.

``sim_samples_per_s``: records × time steps per second of ``simulate("full", n_records=2048, duration_s=12.5,
sensor_noise=0.05)`` (heave and pitch acceleration), best of ``repeat`` (``sim_samples_per_s_median``: their
median); it includes road synthesis, the response, the noise and the result arrays, on ``sim_threads`` worker
threads (``OMP_NUM_THREADS``, else the CPU count). Target on the 2-core reference machine: ≥ 20 M/s.
``sim_samples_per_cpu_s``: the same samples per second of the process's CPU time (all threads, best run), what
one core delivers whatever else runs on the machine.

The limits it is printed beside, measured in the same process:

* ``sim_gemm_gflops`` / ``sim_gemm_gflops_float32``: the float64 / float32 matrix-product rate of one BLAS
  thread (best of 512³ products, the most efficient shape BLAS has) — the machine's arithmetic peak per core.
* ``sim_method_flops``: the arithmetic per sample of the method :func:`~road_env.simulate.simulate` runs (the
  periodic solution, :mod:`road_env.spectral_sim`): per record ``n_c`` road and ``n_out`` output ``irfft`` of
  length N (2.5·N·log2 N flops each), the frequency-domain response (8 flops per in-band bin, output and
  track), the free transient (2·n_x·n_out per sample) and the noise (2 per sample and channel), divided by the
  record's T samples. ``sim_flop_limit_samples_per_s`` = cores × float64 peak / that: what the method could
  reach if its arithmetic ran at the BLAS peak on every core.
* ``sim_step_flops`` = 2·14·(14 + 8) + 2·2·(14 + 8) = 704: one time step of the 14-state update ``x ← Ad x +
  B0 q + B1 q'`` plus two outputs; ``sim_step_limit_samples_per_s`` = cores × peak / that (a time loop's
  ceiling; the method above needs about a third of its arithmetic).
* ``sim_copy_gb_per_s``: the memory bandwidth of one large copy (bytes read + written per second) and
  ``sim_bytes_per_sample`` what a sample's results alone occupy (road under 4 wheels, clean and noisy channels,
  the response buffer: 8 bytes each); ``sim_memory_limit_samples_per_s`` their ratio: writing the results
  once, at that bandwidth, with no arithmetic.

``sim_fraction_of_flop_limit`` and ``sim_fraction_of_memory_limit`` compare the measured rate with them.
``sim_load_average_1min`` is the machine's load when the figures were taken (other processes share the cores).

Run: ``python benchmarks/bench_sim.py`` or ``road-env bench``.
"""

from __future__ import annotations

import math
import os
import statistics
import time

import numpy as np
from threadpoolctl import threadpool_limits

from road_env.road import DEFAULT_BAND
from road_env.road.wheels import WheelGeometry, speed_plan
from road_env.simulate import simulate
from road_env.vehicle import build_model
from road_env.vehicle.nonlinear_run import worker_count

#: Flops of one sample of the linear full car: the 14-state step with 4 road inputs at both ends of the step,
#: and two output channels from the state and the road (multiply-adds count 2).
STEP_FLOPS = 2 * 14 * (14 + 8) + 2 * 2 * (14 + 8)


def gemm_gflops(n: int = 512, repeat: int = 5, dtype: type = np.float64) -> float:
    """Best ``n × n`` matrix-product rate of one BLAS thread [GFLOP/s] in ``dtype``."""
    rng = np.random.default_rng(0)
    a, b = rng.random((n, n)).astype(dtype), rng.random((n, n)).astype(dtype)
    out = np.empty((n, n), dtype=dtype)
    best = float("inf")
    with threadpool_limits(limits=1, user_api="blas"):
        np.matmul(a, b, out=out)
        for _ in range(repeat):
            t0 = time.perf_counter()
            np.matmul(a, b, out=out)
            best = min(best, time.perf_counter() - t0)
    return 2.0 * n**3 / best / 1e9


def copy_gb_per_s(n_bytes: int = 1 << 28, repeat: int = 3) -> float:
    """Best rate of one large ``np.copyto`` [GB/s], bytes read plus bytes written."""
    a = np.ones(n_bytes // 8)
    b = np.empty_like(a)
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        np.copyto(b, a)
        best = min(best, time.perf_counter() - t0)
    return 2.0 * n_bytes / best / 1e9


def method_flops(duration_s: float = 12.5, dt: float = 0.01, speed_kmh: float = 60.0) -> float:
    """Arithmetic per sample of the periodic-solution method for the full car, 2 outputs (module docstring)."""
    car = build_model("full")
    geo = WheelGeometry.of(car)
    T = round(duration_s / dt)
    dx = speed_kmh / 3.6 * dt
    N = geo.fft_length(T + 1, np.array([dx]), DEFAULT_BAND)
    plan = speed_plan(geo, dx, N, DEFAULT_BAND)
    n_out, n_x = 2, 2 * car.n_dof
    fft = (geo.n_corners + n_out) * 2.5 * N * math.log2(N)
    per_record = fft + 8 * n_out * geo.n_tracks * plan.n_in + (2 * n_x * n_out + 2 * n_out) * T
    return per_record / T


def _load() -> float:
    return os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")


def bench_sim_samples_per_s(
    n_records: int = 2048, duration_s: float = 12.5, repeat: int = 3
) -> dict[str, float]:
    """The throughput figure and the limit it is compared with (module docstring)."""
    simulate("full", n_records=8, duration_s=1.0, seed=0)  # warm-up (imports, caches)
    times, cpu = [], []
    samples = 0
    for r in range(repeat):
        c0, t0 = time.process_time(), time.perf_counter()
        res = simulate("full", n_records=n_records, duration_s=duration_s, seed=r, sensor_noise=0.05)
        times.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
        samples = res.channels.shape[0] * res.channels.shape[1]
        del res
    rate = samples / min(times)
    threads = min(worker_count(), os.cpu_count() or 1)
    gflops = gemm_gflops()
    flops = method_flops(duration_s)
    bandwidth = copy_gb_per_s()
    per_sample = 8.0 * (4 + 2 + 2 + 2)  # road (4 wheels), response buffer, clean and noisy channels
    flop_limit = threads * gflops * 1e9 / flops
    memory_limit = bandwidth * 1e9 / per_sample
    return {
        "sim_samples_per_s": rate,
        "sim_samples_per_s_median": samples / statistics.median(times),
        "sim_samples_per_cpu_s": samples / min(cpu),
        "sim_seconds": min(times),
        "sim_samples": float(samples),
        "sim_threads": float(threads),
        "sim_gemm_gflops": gflops,
        "sim_gemm_gflops_float32": gemm_gflops(dtype=np.float32),
        "sim_method_flops": flops,
        "sim_flop_limit_samples_per_s": flop_limit,
        "sim_fraction_of_flop_limit": rate / flop_limit,
        "sim_step_flops": float(STEP_FLOPS),
        "sim_step_limit_samples_per_s": threads * gflops * 1e9 / STEP_FLOPS,
        "sim_copy_gb_per_s": bandwidth,
        "sim_bytes_per_sample": per_sample,
        "sim_memory_limit_samples_per_s": memory_limit,
        "sim_fraction_of_memory_limit": rate / memory_limit,
        "sim_load_average_1min": _load(),
    }


def run(quick: bool = False) -> dict[str, float]:
    return bench_sim_samples_per_s(n_records=256 if quick else 2048, repeat=2 if quick else 3)


if __name__ == "__main__":
    for k, v in run().items():
        print(f"{k}: {v:.4g}")
