"""Deployable active controllers without preview, and one episode's metrics on the active task.

:class:`ActiveSkyhook`: ``f = −c_sky · v_body`` per corner from the corner body-velocity sensors (integrated
corner accelerometers, :data:`agents.task.SENSORS`), clipped to the actuator limit; no road, no state — what a
production active suspension without preview can do. :func:`active_metrics` scores an episode as
:func:`agents.rollout.run_episode` does, plus the RMS roll acceleration.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..comfort import wk_rms
from ..rollout import WARMUP_S

__all__ = ["ActiveSkyhook", "PassiveActor", "active_metrics", "mean_metrics"]

#: Column of the first corner body velocity in the task sensors (heave, roll, pitch first).
_BODY_VEL = slice(3, 7)


@dataclass
class ActiveSkyhook:
    """Active skyhook on the corner body velocities; ``c_sky`` [N·s/m], ``max_force_n`` [N]."""

    env: Any
    c_sky: float = 3000.0
    max_force_n: float = 2500.0

    def reset(self) -> None:
        pass

    def act(self, obs: Any, info: dict[str, Any]) -> np.ndarray:
        v = np.asarray(info.get("raw_obs", obs), float)[_BODY_VEL]
        f = np.clip(-self.c_sky * v, -self.max_force_n, self.max_force_n)
        return (f / self.env.unwrapped.plant.max_force).astype(np.float32)


class PassiveActor:
    """Zero force (the passive car with the actuators idle)."""

    def reset(self) -> None:
        pass

    def act(self, obs: Any, info: dict[str, Any]) -> np.ndarray:
        return np.zeros(4, np.float32)


def active_metrics(
    actor: Any, env: Any, seed: int, options: dict[str, Any] | None = None
) -> dict[str, float]:
    """One episode: Wk RMS heave [m/s²], RMS pitch and roll acceleration [rad/s²], RMS dynamic tire load /
    static, RMS suspension travel [m] (after :data:`~agents.rollout.WARMUP_S`); on the nonlinear car also the
    fraction of samples with a corner on its jounce bumper (``info["jounce_bumper"]``)."""
    base = env.unwrapped
    model, dt = base.plant.model, base.plant.dt
    w_tire = base.config.weights["tire_load"]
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
        tire.append(info["reward_terms"]["tire_load"] / w_tire)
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
