"""The downstream task: semi-active 7-DOF suspension with realistic sensors, with or without road information.

Every agent and controller sees the same base observation of the env ``sensors`` :data:`SENSORS` —
heave / roll / pitch acceleration (IMU), body vertical velocity at each corner (integrated corner
accelerometers), suspension velocity at each corner (differentiated travel sensors) and suspension
deflection at each corner (the travel sensors) — scaled by fixed factors (:data:`SCALES`). The road
variants append (through :mod:`estimators.streaming`):

* ``"none"``: nothing;
* ``"estimated"``: :class:`~estimators.streaming.RoadEstimateObservation` with the shipped linear filter
  (kind ``wiener``, the one the shipped policies were trained on) for the accelerations (front-left road, lag 0) and a preview of the last ``wheelbase/speed`` seconds of
  the estimate (8 points) — what the rear axle is about to meet;
* ``"true"``: :class:`~estimators.streaming.TrueRoadObservation`, the same layout from the true road (oracle).

Road values are divided by :data:`ROAD_SCALE`.

Reward (``reward="wk"``, the default, :class:`WkComfortReward`): the environment's documented cost with its
heave term replaced by the ISO 2631-1 **Wk-weighted** heave acceleration squared — the quantity the
evaluation scores — computed online by the same digital filter as :func:`agents.comfort.wk_rms`; the
filter's state (normalised) is appended to the observation so that the reward stays a function of what the
agent sees. ``reward="env"`` keeps the env's own cost (unweighted heave acceleration). The other terms keep
their default weights: pitch and roll acceleration (ISO factors), (dynamic / static tire load)² ×10, travel.
Control: ``semi_active`` (damping 500–6000 N·s/m).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

import road_env  # noqa: F401  (registers the ids)
from road_env.validation import positive
from road_env.vehicle import FULL_CORNERS, build_model

from .controllers import C_MAX, C_MIN, damping_to_action, divide_by_velocity, make_controller

__all__ = [
    "ACTIONS",
    "ENV_ID",
    "FORCE_SCALE_N",
    "REWARDS",
    "ROAD_MODES",
    "ROAD_SCALE",
    "SCALES",
    "SENSORS",
    "ResidualAction",
    "ScaleObservation",
    "WkComfortReward",
    "make_task_env",
    "task_env_kwargs",
]

ENV_ID = "road_env/FullCar-v0"
SENSORS: tuple[str, ...] = (
    "heave_acc",
    "roll_acc",
    "pitch_acc",
    *tuple(f"body_vel_{c}" for c in FULL_CORNERS),
    *tuple(f"susp_vel_{c}" for c in FULL_CORNERS),
    *tuple(f"susp_defl_{c}" for c in FULL_CORNERS),
)
#: Divisors of the base channels (about their RMS on class C at 60 km/h, passive car).
SCALES = np.array([1.0, 1.5, 1.0] + [0.1] * 4 + [0.15] * 4 + [0.006] * 4, dtype=np.float32)
#: Divisor of the appended road values [m].
ROAD_SCALE = 0.02
ROAD_MODES = ("none", "estimated", "true")
REWARDS = ("wk", "env")
ACTIONS = ("damping", "force")
#: Force per unit agent action of a force-command residual [N] (about 2–3× the RMS damper force on class C).
FORCE_SCALE_N = 1000.0
N_PREVIEW = 8


def task_env_kwargs(road_class: Any = ("B", "C"), speed_kmh: Any = (30.0, 100.0), **extra: Any) -> dict:
    """Keywords of the task environment (semi-active full car with :data:`SENSORS`)."""
    return {
        "control": "semi_active",
        "sensors": SENSORS,
        "road_class": road_class,
        "speed_kmh": speed_kmh,
        "sensor_noise": 0.0,
        **extra,
    }


class ResidualAction(gym.Wrapper, gym.utils.RecordConstructorArgs):
    """The agent's action corrects a classical controller's, as a damping or as a force command.

    ``action="damping"``: ``a = clip(a_ctrl + a_agent, −1, 1)`` in the env's damping actions.
    ``action="force"``: the agent commands a damper force correction ``Δf = F·a_agent`` (``F`` =
    :data:`FORCE_SCALE_N` per corner) on top of the controller's damper force ``f_ctrl = −c_ctrl·v_rel``, and
    the damper is set to realise the total as far as it can, ``c = clip(−(f_ctrl + Δf)/v_rel, c_min, c_max)``
    (the clipped-optimal law; a policy linear in the state then is a clipped linear state feedback, which a
    damping action can only express through the division by ``v_rel``). ``controller=None`` with a force
    action has no base (``f_ctrl = 0``). In both, ``a_agent = 0`` reproduces the controller. ``scale``
    (> 0) multiplies the agent's action first: a scale below 1 bounds how far the agent can move from the
    controller (residual policy learning). The controller and ``v_rel = D ż`` read the latest
    ``info["state"]``.
    """

    def __init__(
        self, env: gym.Env, controller: str | None = "skyhook", action: str = "damping", scale: float = 1.0
    ) -> None:
        gym.utils.RecordConstructorArgs.__init__(self, controller=controller, action=action, scale=scale)
        gym.Wrapper.__init__(self, env)
        self.scale = positive("scale", scale, "1")
        if action not in ACTIONS:
            raise ValueError(f"action must be one of {ACTIONS}, got {action!r}")
        if controller is None and action == "damping":
            raise ValueError("a damping residual needs a controller; give controller= or action='force'")
        self.controller = None if controller is None else make_controller(controller)
        self.mode = action
        self._model = build_model("full")
        self._D = np.asarray(self._model.D)
        self._state = np.zeros(self._model.n_states)

    def reset(self, **kwargs: Any):
        obs, info = self.env.reset(**kwargs)
        self._state = info["state"]
        return obs, info

    def command(self, action: Any) -> np.ndarray:
        """The env action (damping command in [−1, 1]) for the agent's ``action`` in the current state."""
        a = self.scale * np.asarray(action, dtype=np.float64)
        info = {"state": self._state}
        if self.mode == "damping":
            return np.clip(self.controller.act(None, info) + a, -1.0, 1.0).astype(np.float32)
        v_rel = self._D @ self._model.split_state(self._state)[1]
        c_ctrl = 0.0 if self.controller is None else self.controller.damping(self._state)
        force = -c_ctrl * v_rel + FORCE_SCALE_N * a
        return damping_to_action(np.clip(divide_by_velocity(-force, v_rel), C_MIN, C_MAX))

    def step(self, action: Any):
        obs, r, term, trunc, info = self.env.step(self.command(action))
        self._state = info["state"]
        return obs, r, term, trunc, info


class WkComfortReward(gym.Wrapper, gym.utils.RecordConstructorArgs):
    """Reward with the heave term Wk-weighted (ISO 2631-1), and the Wk filter's state appended to the observation.

    The heave acceleration ``a`` is the observation's ``heave_acc`` channel (exact with ``sensor_noise=0``,
    as in the task). The digital Wk filter (:func:`agents.comfort.wk_filter`) runs as a state-space system
    ``s' = A s + B a``, ``w = C s + D a`` from rest at each reset; the reward is ``−(w_heave·w² + Σ other
    terms)`` with the env's weights and ``info["reward_terms"]["heave_acc"]`` replaced by ``w_heave·w²``.
    The appended state is divided by its stationary RMS for white unit input (the filter's controllability
    Gramian) so that it is of order one. Observation: ``[env observation, s / σ_s]``.
    """

    def __init__(self, env: gym.Env) -> None:
        import scipy.linalg
        import scipy.signal

        from .comfort import wk_filter

        gym.utils.RecordConstructorArgs.__init__(self)
        gym.Wrapper.__init__(self, env)
        base = env.unwrapped
        if "heave_acc" not in base.config.sensors:
            raise ValueError(
                f"WkComfortReward needs the 'heave_acc' sensor; the env has {base.config.sensors}"
            )
        self._i_heave = list(base.config.sensors).index("heave_acc")
        self._w_heave = base.config.weights["heave_acc"]
        a, b, c, d = scipy.signal.zpk2ss(*scipy.signal.sos2zpk(wk_filter(1.0 / base.config.dt)))
        # scipy.signal has no stateful single-sample filter; one small mat-vec per step is cheapest.
        gram = scipy.linalg.solve_discrete_lyapunov(a, b @ b.T)
        sigma = np.sqrt(np.maximum(np.diag(gram), 1e-30))
        # work in the normalised coordinates s_n = s / σ: A_n = S⁻¹ A S, B_n = S⁻¹ B, C_n = C S
        self._A = a * sigma[None, :] / sigma[:, None]
        self._B = b[:, 0] / sigma
        self._C = c[0] * sigma
        self._D = float(d[0, 0])
        self._s = np.zeros(len(sigma))
        sp = env.observation_space
        n = len(sigma)
        self.observation_space = gym.spaces.Box(
            np.concatenate([sp.low, np.full(n, -np.inf)]).astype(np.float32),
            np.concatenate([sp.high, np.full(n, np.inf)]).astype(np.float32),
            dtype=np.float32,
        )

    def _obs(self, obs: np.ndarray) -> np.ndarray:
        return np.concatenate([obs, self._s]).astype(np.float32)

    def reset(self, **kwargs: Any):
        obs, info = self.env.reset(**kwargs)
        self._s = np.zeros_like(self._s)
        return self._obs(obs), info

    def step(self, action: Any):
        obs, _, term, trunc, info = self.env.step(action)
        acc = float(obs[self._i_heave])
        w = float(self._C @ self._s) + self._D * acc
        self._s = self._A @ self._s + self._B * acc
        terms = dict(info["reward_terms"])
        terms["heave_acc"] = self._w_heave * w * w
        info = {**info, "reward_terms": terms, "wk_heave_acc": w}
        return self._obs(obs), -float(sum(terms.values())), term, trunc, info


class ScaleObservation(gym.ObservationWrapper, gym.utils.RecordConstructorArgs):
    """Divide the observation by fixed per-channel factors (declared space scaled alike)."""

    def __init__(self, env: gym.Env, scales: np.ndarray) -> None:
        gym.utils.RecordConstructorArgs.__init__(self, scales=scales)
        gym.ObservationWrapper.__init__(self, env)
        self.scales = np.asarray(scales, dtype=np.float32)
        sp = env.observation_space
        self.observation_space = gym.spaces.Box(sp.low / self.scales, sp.high / self.scales, dtype=np.float32)

    def observation(self, observation: np.ndarray) -> np.ndarray:
        return (observation / self.scales).astype(np.float32)


def make_task_env(
    road: str = "none",
    estimator: Any = None,
    residual: str | None = None,
    reward: str = "wk",
    action: str = "damping",
    residual_scale: float = 1.0,
    **kwargs: Any,
) -> gym.Env:
    """The task environment for an agent with road information ``road`` in :data:`ROAD_MODES`;
    ``residual="skyhook"`` makes the action a correction of that controller's (:class:`ResidualAction`);
    ``reward`` in :data:`REWARDS` (``"wk"``: :class:`WkComfortReward`); ``action`` in :data:`ACTIONS`
    (``"force"``: force-command residual, also without a controller); ``residual_scale`` bounds the
    correction (:class:`ResidualAction` ``scale``)."""
    if road not in ROAD_MODES:
        raise ValueError(f"road must be one of {ROAD_MODES}, got {road!r}")
    if reward not in REWARDS:
        raise ValueError(f"reward must be one of {REWARDS}, got {reward!r}")
    env = gym.make(ENV_ID, **task_env_kwargs(**kwargs))
    if residual is not None or action != "damping":
        env = ResidualAction(env, residual, action, residual_scale)
    scales = SCALES
    if road != "none":
        from estimators.streaming import RoadEstimateObservation, TrueRoadObservation

        if road == "estimated":
            if estimator is None:
                # the shipped policies were trained on the linear filter's output: pinned, so that they keep
                # seeing what they were trained on when the measured default kind changes
                from estimators.defaults import select_default
                from estimators.streaming.features import env_settings

                estimator = select_default(env_settings(env).sensors, lag="shortest", kind="wiener")
            env = RoadEstimateObservation(env, estimator, preview_s="wheelbase", n_preview=N_PREVIEW)
        else:
            env = TrueRoadObservation(env, preview_s="wheelbase", n_preview=N_PREVIEW)
        extra = np.full(2 + N_PREVIEW, ROAD_SCALE, dtype=np.float32)
        extra[1] = 1.0  # the lag [s] stays as it is
        scales = np.concatenate([SCALES, extra])
    if reward == "wk":
        env = WkComfortReward(env)
        scales = np.concatenate([scales, np.ones(env.observation_space.shape[0] - len(scales), np.float32)])
    return ScaleObservation(env, scales)
