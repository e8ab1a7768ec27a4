"""The vector env's next episodes prepared on a worker thread (``prefetch="thread"``, the default), on the
stepping thread (``"inline"``) or by the autoreset (``"off"``): the same episodes bit for bit, through
autoresets, unforeseen resets, copies and close()."""

from __future__ import annotations

import copy
import pickle
import threading

import gymnasium as gym
import numpy as np
import pytest

import road_env  # noqa: F401  (registers the ids)

MODES = ("thread", "inline", "off")
# two chunks of 32 cars, episodes of 20 steps, noise and a speed range: every draw of an episode is exercised
KW = {"duration_s": 0.2, "speed_kmh": (40.0, 90.0), "road_class": ("A", "D"), "sensor_noise": 0.05}
N = 40


def _workers() -> list[threading.Thread]:
    return [t for t in threading.enumerate() if t.name.startswith("road_env-prefetch")]


def _run(env, n_steps: int) -> list[np.ndarray]:
    zero = np.zeros(env.num_envs, dtype=np.int64)
    out = []
    for _ in range(n_steps):
        obs, reward, term, trunc, info = env.step(zero)
        out += [obs, reward, term, trunc, info["road"]]
    return out


@pytest.mark.parametrize("env_id", ["road_env/FullCar-v0", "road_env/QuarterCar-v0"])
def test_modes_give_identical_episodes_across_autoresets(env_id):
    runs = {}
    for mode in MODES:
        vec = gym.make_vec(env_id, num_envs=N, prefetch=mode, **KW).unwrapped
        vec.reset(seed=300)
        runs[mode] = _run(vec, 65)  # three autoresets of all 40
        vec.close()
    for mode in ("inline", "off"):
        for a, b in zip(runs["thread"], runs[mode], strict=True):
            np.testing.assert_array_equal(a, b)
    # and the single env's episodes (seed + i), past the first autoreset
    vec = gym.make_vec(env_id, num_envs=N, prefetch="thread", **KW).unwrapped
    vec.reset(seed=300)
    _run(vec, 21)  # the autoreset step: the second episodes are in place
    for i in (0, 31, 32, 39):
        env = gym.make(env_id, **KW).unwrapped
        env.reset(seed=300 + i)
        env.reset()
        np.testing.assert_array_equal(vec._Q[:, :, i], env.episode.q)
    vec.close()


@pytest.mark.parametrize(
    "second",
    [{"seed": 7}, {"options": {"speed_kmh": 55.0}}, {"options": {"reset_mask": np.arange(N) % 3 == 0}}],
)
def test_unforeseen_reset_while_the_worker_runs_draws_as_without_prefetch(second):
    """Right after a reset the worker is still drawing; a reset it did not foresee cancels it and restores
    the generators, whatever chunk it had reached."""
    runs = []
    for mode in ("thread", "off"):
        vec = gym.make_vec("road_env/FullCar-v0", num_envs=N, prefetch=mode, **KW).unwrapped
        vec.reset(seed=41)
        vec.reset(**second)
        runs.append([vec._Q.copy(), *_run(vec, 45)])
        vec.close()
    for a, b in zip(*runs, strict=True):
        np.testing.assert_array_equal(a, b)


def test_close_stops_the_worker_thread():
    before = len(_workers())
    vec = gym.make_vec("road_env/HalfCar-v0", num_envs=N, **KW)
    vec.reset(seed=1)
    assert len(_workers()) == before + 1
    vec.close()
    assert len(_workers()) == before
    vec.close()  # twice is fine
    inline = gym.make_vec("road_env/HalfCar-v0", num_envs=N, prefetch="inline", **KW)
    inline.reset(seed=1)
    assert len(_workers()) == before
    inline.close()


@pytest.mark.parametrize("clone", [lambda e: pickle.loads(pickle.dumps(e)), copy.deepcopy])
def test_copies_made_while_the_worker_runs_continue_identically(clone):
    vec = gym.make_vec("road_env/FullCar-v0", num_envs=N, **KW).unwrapped
    vec.reset(seed=12)
    twin = clone(vec)  # right after the reset: the worker may be mid-chunk
    assert twin._pool is None
    a, b = _run(vec, 45), _run(twin, 45)
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x, y)
    assert twin._pool is not None  # the copy made its own worker at its first autoreset
    for e in (vec, twin):
        e.close()


@pytest.mark.parametrize("mode", ["thread", "inline"])
def test_a_failing_synthesis_raises_in_the_step_instead_of_hanging(mode, monkeypatch):
    import road_env.envs.prefetch as prefetch

    def boom(*args, **kwargs):
        raise RuntimeError("boom")

    vec = gym.make_vec("road_env/QuarterCar-v0", num_envs=N, prefetch=mode, **KW).unwrapped
    monkeypatch.setattr(prefetch, "sample_batch", boom)
    vec.reset(seed=3)
    with pytest.raises(RuntimeError, match="boom"):
        _run(vec, 25)
    monkeypatch.undo()
    vec.close()


def test_bad_prefetch_names_the_choices():
    with pytest.raises(
        ValueError, match=r"prefetch must be one of \['thread', 'inline', 'off'\], got 'fork'"
    ):
        gym.make_vec("road_env/FullCar-v0", num_envs=2, prefetch="fork")
