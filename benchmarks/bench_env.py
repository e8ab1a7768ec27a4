"""Environment step throughput next to Gymnasium's CartPole, in the same process (ratios, not asserted).

* ``env_vs_cartpole``: ``gymnasium.make("road_env/FullCar-v0")`` (passive, the default) against
  ``gymnasium.make("CartPole-v1")``, same number of steps, both through ``make``'s wrappers
  (PassiveEnvChecker, OrderEnforcing, TimeLimit) and both resetting whenever an episode ends (so episode
  resets are included: CartPole's every ~20 random steps, the car's road synthesis every 1250). Target >= 1.5.
* ``vec_vs_cartpole_vec``: the native vector env at 1024 sub-environments against CartPole's native vector env
  at 1024, over more steps than one episode of the car (so one autoreset of all 1024 roads is included).
  Target >= 1.0. ``vec_step_only_vs_cartpole_vec`` leaves the car's autoreset out (its steps still include
  preparing the next episodes, see below); ``vec_reset_s`` is the
  wall time of one explicit reset of all 1024 sub-environments (new roads for every car), best of ``repeat``.
  The next episodes are prepared while stepping (:mod:`road_env.envs.prefetch`): ``vec_autoreset_step_s`` is
  the step that autoresets all 1024 and ``vec_max_step_s`` the longest other step of the episode (the steps
  that prepare a chunk of next episodes), best of ``repeat``.
* ``vec_vs_cartpole_vec_inline``: the same as ``vec_vs_cartpole_vec`` with ``prefetch="inline"`` (the next
  episodes prepared on the stepping thread instead of the default worker thread), the peer of the default
  in the same process.
* ``vec_vs_cartpole_vec_float32``: the same as ``vec_vs_cartpole_vec`` with ``precision="float32"`` (the passive
  step's product in float32, within 1e-4 of each channel's RMS of the float64 default).
* ``*_median`` figures: the median of the ``repeat`` ratios (each ratio from one interleaved pair of runs);
  ``*_cpu`` figures: the same median with each run timed by its thread's CPU time (``time.thread_time``), so
  that time the scheduler gives to other processes on a shared machine counts for neither peer;
  ``*_process_cpu``: the same with the process's CPU time (every thread, so the prefetch's worker counts);
  ``env_load_average_1min``: the machine's load when they were taken.
* The same figures for the semi-active and active modes (``*_semi_active``, ``*_active``; their vector runs
  stay inside one episode).

Actions are drawn up front (seeded) so that sampling is not timed. Each measurement is the best of ``repeat``
runs, CartPole and the car interleaved, so that background load hits both alike.

Run: ``python benchmarks/bench_env.py`` (``--quick`` for a short run).
"""

from __future__ import annotations

import os
import statistics
import sys
import time
from typing import Any

import gymnasium as gym
import numpy as np

import road_env  # noqa: F401  (registers the ids)

ENV_ID = "road_env/FullCar-v0"


def _single_rate(env: gym.Env, actions: list[Any], seed: int) -> float:
    env.reset(seed=seed)
    step, reset = env.step, env.reset
    t0 = time.perf_counter()
    for a in actions:
        _, _, terminated, truncated, _ = step(a)
        if terminated or truncated:
            reset()
    return len(actions) / (time.perf_counter() - t0)


def _settle(env: Any) -> None:
    """Finish the car's pending prefetch (its worker thread) so that it does not run into the next timing."""
    pending = getattr(env.unwrapped, "_next", None)
    if pending is not None:
        pending.complete()


def _vector_rate(env: Any, actions: np.ndarray, n_steps: int, seed: int, warmup: int = 0) -> float:
    return _vector_rates(env, actions, n_steps, seed, warmup)[0]


def _vector_rates(
    env: Any, actions: np.ndarray, n_steps: int, seed: int, warmup: int = 0
) -> tuple[float, float, float]:
    """Sub-environment steps per second of wall time, of this thread's CPU time and of the process's CPU time
    (every thread: the prefetch's worker included)."""
    env.reset(seed=seed)
    for _ in range(warmup):
        env.step(actions)
    step = env.step
    c0, p0, t0 = time.thread_time(), time.process_time(), time.perf_counter()
    for _ in range(n_steps):
        step(actions)
    wall, cpu, proc = time.perf_counter() - t0, time.thread_time() - c0, time.process_time() - p0
    _settle(env)
    m = n_steps * env.num_envs
    return m / wall, m / max(cpu, 1e-9), m / max(proc, 1e-9)


def _step_latencies(env: Any, actions: np.ndarray, horizon: int, seed: int) -> tuple[float, float]:
    """Longest step of one episode and the autoreset step after it [s]."""
    env.reset(seed=seed)
    step = env.step
    times = []
    for _ in range(horizon + 1):
        t0 = time.perf_counter()
        step(actions)
        times.append(time.perf_counter() - t0)
    _settle(env)
    return max(times[:-1]), times[-1]


def bench_env_vs_cartpole(
    n_steps: int = 50_000, repeat: int = 3, control: str = "passive", env_id: str = ENV_ID
) -> dict[str, float]:
    """Single-environment steps/s of ``env_id`` and of CartPole-v1, both via ``gymnasium.make``."""
    cart = gym.make("CartPole-v1")
    car = gym.make(env_id, control=control)
    rng = np.random.default_rng(0)
    cart_actions = [int(a) for a in rng.integers(0, 2, n_steps)]
    if control == "passive":
        car_actions: list[Any] = [0] * n_steps
    else:
        shape = car.action_space.shape
        car_actions = list(rng.uniform(-1, 1, (n_steps, *shape)).astype(np.float32))  # type: ignore[misc]
    _single_rate(cart, cart_actions[:1000], 0)  # warm-up
    _single_rate(car, car_actions[:1000], 0)
    cart_r, car_r = [], []
    for r in range(repeat):
        cart_r.append(_single_rate(cart, cart_actions, r))
        car_r.append(_single_rate(car, car_actions, r))
    cart.close()
    car.close()
    best_cart, best_car = max(cart_r), max(car_r)
    return {
        "env_steps_per_s": best_car,
        "cartpole_steps_per_s": best_cart,
        "env_vs_cartpole": best_car / best_cart,
    }


def bench_vec_vs_cartpole_vec(
    num_envs: int = 1024,
    n_steps: int = 1300,
    repeat: int = 3,
    control: str = "passive",
    env_id: str = ENV_ID,
    precision: str = "float64",
    prefetch: str = "thread",
) -> dict[str, float]:
    """Native vector env steps/s (sub-environment steps) of ``env_id`` and of CartPole-v1 at ``num_envs``.

    ``n_steps`` > 1250 includes one autoreset of every car (1024 new roads); the step-only figure starts after
    the reset and stays inside one episode."""
    cart = gym.make_vec("CartPole-v1", num_envs=num_envs, vectorization_mode="vector_entry_point")
    car = gym.make_vec(
        env_id,
        num_envs=num_envs,
        vectorization_mode="vector_entry_point",
        control=control,
        precision=precision,
        prefetch=prefetch,
    )
    rng = np.random.default_rng(0)
    cart_a = rng.integers(0, 2, num_envs)
    car_a = (
        np.zeros(num_envs, dtype=np.int64)
        if control == "passive"
        else rng.uniform(-1, 1, car.action_space.shape).astype(np.float32)
    )
    inside = min(n_steps, 1000)
    cart_r, car_r, car_step, car_reset, cpu_ratio, proc_ratio = [], [], [], [], [], []
    for r in range(repeat):
        cart_wall, cart_cpu, cart_proc = _vector_rates(cart, cart_a, n_steps, r)
        car_wall, car_cpu, car_proc = _vector_rates(car, car_a, n_steps, r)
        cart_r.append(cart_wall)
        car_r.append(car_wall)
        cpu_ratio.append(car_cpu / cart_cpu)
        proc_ratio.append(car_proc / cart_proc)
        car_step.append(_vector_rate(car, car_a, inside, r, warmup=5))
        t0 = time.perf_counter()
        car.reset(seed=100 + r)
        car_reset.append(time.perf_counter() - t0)
        _settle(car)
    horizon = car.unwrapped.horizon
    lat = [_step_latencies(car, car_a, horizon, 200 + r) for r in range(repeat)] if n_steps > horizon else []
    cart.close()
    car.close()
    best_cart = max(cart_r)
    return {
        "vec_env_steps_per_s": max(car_r),
        "vec_env_step_only_steps_per_s": max(car_step),
        "cartpole_vec_steps_per_s": best_cart,
        "vec_vs_cartpole_vec": max(car_r) / best_cart,
        "vec_vs_cartpole_vec_median": statistics.median(c / p for c, p in zip(car_r, cart_r, strict=True)),
        "vec_vs_cartpole_vec_cpu": statistics.median(cpu_ratio),
        "vec_vs_cartpole_vec_process_cpu": statistics.median(proc_ratio),
        "vec_step_only_vs_cartpole_vec": max(car_step) / best_cart,
        "vec_reset_s": min(car_reset),
        **(
            {"vec_max_step_s": min(m for m, _ in lat), "vec_autoreset_step_s": min(a for _, a in lat)}
            if lat
            else {}
        ),
    }


def run(quick: bool = False) -> dict[str, float]:
    """All figures as one flat dict (the keys above; the controlled modes' suffixed by their mode)."""
    steps, vec_steps, repeat = (10_000, 300, 2) if quick else (50_000, 1300, 3)
    out: dict[str, float] = {}
    out.update(bench_env_vs_cartpole(steps, repeat))
    out.update(bench_vec_vs_cartpole_vec(1024, vec_steps, repeat))
    f32 = bench_vec_vs_cartpole_vec(1024, vec_steps, repeat, precision="float32")
    out["vec_vs_cartpole_vec_float32"] = f32["vec_vs_cartpole_vec"]
    out["vec_vs_cartpole_vec_float32_median"] = f32["vec_vs_cartpole_vec_median"]
    out["vec_vs_cartpole_vec_float32_cpu"] = f32["vec_vs_cartpole_vec_cpu"]
    inline = bench_vec_vs_cartpole_vec(1024, vec_steps, repeat, prefetch="inline")
    for key in ("", "_median", "_cpu", "_process_cpu"):
        out[f"vec_vs_cartpole_vec_inline{key}"] = inline[f"vec_vs_cartpole_vec{key}"]
    for control in ("semi_active", "active"):
        single = bench_env_vs_cartpole(steps // 5, repeat, control=control)
        vec = bench_vec_vs_cartpole_vec(1024, vec_steps // 3, repeat, control=control)
        out[f"env_steps_per_s_{control}"] = single["env_steps_per_s"]
        out[f"env_vs_cartpole_{control}"] = single["env_vs_cartpole"]
        out[f"vec_env_steps_per_s_{control}"] = vec["vec_env_steps_per_s"]
        out[f"vec_vs_cartpole_vec_{control}"] = vec["vec_vs_cartpole_vec"]
    out["env_load_average_1min"] = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    return out


if __name__ == "__main__":
    for key, value in run(quick="--quick" in sys.argv).items():
        print(f"{key}: {value:.4g}")
