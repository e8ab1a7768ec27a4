"""One evaluation episode of an actor on a task environment, and its metrics.

An *actor* is anything with ``act(obs, info) -> action`` and ``reset()``: the classical controllers of the
tasks (``agents.tasks.*``), :class:`PassiveActor` and trained policies (:class:`PolicyActor`).

:func:`run_episode` (the semi-active table) reads the scaled task observation; its metrics, after the
first :data:`WARMUP_S` seconds of the episode:

* ``wk_rms_heave`` — ISO 2631-1 Wk-weighted RMS heave acceleration [m/s²] (:mod:`agents.comfort`);
* ``rms_pitch_acc`` [rad/s²];
* ``rel_dyn_tire_load`` — RMS dynamic tire load / static load, over corners and time;
* ``rms_travel_m`` — RMS suspension deflection over corners [m]; ``travel_hits`` — samples with any corner
  beyond ±:data:`~agents.comfort.TRAVEL_LIMIT_M`;
* ``mean_reward`` — the env's reward per step.

:func:`active_metrics` (the active-preview and class-schedule tables) reads the uncompensated sensors
(``info["raw_obs"]`` where a wrapper sets it) and adds the RMS roll acceleration and, on the nonlinear car, the
fraction of samples on a jounce bumper; :func:`mean_metrics` averages such results.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from road_env.vehicle import build_model

from .comfort import TRAVEL_LIMIT_M, wk_rms
from .observation import SCALES

__all__ = ["WARMUP_S", "PassiveActor", "PolicyActor", "active_metrics", "mean_metrics", "run_episode"]

WARMUP_S = 1.0


class PolicyActor:
    """An SB3 policy as an actor: ``act(obs, info)`` → its deterministic action; ``reset()`` does nothing."""

    def __init__(self, model: Any) -> None:
        self.model = model

    def act(self, obs: np.ndarray, info: dict[str, Any]) -> np.ndarray:
        return self.model.predict(obs, deterministic=True)[0]

    def reset(self) -> None:
        pass


def run_episode(actor: Any, env: Any, seed: int) -> dict[str, float]:
    """One episode of ``actor`` (``act(obs, info)``) on ``env`` (a task env); returns its metrics."""
    model = build_model("full")
    D = np.asarray(model.D)
    w_tire = env.unwrapped.config.weights["tire_load"]
    dt = env.unwrapped.config.dt
    obs, info = env.reset(seed=seed)
    actor.reset()
    heave, pitch, tire, defl, rew = [], [], [], [], []
    done = False
    while not done:
        obs, r, term, trunc, info = env.step(actor.act(obs, info))
        done = term or trunc
        base = obs[: len(SCALES)] * SCALES
        heave.append(base[0])
        pitch.append(base[2])
        tire.append(info["reward_terms"]["tire_load"] / w_tire)
        defl.append(D @ model.split_state(info["state"])[0])
        rew.append(r)
    k0 = round(WARMUP_S / dt)
    defl_a = np.asarray(defl)[k0:]
    return {
        "wk_rms_heave": wk_rms(np.asarray(heave), dt, WARMUP_S),
        "rms_pitch_acc": float(np.sqrt(np.mean(np.square(pitch[k0:])))),
        "rel_dyn_tire_load": float(np.sqrt(np.mean(tire[k0:]))),
        "rms_travel_m": float(np.sqrt(np.mean(defl_a**2))),
        "travel_hits": int((np.abs(defl_a) > TRAVEL_LIMIT_M).any(axis=1).sum()),
        "mean_reward": float(np.mean(rew)),
    }


class PassiveActor:
    """The zero action: the active car with its actuators idle (on the semi-active car: mid-range damping)."""

    def reset(self) -> None:
        pass

    def act(self, obs: Any, info: dict[str, Any]) -> np.ndarray:
        return np.zeros(4, np.float32)


def active_metrics(
    actor: Any, env: Any, seed: int, options: dict[str, Any] | None = None
) -> dict[str, float]:
    """One episode: Wk RMS heave [m/s²], RMS pitch and roll acceleration [rad/s²], RMS dynamic tire load /
    static, RMS suspension travel [m] (after :data:`WARMUP_S`); on the nonlinear car also the fraction of
    samples with a corner on its jounce bumper (``info["jounce_bumper"]``). The tire term is divided by its weight
    (``info["reward_weights"]`` where a reward hook sets it, else the env's)."""
    base = env.unwrapped
    model, dt = base.plant.model, base.plant.dt
    weights = base.config.weights
    D = np.asarray(model.D)
    obs, info = env.reset(seed=seed, options=options)
    actor.reset()
    heave, pitch, roll, tire, defl, bump = [], [], [], [], [], []
    done = False
    while not done:
        obs, _, term, trunc, info = env.step(actor.act(obs, info))
        done = term or trunc
        raw = np.asarray(info.get("raw_obs", obs), float)
        heave.append(raw[0])
        roll.append(raw[1])
        pitch.append(raw[2])
        tire.append(info["reward_terms"]["tire_load"] / info.get("reward_weights", weights)["tire_load"])
        defl.append(D @ info["state"][: model.n_dof])
        if "jounce_bumper" in info:
            bump.append(bool(np.any(info["jounce_bumper"])))
    k0 = round(WARMUP_S / dt)
    defl_a = np.asarray(defl)[k0:]
    extra = {"bumper_fraction": float(np.mean(bump[k0:]))} if bump else {}
    return {
        "wk_rms_heave": wk_rms(np.asarray(heave), dt, WARMUP_S),
        "rms_pitch_acc": float(np.sqrt(np.mean(np.square(pitch[k0:])))),
        "rms_roll_acc": float(np.sqrt(np.mean(np.square(roll[k0:])))),
        "rel_dyn_tire_load": float(np.sqrt(np.mean(tire[k0:]))),
        "rms_travel_m": float(np.sqrt(np.mean(defl_a**2))),
        **extra,
    }


def mean_metrics(ms: list[dict[str, float]]) -> dict[str, float]:
    """Key-wise mean of several :func:`active_metrics` results (episodes or policies)."""
    return {k: float(np.mean([m[k] for m in ms])) for k in ms[0]}
