"""Batched road observation wrappers for the native vector environments (``gymnasium.make_vec``, next-step
autoreset): the same layout and values per sub-environment as :mod:`estimators.streaming.wrappers`, also across
autoresets."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import VectorEnv, VectorWrapper

from road_env.validation import lag_steps

from .features import RoadFeatures, env_settings
from .preview import TrackPairFeatures, check_preview
from .protocol import stepper
from .wrappers import estimator_for_env, estimator_input, is_full_car, road_features, wrapped_space

__all__ = ["RoadEstimateVectorObservation", "TrueRoadVectorObservation"]


class _RoadVectorBase(VectorWrapper):
    _features: RoadFeatures | TrackPairFeatures

    def _init_space(self) -> None:
        env = self.env
        space = env.single_observation_space
        self._n_obs = space.shape[0]
        self.single_observation_space = wrapped_space(space, self._features, env_settings(env))
        self.observation_space = gym.vector.utils.batch_space(self.single_observation_space, env.num_envs)
        self._prev_done = np.zeros(env.num_envs, dtype=bool)

    def _road(self, obs: np.ndarray, info: dict[str, Any]) -> np.ndarray:
        raise NotImplementedError

    def _clear(self, mask: np.ndarray) -> None:
        raise NotImplementedError

    def _out(self, obs: np.ndarray, feats: np.ndarray) -> np.ndarray:
        out = np.empty((obs.shape[0], self._n_obs + feats.shape[1]), dtype=np.float32)
        out[:, : self._n_obs] = obs
        out[:, self._n_obs :] = feats
        return out

    def reset(self, *, seed: Any = None, options: dict[str, Any] | None = None):
        obs, info = self.env.reset(seed=seed, options=options)
        n = self.num_envs
        mask = np.ones(n, dtype=bool)
        if options is not None and "reset_mask" in options:
            mask = np.asarray(options["reset_mask"], dtype=bool)
        self._start(obs, info, mask)
        self._prev_done[mask] = False
        return self._out(obs, self._last), info

    def _start(self, obs: np.ndarray, info: dict[str, Any], mask: np.ndarray) -> None:
        self._clear(mask)
        f = self._features
        f.set_speed(np.asarray(info["speed"], float), mask)
        r = self._road(obs, info, mask)
        f.reset(r, mask)
        feats = f.push(r, mask)  # the other sub-environments did not step
        self._last[mask] = feats[mask]

    def step(self, actions: Any):
        obs, reward, terminated, truncated, info = self.env.step(actions)
        f = self._features
        reset = self._prev_done
        if reset.any():  # next-step autoreset: these sub-environments return a new episode's first sample
            self._clear(reset)
            f.set_speed(np.asarray(info["speed"], float), reset)
        r = self._road(obs, info, None)
        if reset.any():
            f.reset(r, reset)
        self._last = f.push(r)
        self._prev_done = np.logical_or(terminated, truncated)
        return self._out(obs, self._last), reward, terminated, truncated, info


class RoadEstimateVectorObservation(_RoadVectorBase):
    """Batched :class:`RoadEstimateObservation` for the native vector environments (``gymnasium.make_vec``)."""

    def __init__(
        self,
        env: VectorEnv,
        estimator: Any = None,
        *,
        preview_s: float | str | None = None,
        n_preview: int | None = None,
        preview: str | None = None,
    ) -> None:
        super().__init__(env)
        st = env_settings(env)
        n_points = n_preview if n_preview is not None else (8 if preview is None else 16)
        check_preview(preview, preview_s, st.wheelbase, is_full_car(env))
        self.estimator = estimator = estimator_for_env(estimator, st)
        self._cols, self._sign = estimator_input(st.sensors, estimator, preview)
        self._k = self._cols.shape[0]  # estimator rows per sub-environment (tracks)
        self._stepper = stepper(estimator, env.num_envs * self._k, self._cols.shape[1])
        self._features = road_features(
            env.num_envs, st, self._stepper.lag_steps, 0, preview, preview_s, n_points, is_full_car(env)
        )
        self._last = np.zeros((env.num_envs, self._features.size))
        self._init_space()

    def _clear(self, mask: np.ndarray) -> None:
        self._stepper.reset(np.repeat(mask, self._k))

    def _road(self, obs: np.ndarray, info: dict[str, Any], mask: np.ndarray | None) -> np.ndarray:
        n, k = obs.shape[0], self._k
        u = (np.asarray(obs, np.float64)[:, self._cols] * self._sign).reshape(n * k, -1)
        if mask is not None and not mask.all():  # partial reset: step only the reset sub-environments
            st = self._stepper
            rows = np.repeat(mask, k)
            if hasattr(st, "step_reset"):  # its state has a shared clock (FIR rings): a masked step
                r = st.step_reset(u, rows)
            else:
                saved = _stepper_state(st, ~rows)
                r = st.step(u)
                _restore_stepper_state(st, ~rows, saved)
        else:
            r = self._stepper.step(u)
        r = np.where(np.isfinite(r), r, 0.0)
        return r if k == 1 else r.reshape(n, k)


class TrueRoadVectorObservation(_RoadVectorBase):
    """Batched :class:`TrueRoadObservation` for the native vector environments."""

    def __init__(
        self,
        env: VectorEnv,
        *,
        lag_s: float = 0.0,
        preview_s: float | str | None = None,
        n_preview: int | None = None,
        preview: str | None = None,
    ) -> None:
        super().__init__(env)
        st = env_settings(env)
        L = lag_steps(lag_s, st.dt)
        n_points = n_preview if n_preview is not None else (8 if preview is None else 16)
        self._n_tracks = 1 if preview is None else 2
        self._features = road_features(env.num_envs, st, L, L, preview, preview_s, n_points, is_full_car(env))
        self._last = np.zeros((env.num_envs, self._features.size))
        self._init_space()

    def _clear(self, mask: np.ndarray) -> None:
        pass

    def _road(self, obs: np.ndarray, info: dict[str, Any], mask: np.ndarray | None) -> np.ndarray:
        r = np.asarray(info["road"], np.float64)
        return r[:, 0].copy() if self._n_tracks == 1 else r[:, :2].copy()


def _stepper_state(st: Any, mask: np.ndarray) -> dict[str, Any]:
    """Copy of the per-environment state arrays of a stepper (rows ``mask``)."""
    return {
        k: v[mask].copy()
        for k, v in vars(st).items()
        if isinstance(v, np.ndarray) and v.ndim >= 1 and v.shape[0] == st.n_envs and k.startswith("_")
    }


def _restore_stepper_state(st: Any, mask: np.ndarray, saved: dict[str, Any]) -> None:
    for k, v in saved.items():
        getattr(st, k)[mask] = v
