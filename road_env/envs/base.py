"""Shared thin base of the road_env environments: reset draws an episode, step advances the discrete plant.

The physics lives in :mod:`road_env.vehicle` (model, exact discretisation) and the road in
:mod:`road_env.road`; :class:`~road_env.envs.plant.Plant` arranges both for stepping. Everything random is
drawn in :meth:`RoadEnv.reset` from ``self.np_random`` (class, speed, road, sensor noise for every sample), so
:meth:`RoadEnv.step` only indexes precomputed road contributions:

* passive mode: the action cannot change anything, so ``reset`` simulates the whole episode at once (the batch
  simulation's recursion, as a prefix scan) and ``step`` returns its samples;
* active mode: ``step`` is one small matrix-vector product ``[x; y] = Mx x + Mf f + G[k]`` with the road term
  ``G`` precomputed in ``reset``;
* semi-active mode: four sub-steps ``x ← x P + e_j`` with the held-force solve folded into ``P`` (see
  :mod:`road_env.envs.plant`), then the outputs;
* the nonlinear car (every mode): one step of the batch simulation's nonlinear time loop, for a batch of one
  (:mod:`road_env.envs.nonlinear_plant`); ``info`` then also flags, per corner, lift-off and contact with the
  jounce bumper and the rebound stop.
"""

from __future__ import annotations

import importlib.util
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
from gymnasium.error import DependencyNotInstalled

from road_env.envs.config import EnvConfig
from road_env.envs.plant import Episode, Plant, mm
from road_env.validation import as_seed, real_action

__all__ = ["RoadEnv"]

#: ``"human"`` rendering is offered only where pygame is installed (``pip install road-env[render]``), so that
#: Gymnasium's ``check_env``, which tries every listed mode, passes without it.
HAS_PYGAME = importlib.util.find_spec("pygame") is not None
PYGAME_HINT = (
    'render_mode="human" needs pygame: run `pip install road-env[render]` ("rgb_array" needs nothing extra)'
)

#: Action types that take the passive fast path when equal to 0 (anything else goes through a full check).
_ZERO_TYPES = frozenset({int, np.int64, np.int32, np.intp, np.uint8, np.int8, np.int16, np.uint64, np.uint32})


class RoadEnv(gym.Env[np.ndarray, Any]):
    """A car at constant speed over a random ISO 8608 road (see the concrete environments for the docs).

    Subclasses fix :attr:`MODEL`; with ``MODEL = None`` the ``model`` keyword chooses it (the family id).
    """

    metadata: ClassVar[dict[str, Any]] = {
        "render_modes": ["rgb_array", "human"] if HAS_PYGAME else ["rgb_array"],
        "render_fps": 100,
    }
    MODEL: ClassVar[str | None] = None
    #: A task's reward (``None``: the env's own, ``−Σ info["reward_terms"]``). An object with
    #: ``reset(env, obs, info)``, called at the end of every ``reset``, and ``__call__(obs, info) -> float``,
    #: called at the end of every ``step`` with the step's observation and info; its value is the step's reward
    #: and it may rewrite ``info`` (e.g. a reward term). Set per env: ``env.unwrapped.reward_hook = hook``.
    reward_hook: Any = None

    def __init__(self, render_mode: str | None = None, **kwargs: Any) -> None:
        if self.MODEL is not None:
            if kwargs.get("model", self.MODEL) != self.MODEL:
                raise ValueError(
                    f"{type(self).__name__} is the {self.MODEL} car; got model={kwargs['model']!r} (use "
                    "road_env/QuarterToFullCar-v0 with model='quarter'|'half'|'full' to choose the model)"
                )
            kwargs["model"] = self.MODEL
        self.config = EnvConfig.from_kwargs(render_mode=render_mode, **kwargs)
        if render_mode == "human" and not HAS_PYGAME:
            raise DependencyNotInstalled(PYGAME_HINT)
        self.plant = Plant(self.config)
        self.render_mode = render_mode
        self.metadata = {**type(self).metadata, "render_fps": max(1, round(1.0 / self.config.dt))}
        self.observation_space = self.plant.observation_space
        self.action_space = self.plant.action_space

        self._nl_state: Any = None
        self._episode: Episode | None = None
        self._k = -1
        self._renderer: Any = None

    # ------------------------------------------------------------------ Gymnasium API
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Start an episode: draw class, speed, road and noise from ``self.np_random``; the car starts at
        static equilibrium on the road under its wheels. ``options``: ``road_class`` and/or ``speed_kmh`` for
        this episode (other keys raise ``ValueError``)."""
        if getattr(self, "_closed", False):
            raise RuntimeError("reset() called after close(); make a new environment")
        super().reset(seed=as_seed(seed))
        p = self.plant
        ep = p.sample_episode(self.np_random, options)
        self._episode = ep
        x0 = p.initial_state(ep.q[0])
        events: dict[str, np.ndarray] = {}
        if p.nonlinear is not None:
            self._nl_state, y0 = p.nonlinear.initial(ep.q[:1], ep.q[1:2])
            x0 = self._nl_state.x[:, 0].copy()
            self._x = x0
            obs0 = p.clip_obs((y0[0, : p.n_obs] + ep.offset[0]).astype(np.float32))
            events = {k: v[0] for k, v in p.nonlinear.events(self._nl_state).items()}
        elif p.control == "passive":
            X, Y = p.passive_rollout(ep)
            obs = (Y[:, : p.n_obs] + ep.offset).astype(np.float32)
            self._obs_table = p.clip_obs(obs)
            cost = p.reward(Y[:, p.reward_slice])
            self._rewards = (-cost[:, -1]).tolist()
            self._term_rows = cost[:, :-1].tolist()
            self._X = X
            self._x = X[0]
            obs0 = self._obs_table[0].copy()
        else:
            q = ep.q
            if p.control == "semi_active":  # road terms of the sub-steps, and of the outputs after each step
                self._drive = np.ascontiguousarray(p.sub_drive(q[:-1], q[1:]).swapaxes(0, 1))
                G = mm(q[1:], p.Dq.T) + mm(np.diff(q, axis=0) / p.dt, p.Dqd.T)
                G[:, : p.n_obs] += ep.offset[1:]
            else:
                G = mm(q[:-1], p.Mq0.T) + mm(q[1:], p.Mq1.T)
                G[:, p.n_x : p.n_x + p.n_obs] += ep.offset[1:]
            self._G = G
            self._x = x0
            y0 = p.reset_outputs(ep, x0)
            obs0 = p.clip_obs((y0[: p.n_obs] + ep.offset[0]).astype(np.float32))
        self._k = 0
        info = {
            "road": ep.q[0].copy(),
            "time": 0.0,
            "distance": 0.0,
            "speed": ep.speed,
            "road_class": ep.road_class,
            "state": x0.copy(),
            **events,
        }
        if self.reward_hook is not None:
            self.reward_hook.reset(self, obs0, info)
        if self.render_mode == "human":
            self.render()
        return obs0, info

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """Advance one step ``dt``; see the class docstring of the concrete environment for the spaces."""
        k = self._k
        p = self.plant
        if not 0 <= k < p.n_steps:
            if getattr(self, "_closed", False):
                raise RuntimeError("step() called after close(); make a new environment")
            raise RuntimeError(
                "step() called before reset() or after the episode ended (truncated); call reset() first"
            )
        events: dict[str, np.ndarray] = {}
        if p.nonlinear is not None:
            x, obs, reward, terms, events = self._nl_step(k, action)
            k += 1
            self._k = k
        elif p.control == "passive":
            if action.__class__ not in _ZERO_TYPES or action != 0:
                self._check_passive_action(action)
            k += 1
            self._k = k
            x = self._X[k]
            self._x = x
            obs = self._obs_table[k].copy()
            reward = self._rewards[k]
            terms = self._term_rows[k]
        else:
            a = self._clipped_action(action)
            x = self._x
            if p.control == "semi_active":
                dc = p.semi_c1 * a - p.semi_c0  # c_cmd − c_passive
                P, Gf = p.semi_fold(dc)
                d = self._drive[k]
                nx = p.n_x
                e = d[:, :nx] + d[:, nx:] @ Gf
                for j in range(p.sub_m):
                    x = x @ P + e[j]
                y = p.C @ x - p.Df @ (dc * (p.Dv @ x)) + self._G[k]
            else:
                z = p.Mx @ x + p.Mf @ (p.max_force * a) + self._G[k]
                x = z[: p.n_x]
                y = z[p.n_x :]
            k += 1
            self._k = k
            self._x = x
            obs = y[: p.n_obs].astype(np.float32)
            np.minimum(np.maximum(obs, p.obs_low, out=obs), p.obs_high, out=obs)
            cost = ((y[p.n_obs :] ** 2) @ p.W).tolist()
            reward = -cost.pop()
            terms = cost
        t = k * p.dt
        ep = self._episode
        info = {
            "road": ep.q[k].copy(),  # type: ignore[union-attr]
            "time": t,
            "distance": ep.speed * t,  # type: ignore[union-attr]
            "speed": ep.speed,  # type: ignore[union-attr]
            "road_class": ep.road_class,  # type: ignore[union-attr]
            "state": x.copy(),
            "reward_terms": dict(zip(p.reward_terms, terms, strict=True)),
            **events,
        }
        if self.reward_hook is not None:
            reward = float(self.reward_hook(obs, info))
        if self.render_mode == "human":
            self.render()
        return obs, reward, False, k == p.n_steps, info

    def render(self) -> np.ndarray | None:
        """``"rgb_array"``: a (H, W, 3) uint8 side view; ``"human"``: draws it in a pygame window."""
        if self.render_mode is None:
            gym.logger.warn(
                "You are calling render method without specifying any render mode. "
                "You can specify the render_mode at initialization, "
                f'e.g. gym.make("{self.spec.id if self.spec else "road_env/FullCar-v0"}", '
                'render_mode="rgb_array")'
            )
            return None
        if self._episode is None:
            raise RuntimeError("render() needs an episode: call reset() first")
        from road_env.envs.rendering import RoadRenderer

        if self._renderer is None:
            self._renderer = RoadRenderer(self.plant.model, fps=self.metadata["render_fps"])
        ep = self._episode
        dt = self.plant.dt
        frame = self._renderer.draw(self._x, ep, self._k * dt, self.plant.n_steps * dt)
        if self.render_mode == "human":
            self._renderer.show(frame)
            return None
        return frame

    def close(self) -> None:
        """Close the render window, if any (safe to call more than once); the environment cannot step after."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        self._closed = True
        self._k = -1
        super().close()

    # ------------------------------------------------------------------ helpers
    def _nl_step(
        self, k: int, action: Any
    ) -> tuple[np.ndarray, np.ndarray, float, list, dict[str, np.ndarray]]:
        """One step of the nonlinear car: state, observation, reward, reward terms and event flags."""
        p = self.plant
        nl = p.nonlinear
        if p.control == "passive":
            if action.__class__ not in _ZERO_TYPES or action != 0:
                self._check_passive_action(action)
            a = None
        else:
            a = self._clipped_action(action)[None]
        q = self._episode.q  # type: ignore[union-attr]
        self._nl_state, y = nl.step(self._nl_state, q[k : k + 1], q[k + 1 : k + 2], a)  # type: ignore[union-attr]
        x = self._nl_state.x[:, 0].copy()
        self._x = x
        obs = (y[0, : p.n_obs] + self._episode.offset[k + 1]).astype(np.float32)  # type: ignore[union-attr]
        np.minimum(np.maximum(obs, p.obs_low, out=obs), p.obs_high, out=obs)
        cost = ((y[0, p.n_obs :] ** 2) @ p.W).tolist()
        reward = -cost.pop()
        events = {key: v[0] for key, v in nl.events(self._nl_state).items()}  # type: ignore[union-attr]
        return x, obs, reward, cost, events

    def _clipped_action(self, action: Any) -> np.ndarray:
        """A semi-active or active action as float64 of shape (n_c,), clipped to [−1, 1]; NaN and ±inf
        refused (a finite out-of-range value acts as the bound)."""
        a = real_action(action)
        if a.shape != (self.plant.n_c,):
            self._bad_action_shape(action, a)
        if not np.isfinite(a).all():
            raise ValueError(f"action must be finite (NaN and ±inf are refused), got {action!r}")
        return np.minimum(np.maximum(a, -1.0), 1.0)  # out-of-range actions act as the bound

    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        state["_renderer"] = None  # windows and surfaces do not pickle; a new one opens on the next render()
        return state

    def _check_passive_action(self, action: Any) -> None:
        a = np.asarray(action)
        if a.shape != ():
            raise ValueError(
                "passive mode takes the single do-nothing action 0 of Discrete(1) (a scalar), got shape "
                f"{a.shape}: "
                f"{action!r}"
            )
        if (
            a.dtype.kind not in "biuf" or a != 0
        ):  # 0, 0.0 or False: the do-nothing action, as in the vector env
            raise ValueError(
                f"passive mode takes the single do-nothing action 0 of Discrete(1), got {action!r}"
            )

    def _bad_action_shape(self, action: Any, a: np.ndarray) -> None:
        raise ValueError(
            f"{self.config.control} action must have shape {(self.plant.n_c,)} (one value in [-1, 1] per "
            "corner "
            f"{self.plant.model.corner_names}), got shape {a.shape}: {action!r}"
        )

    @property
    def episode(self) -> Episode | None:
        """The current episode (road under the wheels, speed, class, noise); None before the first reset."""
        return self._episode
