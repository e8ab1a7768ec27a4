"""The comfort reward of the semi-active task, as the env's reward hook (``RoadEnv.reward_hook``).

:class:`WkComfortReward`: the environment's documented cost with its heave term replaced by the ISO 2631-1
**Wk-weighted** heave acceleration squared — the quantity the evaluation scores — computed online by the same
digital filter as :func:`agents.comfort.wk_rms` (:class:`agents.comfort.WkFilter`, from rest at each reset):
``reward = −(w_heave·w² + Σ other terms)`` with the env's weights (pitch and roll acceleration: ISO factors;
(dynamic / static tire load)² ×10; travel). ``info["reward_terms"]["heave_acc"]`` becomes ``w_heave·w²`` and
``info["wk_heave_acc"]`` is ``w``. The heave acceleration is the observation's ``heave_acc`` channel (exact with
``sensor_noise=0``, as in the task). The filter's state (order one) is :attr:`WkComfortReward.state`, which
:class:`agents.observation.RewardStateObservation` appends to the observation.

:func:`use_wk_reward` installs it on an env.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from ...comfort import WkFilter

__all__ = ["WkComfortReward", "use_wk_reward"]


class WkComfortReward:
    """Reward hook: the env's cost with the heave term Wk-weighted (module docstring)."""

    def __init__(self, env: Any) -> None:
        base = env.unwrapped
        if "heave_acc" not in base.config.sensors:
            raise ValueError(
                f"WkComfortReward needs the 'heave_acc' sensor; the env has {base.config.sensors}"
            )
        self._i_heave = list(base.config.sensors).index("heave_acc")
        self._w_heave = base.config.weights["heave_acc"]
        self.wk = WkFilter(1.0 / base.config.dt)

    @property
    def state(self) -> np.ndarray:
        """The Wk filter's normalised state."""
        return self.wk.state

    def reset(self, env: Any, obs: np.ndarray, info: dict[str, Any]) -> None:
        self.wk.reset()

    def comfort_terms(self, obs: np.ndarray, info: dict[str, Any]) -> dict[str, float]:
        """Advance the filter; the step's reward terms with the heave term Wk-weighted (also written to
        ``info``)."""
        w = self.wk.step(float(obs[self._i_heave]))
        terms = dict(info["reward_terms"])
        terms["heave_acc"] = self._w_heave * w * w
        info["reward_terms"] = terms
        info["wk_heave_acc"] = w
        return terms

    def __call__(self, obs: np.ndarray, info: dict[str, Any]) -> float:
        return -float(sum(self.comfort_terms(obs, info).values()))


def use_wk_reward(env: gym.Env) -> WkComfortReward:
    """Install :class:`WkComfortReward` as ``env``'s reward hook; returns it."""
    hook = WkComfortReward(env)
    env.unwrapped.reward_hook = hook
    return hook
