"""Per-step cost of the road observation wrappers (:mod:`estimators.streaming`), single and batched.

* ``wrapper_estimate_us_single``: extra time per step of ``RoadEstimateObservation`` (shipped default
  estimator, 3 accelerations, FIR over 12 s, with the wheelbase preview) over the bare semi-active env — the
  difference of the best-of-``repeat`` step times, interleaved. Target <= 30 µs.
* ``wrapper_true_us_single``: the same for ``TrueRoadObservation``; ``*_core_us_single``: the wrapper's own
  work per step timed alone (no env step; far less noisy on a loaded machine).
* ``wrapper_estimate_us_per_env_batched``: the batched wrapper on the native vector env at ``num_envs``,
  extra time per sub-environment step. Target <= 1 µs. Also the Kalman-filter estimator (``*_kalman_*``) and
  the shipped neural estimator (``*_neural_*``: linear FIR + causal TCN residual, 3 accelerations, lag 0;
  targets <= 50 µs single, <= 5 µs per env batched).

Run: ``python benchmarks/bench_wrappers.py`` (``--quick`` for a short run).
"""

from __future__ import annotations

import sys
import time
import warnings

import gymnasium as gym
import numpy as np

import road_env  # noqa: F401

ENV_ID = "road_env/FullCar-v0"
SENSORS = ("heave_acc", "roll_acc", "pitch_acc", "susp_vel_LF", "susp_vel_RF", "susp_vel_LR", "susp_vel_RR")


def _single_time(env: gym.Env, actions: np.ndarray) -> float:
    env.reset(seed=0)
    step = env.step
    t0 = time.perf_counter()
    for a in actions:
        step(a)
    return (time.perf_counter() - t0) / len(actions)


def _vec_time(env, actions: np.ndarray, n_steps: int) -> float:
    env.reset(seed=0)
    step = env.step
    t0 = time.perf_counter()
    for _ in range(n_steps):
        step(actions)
    return (time.perf_counter() - t0) / (n_steps * env.num_envs)


def _core_us(w: gym.Env, n: int) -> float:
    """The wrapper's own work per step (estimator step, history, observation), without the env step."""
    obs, info = w.env.reset(seed=0)
    road, push, observation = w._road, w._features.push, w.observation
    t0 = time.perf_counter()
    for _ in range(n):
        w._last = push(road(obs, info))
        observation(obs)
    return 1e6 * (time.perf_counter() - t0) / n


def run(quick: bool = False) -> dict[str, float]:
    """Figures of the module docstring; BLAS is limited to one thread while timing (a shared machine)."""
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:  # pragma: no cover
        return _run(quick)
    with threadpool_limits(1):
        return _run(quick)


def _run(quick: bool) -> dict[str, float]:
    from estimators import KalmanRoadEstimator
    from estimators.defaults import default_estimator, select_default
    from estimators.streaming import (
        RoadEstimateObservation,
        RoadEstimateVectorObservation,
        TrueRoadObservation,
    )

    n_steps = 300 if quick else 1200
    repeat = 3 if quick else 5
    num_envs = 256 if quick else 1024
    kw = {"control": "semi_active", "sensors": SENSORS, "road_class": "C"}
    rng = np.random.default_rng(0)
    acts = rng.uniform(-1, 1, (n_steps, 4)).astype(np.float32)
    bare = gym.make(ENV_ID, **kw)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        lin = select_default(SENSORS, lag="shortest", kind="wiener")
        neu = default_estimator(("heave_acc", "roll_acc", "pitch_acc"), 0.0, kind="neural")
        est = RoadEstimateObservation(gym.make(ENV_ID, **kw), lin, preview_s="wheelbase")
        neu_w = RoadEstimateObservation(gym.make(ENV_ID, **kw), neu, preview_s="wheelbase")
        true = TrueRoadObservation(gym.make(ENV_ID, **kw), preview_s="wheelbase")
        kal = KalmanRoadEstimator(("heave_acc", "pitch_acc"), road_class="C").fit()
        kal_w = RoadEstimateObservation(gym.make(ENV_ID, **kw), kal, preview_s="wheelbase")
    times: dict[str, list[float]] = {"bare": [], "est": [], "true": [], "kal": [], "neu": []}
    for _ in range(repeat):
        times["bare"].append(_single_time(bare, acts))
        times["est"].append(_single_time(est, acts))
        times["true"].append(_single_time(true, acts))
        times["kal"].append(_single_time(kal_w, acts))
        times["neu"].append(_single_time(neu_w, acts))
    best = {k: min(v) for k, v in times.items()}
    core = {
        k: min(_core_us(w, n_steps) for _ in range(repeat))
        for k, w in (("est", est), ("true", true), ("kal", kal_w), ("neu", neu_w))
    }
    out = {
        "env_step_us_single": 1e6 * best["bare"],
        "wrapper_estimate_us_single": 1e6 * (best["est"] - best["bare"]),
        "wrapper_true_us_single": 1e6 * (best["true"] - best["bare"]),
        "wrapper_kalman_us_single": 1e6 * (best["kal"] - best["bare"]),
        "wrapper_estimate_core_us_single": core["est"],
        "wrapper_true_core_us_single": core["true"],
        "wrapper_kalman_core_us_single": core["kal"],
        "wrapper_neural_us_single": 1e6 * (best["neu"] - best["bare"]),
        "wrapper_neural_core_us_single": core["neu"],
    }
    vsteps = 50 if quick else 200
    va = rng.uniform(-1, 1, (num_envs, 4)).astype(np.float32)
    vbare = gym.make_vec(ENV_ID, num_envs=num_envs, vectorization_mode="vector_entry_point", **kw)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        vest = RoadEstimateVectorObservation(
            gym.make_vec(ENV_ID, num_envs=num_envs, vectorization_mode="vector_entry_point", **kw),
            lin,
            preview_s="wheelbase",
        )
        vneu = RoadEstimateVectorObservation(
            gym.make_vec(ENV_ID, num_envs=num_envs, vectorization_mode="vector_entry_point", **kw),
            neu,
            preview_s="wheelbase",
        )
        vkal = RoadEstimateVectorObservation(
            gym.make_vec(ENV_ID, num_envs=num_envs, vectorization_mode="vector_entry_point", **kw),
            kal,
            preview_s="wheelbase",
        )
    vt: dict[str, list[float]] = {"bare": [], "est": [], "kal": [], "neu": []}
    for _ in range(repeat):
        vt["bare"].append(_vec_time(vbare, va, vsteps))
        vt["est"].append(_vec_time(vest, va, vsteps))
        vt["kal"].append(_vec_time(vkal, va, vsteps))
        vt["neu"].append(_vec_time(vneu, va, vsteps))
    vb = {k: min(v) for k, v in vt.items()}
    out.update(
        {
            "vec_num_envs": float(num_envs),
            "vec_env_step_us_per_env": 1e6 * vb["bare"],
            "wrapper_estimate_us_per_env_batched": 1e6 * (vb["est"] - vb["bare"]),
            "wrapper_kalman_us_per_env_batched": 1e6 * (vb["kal"] - vb["bare"]),
            "wrapper_neural_us_per_env_batched": 1e6 * (vb["neu"] - vb["bare"]),
        }
    )
    return out


if __name__ == "__main__":
    for k, v in run(quick="--quick" in sys.argv).items():
        print(f"{k:40s} {v:.4g}")
