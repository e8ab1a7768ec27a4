"""The discrete plant behind every road_env environment, and per-episode sampling of roads, speeds and noise.

This module holds no physics of its own: the model, its exact discretisation, the road synthesis, the road
under each wheel, the initial state and the noise scale all come from :mod:`road_env.vehicle`,
:mod:`road_env.road`, :mod:`road_env.simulate` and :mod:`road_env.spectral`, exactly as
:func:`road_env.simulate.simulate` uses them. What it adds is the bookkeeping both environment front doors
(:class:`~road_env.envs.base.RoadEnv` and :class:`~road_env.envs.vector.RoadVectorEnv`) share:

* **Outputs.** One output map for the observed channels followed by the reward channels, ``y = C x + Dq q +
  Dqd q' + Df f``, with the batch simulation's sampling convention: at sample k, ``q'`` is the slope of the
  step that ends at k (the first step's slope at k = 0) and ``f`` the force held over that step (0 at k = 0).
* **One-step map.** ``[x_{k+1}; y_{k+1}] = Mx x_k + Mq0 q_k + Mq1 q_{k+1} + Mf f_k``, the exact ZOH/FOH step
  of :class:`~road_env.vehicle.DiscreteStateSpace` with the outputs folded in, so a step is one small product.
* **Control.** Semi-active and active modes keep the passive LTI core (the paper's dampers) and add corner
  forces held constant over a step (zero-order hold). Active: ``f = F_max·a`` over the whole step — exact.
  With ``actuator_lag_s = τ > 0`` the held command ``u = F_max·a`` drives the acting force through
  ``τ ḟ = u − f``; ``f`` joins the state (``[z; ż; f]``, :func:`road_env.vehicle.with_actuator_lag`) and the
  same exact discretisation covers the lag, so a lagged step costs the same one product.
  Semi-active: the damper difference ``f(t) = −(c_cmd − c_passive)·v_rel(t)`` (``v_rel = D ż``, the
  suspension velocity) is applied as a held force on sub-steps of at most :data:`SEMI_ACTIVE_SUBSTEP` (4 per
  0.01 s step), each force equal to ``−Δc`` times the *mean* suspension velocity over its sub-step,
  ``D (z_{j+1} − z_j)/h``, so that each held force delivers the damper's exact impulse over its sub-step. As
  ``z_{j+1}`` depends linearly on the force, this is a small linear system per sub-step,
  ``(I + diag(Δc) S) f = r`` with ``S = D·Γ_f/h`` diagonally dominant, solved by a few Jacobi sweeps (exactly
  where they would converge slowly); the single environment folds the sweeps into one matrix per step. The
  scheme is second order in the sub-step. The plain explicit variant ``f = −Δc·v_rel(x_k)`` held over the
  whole step is first order and, at dt = 0.01 s with random damping commands, errs by 15–25 % of the peak
  against ``solve_ivp`` (the residual damping Δc·dt/m_wheel ≈ 1.2 is far from small); this scheme errs by
  < 0.5 % (1.4 % with the softest dampers throughout; measured in ``tests/road_env/test_envs.py``).
  Accelerations are then output with the instantaneous damper force ``−Δc·v_rel(t_{k+1})``.
* **The nonlinear car** (``vehicle="nonlinear"`` or a nonlinear parameter set) replaces the one-step map by
  the batch simulation's nonlinear time loop (:mod:`road_env.envs.nonlinear_plant`); ``model`` is then its
  linear core (spaces, noise scaling, rendering), and the episodes are drawn exactly as for the linear car.
* **Episodes.** The draw order from the episode's ``np.random.Generator`` is fixed: road class (only if
  several), speed (only if a range), the road under the wheels (:mod:`road_env.road.wheels`, exactly as
  ``simulate`` draws it), then one 64-bit key for the sensor noise (always drawn); the noise of all ``T + 1``
  samples comes from a generator seeded with that key (:func:`road_env.road.gaussian.derived_generator`), and
  only when ``sensor_noise > 0``. So the random stream, and every later episode, does not depend on the noise
  level, and noise-free episodes draw no noise. With a fixed class and speed, an episode reset with seed s
  reproduces ``simulate(seed=s, n_records=1)``, which draws in the same order: the same road, noise and (to
  rounding) signals.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from gymnasium import spaces
from threadpoolctl import ThreadpoolController

from road_env.envs.config import (
    ACTIVE_MAX_FORCE,
    REWARD_TERMS,
    SEMI_ACTIVE_DAMPING,
    SEMI_ACTIVE_SUBSTEP,
    TRAVEL_REF,
    EnvConfig,
    dampers_per_corner,
)
from road_env.envs.episodes import RESET_OPTIONS, sample_batch
from road_env.envs.nonlinear_plant import NonlinearPlant
from road_env.road import DEFAULT_BAND, RoadProfile
from road_env.road.wheels import WheelGeometry, profile_fit
from road_env.simulate import initial_state
from road_env.spectral import channel_rms
from road_env.validation import check_memory
from road_env.vehicle import (
    SecondOrderModel,
    as_nonlinear,
    build_model,
    discretize,
    state_space,
    with_actuator_lag,
)

__all__ = ["CHANNEL_RANGE", "RESET_OPTIONS", "Episode", "Plant", "blas_threads", "channel_range", "mm"]

#: Largest m·n·k of one BLAS product: OpenBLAS runs a product single-threaded up to 2^18 (its default
#: threshold) and multithreaded above; waking its threads between the small products of a step costs
#: milliseconds on a busy machine (a 10–25× slowdown of the 1024-car vector step, measured), so larger
#: products are split into row blocks below it.
_MAX_MNK = 1 << 18

#: Jacobi sweeps solve for the semi-active force while they contract at least this fast; else an exact solve.
_JACOBI_MAX_RATE = 0.2

#: Full-scale range of each channel kind (SI units; the sensors saturate there, observations are clipped to
#: it). Generous by design: on class E at 120 km/h every channel's stationary RMS is below 2.6 % of its range
#: (over 38 standard deviations to saturation); a linear car that reaches them has long left the linear regime
#: (tire lift-off) anyway.
CHANNEL_RANGE: dict[str, float] = {
    "heave_acc": 500.0,  # m/s² (≈ 50 g)
    "roll_acc": 500.0,  # rad/s²
    "pitch_acc": 500.0,  # rad/s²
    "body_acc": 500.0,  # m/s²
    "wheel_acc": 5000.0,  # m/s² (≈ 500 g)
    "body_vel": 50.0,  # m/s
    "wheel_vel": 50.0,  # m/s
    "susp_vel": 50.0,  # m/s
    "susp_defl": 2.0,  # m
    "tire_defl": 2.0,  # m
    "tire_force": 1e6,  # N
}


def blas_threads() -> int:
    """The largest thread count of the loaded BLAS libraries (threadpoolctl; 1 if none is found)."""
    global _BLAS
    if _BLAS is None:
        _BLAS = ThreadpoolController().select(user_api="blas").lib_controllers
    return max([c.get_num_threads() or 1 for c in _BLAS], default=1)


_BLAS: list[Any] | None = None


def mm(a: np.ndarray, b: np.ndarray, out: np.ndarray | None = None, split: bool = True) -> np.ndarray:
    """``a @ b`` for ``a`` (..., k) and ``b`` (k, n), split into row blocks small enough that BLAS stays on
    one thread (see ``_MAX_MNK``); the rows are computed exactly as by one product. ``out``: a C-contiguous
    array of the result's shape to write into. ``split=False``: one product (when BLAS runs on one thread
    anyway, :func:`blas_threads`)."""
    k, n = b.shape
    m = a.size // k if k else 0
    if not split or m * k * n <= _MAX_MNK or a.ndim == 1:
        return a @ b if out is None else np.matmul(a, b, out=out)
    lead = a.shape[:-1]
    a2 = a.reshape(m, k)
    res = np.empty((m, n), dtype=np.result_type(a2, b)) if out is None else out.reshape(m, n)
    rows = max(1, _MAX_MNK // (k * n))
    for i in range(0, m, rows):
        np.matmul(a2[i : i + rows], b, out=res[i : i + rows])
    return res.reshape(*lead, n)


def channel_range(channel: str) -> float:
    """Full-scale range (symmetric, SI) of a vehicle channel name (``"speed"`` is handled by the caller)."""
    if channel in CHANNEL_RANGE:
        return CHANNEL_RANGE[channel]
    return CHANNEL_RANGE[channel.rsplit("_", 1)[0]]


@dataclass(frozen=True, eq=False)
class Episode:
    """Everything random about one episode, drawn in ``reset`` (nothing is drawn while stepping).

    ``q`` (T+1, n_c) road under each corner at each sample [m]; ``offset`` (T+1, n_obs) what is added to the
    clean observation (sensor noise [SI], and the speed for a ``speed`` channel); ``speed`` [m/s];
    ``noise_std`` (n_obs,) [SI]; ``wheelbase`` [m] and ``rear_left`` (column of the rear-left wheel in ``q``,
    or None) to rebuild the road as a function of distance (:meth:`left_track`).
    """

    road_class: str
    gd_n0: float
    speed: float
    dt: float
    q: np.ndarray
    offset: np.ndarray
    noise_std: np.ndarray
    wheelbase: float
    rear_left: int | None

    def left_track(self) -> tuple[np.ndarray, np.ndarray]:
        """The left track's road, distances [m] (increasing, front-axle origin) and elevations [m]: the rear
        wheel's samples behind the start (``−wheelbase ≤ s < 0``), then the front wheel's samples."""
        s_front = self.speed * self.dt * np.arange(self.q.shape[0])
        if self.rear_left is None:
            return s_front, self.q[:, 0]
        s_rear = s_front - self.wheelbase
        behind = s_rear < s_front[0]
        return np.concatenate([s_rear[behind], s_front]), np.concatenate(
            [self.q[behind, self.rear_left], self.q[:, 0]]
        )


class Plant:
    """Matrices, spaces and episode sampling for one :class:`~road_env.envs.config.EnvConfig` (immutable).

    Everything is SI: speeds in m/s (``config.speed_range``), forces in N, damping rates in N·s/m.
    """

    def __init__(self, config: EnvConfig) -> None:
        self.config = config
        #: The nonlinear car's model (None for the linear car); its linear core is ``model``.
        self.nonlinear_model = as_nonlinear(config.model, config.vehicle)
        nl = self.nonlinear_model
        self.model: SecondOrderModel = build_model(config.model, config.vehicle) if nl is None else nl.linear
        self.n_steps = config.n_steps
        self.dt = config.dt
        self.n_c = self.model.n_corners
        self.sensors: tuple[str, ...] = config.sensors  # type: ignore[assignment]
        self.n_obs = len(self.sensors)
        self.phys_sensors = tuple(c for c in self.sensors if c != "speed")
        self.speed_index = self.sensors.index("speed") if "speed" in self.sensors else None
        self._init_state_space()
        self._init_output_maps()
        self._init_reward()
        self._init_observation_space()
        self._init_actions()
        self._init_roads()
        self._rms_cache: dict[float, np.ndarray] = {}
        self._phys_cols = [i for i, c in enumerate(self.sensors) if c != "speed"]
        self._rms_interp: tuple[np.ndarray, np.ndarray] | None = None  # log-speed nodes, unit-road RMS
        #: The nonlinear car's time loop (:mod:`road_env.envs.nonlinear_plant`), None for the linear car.
        self.nonlinear = None
        if nl is not None:
            self.nonlinear = NonlinearPlant(nl, self.dt, self.sensors, self.ss.channels, self.control,
                                            self.c_passive, self.damping, self.max_force)  # fmt: skip

    def _init_state_space(self) -> None:
        """The continuous and discrete models of the observed vehicle channels followed by the reward channels
        (``ss``, ``dss``; ``ss_car`` without the actuator lag) and of the observed channels alone (``dss_obs``)."""
        config, model = self.config, self.model
        corners = [f"_{c}" if c else "" for c in model.corner_names]
        #: The body-acceleration reward channels (heave/pitch/roll_acc) of this model.
        self.body_channels = tuple(t for t in REWARD_TERMS[config.model] if t.endswith("_acc"))
        self.reward_channels = (
            *self.body_channels,
            *(f"tire_force{c}" for c in corners),
            *(f"susp_defl{c}" for c in corners),
        )
        #: The car alone (the semi-active sub-steps and the passive scan use it); ``ss`` adds the actuator lag.
        self.ss_car = state_space(model, (*self.phys_sensors, *self.reward_channels))
        #: First-order actuator lag τ [s] (0: none); with a lag the state is ``[z; ż; f]``.
        self.actuator_lag_s = float(config.actuator_lag_s)
        lag = self.actuator_lag_s
        self.ss = self.ss_car if lag == 0 else with_actuator_lag(self.ss_car, lag)
        self.dss = discretize(self.ss, config.dt)
        self.ss_obs = state_space(model, self.phys_sensors)  # the batch simulation's exact output map
        self.dss_obs = discretize(self.ss_obs, config.dt)
        self.n_x = self.ss.n_states
        check_memory(
            f"an episode of {self.n_steps + 1} steps",
            # road, offsets and, in passive mode, the precomputed states and outputs (and the next episode's)
            16.0 * (self.n_steps + 1) * (2 * self.n_x + self.n_c + 3 * self.n_obs + 8),
            "use a shorter duration_s or a larger dt",
        )

    def _init_output_maps(self) -> None:
        """Output rows in sensor order (a ``speed`` row is zero: the speed enters through
        :attr:`Episode.offset`), then the reward rows: ``C, Dq, Dqd, Df``; the one-step map ``Mx, Mq0, Mq1,
        Mf`` (module docstring) and the suspension velocity ``Dv``."""
        rows = []
        j = 0
        for c in self.sensors:
            rows.append(None if c == "speed" else j)
            j += c != "speed"
        n_phys = len(self.phys_sensors)

        def stack(mat: np.ndarray) -> np.ndarray:
            obs = np.array([np.zeros(mat.shape[1]) if r is None else mat[r] for r in rows]).reshape(
                -1, mat.shape[1]
            )
            return np.vstack([obs, mat[n_phys:]])

        ss, d, dt, model = self.ss, self.dss, self.dt, self.model
        self.C, self.Dq, self.Dqd, self.Df = (stack(m) for m in (ss.C, ss.Dq, ss.Dqd, ss.Df))
        self.n_out = self.C.shape[0]
        C, Dq, Dqd, Df = self.C, self.Dq, self.Dqd, self.Df
        # y_{k+1} = C x_{k+1} + Dq q_{k+1} + Dqd (q_{k+1} − q_k)/dt + Df f_k, x_{k+1} from the exact step.
        self.Mx = np.vstack([d.Ad, C @ d.Ad])
        self.Mq0 = np.vstack([d.B0, C @ d.B0 - Dqd / dt])
        self.Mq1 = np.vstack([d.B1, C @ d.B1 + Dq + Dqd / dt])
        self.Mf = np.vstack([d.Bfd, C @ d.Bfd + Df])
        #: Suspension velocity D ż from the state (n_c, n_x).
        self.Dv = np.hstack(
            [np.zeros_like(model.D), model.D, np.zeros((self.n_c, self.n_x - 2 * model.n_dof))]
        )

    def _init_reward(self) -> None:
        """Reward: terms = (y_r ⊙ y_r) @ W, last column their weighted sum (reward = −last column)."""
        terms = REWARD_TERMS[self.config.model]
        self.reward_terms = terms
        w = self.config.weights
        n_c, n_body = self.n_c, len(self.body_channels)
        W = np.zeros((len(self.reward_channels), len(terms) + 1))
        for i, t in enumerate(terms[:n_body]):
            W[i, i] = w[t]  # (acc / 1 SI unit)²
        load = self.model.static_load
        for c in range(n_c):
            W[n_body + c, n_body] = w["tire_load"] / (n_c * load[c] ** 2)
            W[n_body + n_c + c, n_body + 1] = w["susp_travel"] / (n_c * TRAVEL_REF**2)
        W[:, -1] = W[:, :-1].sum(axis=1)
        self.W = W
        self.reward_slice = slice(self.n_obs, self.n_out)

    def _init_observation_space(self) -> None:
        """Sensor full-scale ranges; the speed channel spans the configured speed range [m/s]."""
        lo = np.empty(self.n_obs)
        hi = np.empty(self.n_obs)
        v_lo, v_hi = self.config.speed_range
        for i, c in enumerate(self.sensors):
            if c == "speed":
                lo[i], hi[i] = v_lo, v_hi
            else:
                hi[i] = channel_range(c)
                lo[i] = -hi[i]
        self.obs_low = lo.astype(np.float32)
        self.obs_high = hi.astype(np.float32)
        self.observation_space = spaces.Box(self.obs_low, self.obs_high, dtype=np.float32)

    def _init_actions(self) -> None:
        """Action space, semi-active damping map ``c_cmd − c_passive = semi_c1·a − semi_c0`` [N·s/m], active
        force ``max_force·a`` [N], and the semi-active sub-steps."""
        n_c, n_d = self.n_c, dampers_per_corner(self.config.model)
        self.control = self.config.control
        if self.control == "passive":
            self.action_space: spaces.Space[Any] = spaces.Discrete(1)
        else:
            self.action_space = spaces.Box(-1.0, 1.0, shape=(n_c,), dtype=np.float32)
        c_lo, c_hi = SEMI_ACTIVE_DAMPING
        self.c_passive = self.model.c_susp.copy()
        # semi-active: f = (c_passive − c_cmd) ⊙ v_rel with c_cmd = n_d·(c_mid + c_half·a)
        self.semi_c0 = self.c_passive - n_d * 0.5 * (c_lo + c_hi)
        self.semi_c1 = np.full(n_c, n_d * 0.5 * (c_hi - c_lo))
        self.max_force = np.full(n_c, n_d * ACTIVE_MAX_FORCE)
        self._init_semi_active(n_d)

    def _init_roads(self) -> None:
        """Road band, wheel geometry, a measured profile's class (checked long enough for an episode at the
        highest speed) and the powers of ``Ad`` for the passive prefix scan."""
        config, model = self.config, self.model
        self.band = DEFAULT_BAND
        self.geometry = WheelGeometry.of(model)
        self.road_profile: RoadProfile | None = config.road_profile  # type: ignore[assignment]
        if self.road_profile is not None:  # the class and Gd(n0) the episodes report and scale noise with
            self.profile_class, self.profile_gd = profile_fit(self.road_profile, self.band)
            need = model.wheelbase + config.speed_range[1] * config.dt * self.n_steps
            if need > self.road_profile.length:
                raise ValueError(
                    f"road_profile is {self.road_profile.length:.6g} m long, but an episode of {self.n_steps} "
                    f"steps at up to {config.speed_kmh[1]:g} km/h plus the wheelbase needs {need:.6g} m; "  # type: ignore[index]
                    "shorten duration_s or lower speed_kmh"
                )
        rear_left = [i for i, c in enumerate(model.corner_names) if c in ("LR", "R")]
        self.rear_left = rear_left[0] if rear_left else None
        powers = [self.dss_obs.Ad.T]  # (Ad^(2^l))ᵀ for the passive prefix scan
        while 2 ** len(powers) <= self.n_steps:
            powers.append(powers[-1] @ powers[-1])
        self._ad_powers = powers

    def _init_semi_active(self, n_d: int) -> None:
        """Sub-step matrices of the semi-active scheme (module docstring)."""
        model, dt = self.model, self.dt
        m = max(1, math.ceil(dt / SEMI_ACTIVE_SUBSTEP - 1e-9))
        h = dt / m
        dh = discretize(self.ss_car, h)  # semi-active mode has no actuator lag (EnvConfig)
        self.sub_m, self.sub_h = m, h
        self.DzT = np.hstack([model.D, np.zeros_like(model.D)]).T  # suspension deflection D z from the state
        eye = np.eye(2 * model.n_dof)
        self.sub_AX = np.hstack([dh.Ad.T, (dh.Ad.T - eye) @ self.DzT])  # x → [x_f, D (z_f − z)]
        self.sub_B0E = np.hstack([dh.B0.T, dh.B0.T @ self.DzT])
        self.sub_B1E = np.hstack([dh.B1.T, dh.B1.T @ self.DzT])
        self.sub_BfT = dh.Bfd.T
        S = (self.DzT.T @ dh.Bfd) / h  # mean suspension velocity over a sub-step per unit held force
        self.S_diag = np.diag(S).copy()
        S_off = S - np.diag(self.S_diag)
        self.S_offT = S_off.T
        c_lo, c_hi = SEMI_ACTIVE_DAMPING
        dc = np.stack([n_d * c_lo - self.c_passive, n_d * c_hi - self.c_passive])  # extremes of Δc
        den = 1.0 + dc * self.S_diag
        if np.any(den <= 0):
            raise ValueError(
                "semi-active damping range is too wide for this vehicle at this dt; use a smaller dt"
            )
        rate = float(np.max(np.abs(dc) * np.abs(S_off).sum(axis=1) / den))
        self.sub_exact = rate > _JACOBI_MAX_RATE
        if self.sub_exact or rate == 0:  # exact solve, or uncoupled corners (quarter car): diagonal is exact
            self.sub_sweeps = 0
        else:
            self.sub_sweeps = max(1, math.ceil(math.log(1e-5) / math.log(rate)))  # force to 1e-5 relative
        self.sub_S = S

    # ------------------------------------------------------------------ actions
    def delta_damping(self, action: np.ndarray) -> np.ndarray:
        """``c_cmd − c_passive`` per model corner [N·s/m] for clipped semi-active actions in [−1, 1]."""
        return self.semi_c1 * action - self.semi_c0

    def damping(self, action: np.ndarray) -> np.ndarray:
        """Commanded damping per model corner [N·s/m] for semi-active actions in [−1, 1]."""
        return self.c_passive + self.delta_damping(np.asarray(action, float))

    def sub_drive(self, q0: np.ndarray, q1: np.ndarray) -> np.ndarray:
        """Road terms of the semi-active sub-steps, (m, ..., n_x + n_c), for a road linear from ``q0`` to
        ``q1`` (..., n_c): each row is ``[d, d·Dzᵀ]`` with ``d`` the sub-step's road drive (see
        :meth:`semi_step`)."""
        m = self.sub_m
        out = np.empty((m, *q0.shape[:-1], self.n_x + self.n_c))
        dq = q1 - q0
        qa = q0
        for j in range(m):
            qb = q1 if j == m - 1 else q0 + dq * ((j + 1) / m)
            out[j] = mm(qa, self.sub_B0E) + mm(qb, self.sub_B1E)
            qa = qb
        return out

    def semi_step(self, x: np.ndarray, dc: np.ndarray, drive: np.ndarray) -> np.ndarray:
        """Advance states ``x`` (..., n_x) one step with the extra damping ``dc = c_cmd − c_passive`` (...,
        n_c) [N·s/m] held over it; ``drive`` from :meth:`sub_drive`. Per sub-step: the free response ``x_f``
        and its deflection increment ``u = D (z_f − z)`` in one product, then the held force ``f`` with
        ``f = −Δc ⊙ (u + D Γ_f f)/h`` (mean suspension velocity), then ``x ← x_f + Γ_f f``."""
        nx = self.n_x
        if self.sub_exact:
            M = np.eye(self.n_c) + dc[..., :, None] * self.sub_S
        else:
            invd = 1.0 / (1.0 + dc * self.S_diag)
        g = dc * (-1.0 / self.sub_h)
        for j in range(self.sub_m):
            w = mm(x, self.sub_AX) + drive[j]
            r = g * w[..., nx:]
            if self.sub_exact:
                f = np.linalg.solve(M, r[..., None])[..., 0]
            else:
                f = r * invd
                for _ in range(self.sub_sweeps):
                    f = (r - dc * mm(f, self.S_offT)) * invd
            x = w[..., :nx] + mm(f, self.sub_BfT)
        return x

    def semi_fold(self, dc: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """For one car: the sub-step of :meth:`semi_step` as ``x ← x P + (d_x + d_u G)`` (row vectors), i.e.
        ``(P, G)`` with the force solve folded in; the same Jacobi sweeps as a matrix iteration, so this
        equals :meth:`semi_step` to rounding. Cheaper for a single state (a handful of small products per
        step)."""
        invd = 1.0 / (1.0 + dc * self.S_diag)
        if self.sub_exact:
            K = np.linalg.inv(np.eye(self.n_c) + dc[:, None] * self.sub_S)
        else:
            K0 = np.diag(invd)
            K = K0
            if self.sub_sweeps:
                A = (invd * dc)[:, None] * self.S_offT.T
                for _ in range(self.sub_sweeps):
                    K = K0 - A @ K
        g = dc * (-1.0 / self.sub_h)
        G = (g[:, None] * K.T) @ self.sub_BfT
        P = self.sub_AX[:, : self.n_x] + self.sub_AX[:, self.n_x :] @ G
        return P, G

    # ------------------------------------------------------------------ episodes
    def sample_episode(self, rng: np.random.Generator, options: Mapping[str, Any] | None = None) -> Episode:
        """Draw one episode (class, speed, road, noise) from ``rng``, in the module docstring's order (the
        vector environment's sampler, :func:`road_env.envs.episodes.sample_batch`, for one environment)."""
        Q = np.empty((self.n_steps + 1, self.n_c, 1))
        d = sample_batch(self, [rng], options, Q, np.zeros(1, dtype=np.intp))
        offset = d.offset[:, 0] if d.offset is not None else np.repeat(d.const, self.n_steps + 1, axis=0)
        return Episode(
            d.road_class[0],
            float(d.gd_n0[0]),
            float(d.speed[0]),
            self.dt,
            Q[:, :, 0],
            offset,
            d.noise_std[0],
            self.model.wheelbase,
            self.rear_left,
        )

    def noise_std(self, gd: float, speed: float) -> np.ndarray:
        """Sensor-noise std per observed channel: ``sensor_noise × channel_rms`` (episode's class and speed).

        As in the batch simulation, the RMS is :func:`road_env.spectral.channel_rms` on a unit road scaled by
        √Gd(n0) (it scales exactly so); for a fixed speed the numbers are the batch simulation's own (cached).
        For a speed range the unit-road RMS is interpolated in log-speed from Chebyshev nodes over the range
        (relative deviation < 1e-7, checked when built), so that a reset costs no frequency-domain
        computation. The ``speed`` channel is noise-free.
        """
        std = np.zeros(self.n_obs)
        noise = self.config.sensor_noise
        if noise == 0 or not self.phys_sensors:
            return std
        v_lo, v_hi = self.config.speed_range
        if v_lo < v_hi and v_lo <= speed <= v_hi:
            unit = self._interpolated_rms(speed)
        else:
            if speed not in self._rms_cache:
                v = np.array([speed])
                self._rms_cache[speed] = channel_rms(self.model, self.phys_sensors, 1.0, v, self.band)[0]
            unit = self._rms_cache[speed]
        std[self._phys_cols] = noise * unit * math.sqrt(gd)
        return std

    def _interpolated_rms(self, speed: float) -> np.ndarray:
        """Unit-road channel RMS at ``speed`` [m/s] by barycentric Chebyshev interpolation in log-speed over
        the configured range; the node count doubles (32 … 128) until midpoints agree with ``channel_rms`` to
        1e-7 relative."""
        if self._rms_interp is None:
            a, b = (math.log(v) for v in self.config.speed_range)
            for n in (32, 64, 128):
                u = 0.5 * (a + b) + 0.5 * (b - a) * np.cos(np.pi * (np.arange(n) + 0.5) / n)
                values = channel_rms(self.model, self.phys_sensors, 1.0, np.exp(u), self.band)  # (n, n_ch)
                probe = np.exp(0.5 * (u[:-1] + u[1:])[:: max(1, n // 8)])
                exact = channel_rms(self.model, self.phys_sensors, 1.0, probe, self.band)
                approx = np.array([_barycentric(u, values, v) for v in probe])
                if np.max(np.abs(approx / exact - 1.0)) < 1e-7:
                    break
            # set once, when final: the prefetch's worker thread may read it meanwhile
            self._rms_interp = (u, values)
        return _barycentric(*self._rms_interp, speed)

    def initial_state(self, q0: np.ndarray) -> np.ndarray:
        """Static equilibrium on the road under the wheels at t = 0 (as the batch simulation starts); with an
        actuator lag the acting forces start at 0."""
        x0 = initial_state(self.model, q0)
        extra = self.n_x - x0.shape[-1]
        return x0 if extra == 0 else np.concatenate([x0, np.zeros((*x0.shape[:-1], extra))], axis=-1)

    def outputs(
        self, x: np.ndarray, q: np.ndarray, qd: np.ndarray, f: np.ndarray | None = None
    ) -> np.ndarray:
        """Clean output rows (observed channels, then reward channels) for states ``x`` (..., n_x)."""
        y = mm(x, self.C.T) + mm(q, self.Dq.T) + mm(qd, self.Dqd.T)
        return y if f is None else y + mm(f, self.Df.T)

    def reset_outputs(self, ep: Episode, x0: np.ndarray) -> np.ndarray:
        """Outputs at sample 0 (road slope of the first step, no force yet)."""
        qd0 = (ep.q[1] - ep.q[0]) / self.dt
        return self.outputs(x0, ep.q[0], qd0)

    def passive_rollout(self, ep: Episode) -> tuple[np.ndarray, np.ndarray]:
        """States (T+1, n_x) and clean outputs (T+1, n_out) of a whole passive episode.

        The recursion ``x[k+1] = Ad x[k] + B0 q[k] + B1 q[k+1]`` (the batch simulation's) is evaluated as a
        parallel prefix scan, ``⌈log2(T+1)⌉`` products with ``Ad^(2^l)`` over the whole episode instead of T
        small ones; it equals the sequential loop to rounding (~1e-15 relative), at a quarter of the cost.
        """
        q = ep.q
        dss = self.dss_obs
        X = np.empty((self.n_steps + 1, self.n_x))
        X[0] = self.initial_state(q[0])
        X[1:] = mm(q[:-1], dss.B0.T) + mm(q[1:], dss.B1.T)
        shift = 1
        for power in self._ad_powers:  # after the pass with Ad^(2^l), X[k] sums the last 2^(l+1) inputs
            X[shift:] = X[shift:] + mm(X[:-shift], power)
            shift *= 2
        slope = np.diff(q, axis=0) / self.dt
        qd = np.concatenate([slope[:1], slope])
        Y = self.outputs(X, q, qd)
        if self.phys_sensors:  # the observed channels with the batch simulation's own output map
            cols = [i for i, c in enumerate(self.sensors) if c != "speed"]
            Y[:, cols] = dss.output(X, q, qd)
        return X, Y

    def reward(self, y_reward: np.ndarray) -> np.ndarray:
        """Reward terms (..., n_terms) and, as the last column, their weighted sum (cost; reward = −cost)."""
        return mm(y_reward * y_reward, self.W)

    def clip_obs(self, obs: np.ndarray) -> np.ndarray:
        """Clip float32 observations in place to the sensor ranges and return them."""
        return np.minimum(np.maximum(obs, self.obs_low, out=obs), self.obs_high, out=obs)


def _barycentric(u: np.ndarray, values: np.ndarray, speed: float) -> np.ndarray:
    """The barycentric interpolant through ``values`` at Chebyshev nodes (first kind) ``u`` [log m/s], at
    ``speed`` [m/s]."""
    j = np.arange(u.size)
    w = (-1.0) ** j * np.sin(np.pi * (j + 0.5) / u.size)  # weights of Chebyshev nodes of the first kind
    diff = math.log(speed) - u
    hit = np.flatnonzero(diff == 0)
    if hit.size:
        return values[hit[0]].copy()
    c = w / diff
    return (c @ values) / c.sum()
