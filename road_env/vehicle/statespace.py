"""Continuous state-space form of a :class:`SecondOrderModel` for chosen output channels, and its exact
discretisation (python-control style: the model and its discretisation are separate objects).

State ``x = [z; z']``; inputs: road displacement ``q`` and road velocity ``q'`` under each corner [m, m/s] and
corner forces ``f`` [N]::

    x' = A x + Bq q + Bqd q' + Bf f
    y  = C x + Dq q + Dqd q' + Df f
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.linalg

from road_env.validation import positive
from road_env.vehicle.models import MODEL_NAMES, SecondOrderModel

_BODY_ACC = {"heave": "heave_acc", "roll": "roll_acc", "pitch": "pitch_acc"}
_PER_CORNER = (
    "body_acc",
    "body_vel",
    "wheel_acc",
    "wheel_vel",
    "susp_defl",
    "susp_vel",
    "tire_defl",
    "tire_force",
)
_UNITS = {
    "heave_acc": "m/s^2",
    "roll_acc": "rad/s^2",
    "pitch_acc": "rad/s^2",
    "body_acc": "m/s^2",
    "body_vel": "m/s",
    "wheel_acc": "m/s^2",
    "wheel_vel": "m/s",
    "susp_defl": "m",
    "susp_vel": "m/s",
    "tire_defl": "m",
    "tire_force": "N",
}


#: Default sensor channels per model: the paper's heave and pitch acceleration; body heave for the quarter car.
DEFAULT_SENSORS: dict[str, tuple[str, ...]] = {
    "full": ("heave_acc", "pitch_acc"),
    "half": ("heave_acc", "pitch_acc"),
    "quarter": ("heave_acc",),
}


def _corner_names(model_name: str) -> tuple[str, ...]:
    return {"full": ("LF", "RF", "LR", "RR"), "half": ("F", "R"), "quarter": ("",)}[model_name]


def available_channels(model_name: str) -> tuple[str, ...]:
    """Channel names the model ``model_name`` can output (``docs/physics.md``). ``speed`` is added by the environments."""
    if model_name not in MODEL_NAMES:
        raise ValueError(f"unknown model {model_name!r}; valid models: {MODEL_NAMES}")
    body = {"full": ("heave", "roll", "pitch"), "half": ("heave", "pitch"), "quarter": ("heave",)}[model_name]
    names = [_BODY_ACC[b] for b in body]
    for kind in _PER_CORNER:
        names += [f"{kind}_{c}" if c else kind for c in _corner_names(model_name)]
    return tuple(names)


def sensor_channels(model_name: str, sensors: Any, name: str = "sensors") -> tuple[str, ...]:
    """The observed channels ``sensors`` of the model ``model_name`` as a tuple: ``None`` gives
    :data:`DEFAULT_SENSORS`, a string one channel; each must be ``"speed"`` [m/s] or one of
    :func:`available_channels`, at least one, none repeated (else ``ValueError`` naming ``name``, the channels
    and the valid ones). The one check of the environments' ``sensors`` and the simulation's ``channels``."""
    valid = ("speed", *available_channels(model_name))
    chosen = DEFAULT_SENSORS[model_name] if sensors is None else sensors
    chosen = (chosen,) if isinstance(chosen, str) else tuple(chosen)
    bad = [c for c in chosen if c not in valid]
    if bad:
        raise ValueError(
            f"unknown sensor channel(s) {bad} for the {model_name} car; valid channels: {list(valid)}"
        )
    if not chosen:
        raise ValueError(f"{name} must name at least one channel; valid channels: {list(valid)}")
    if len(set(chosen)) != len(chosen):
        raise ValueError(f"{name} must not repeat a channel, got {list(chosen)}")
    return chosen


def channel_unit(channel: str) -> str:
    """SI unit of a channel name, e.g. ``"m/s^2"``."""
    base = channel if channel in _UNITS else channel.rsplit("_", 1)[0]
    if base == "speed" or channel == "speed":
        return "m/s"
    return _UNITS[base]


@dataclass(frozen=True, eq=False)
class StateSpace:
    """Continuous-time LTI model (see module docstring). ``channels`` label the rows of ``C``."""

    A: np.ndarray
    Bq: np.ndarray
    Bqd: np.ndarray
    Bf: np.ndarray
    C: np.ndarray
    Dq: np.ndarray
    Dqd: np.ndarray
    Df: np.ndarray
    channels: tuple[str, ...]
    model: SecondOrderModel

    @property
    def n_states(self) -> int:
        return self.A.shape[0]

    def derivative(
        self, x: np.ndarray, q: np.ndarray, qd: np.ndarray, f: np.ndarray | None = None
    ) -> np.ndarray:
        """x' for one state (used by reference integrators such as ``scipy.integrate.solve_ivp``)."""
        dx = self.A @ x + self.Bq @ q + self.Bqd @ qd
        return dx if f is None else dx + self.Bf @ f


def state_space(model: SecondOrderModel, channels: Sequence[str] = ()) -> StateSpace:
    """State-space model of ``model`` with outputs ``channels`` (names from :func:`available_channels`)."""
    channels = tuple(channels)
    valid = available_channels(model.name)
    bad = [c for c in channels if c not in valid]
    if bad:
        raise ValueError(f"unknown channel(s) {bad} for the {model.name} car; valid channels: {list(valid)}")
    n, nc = model.n_dof, model.n_corners
    Minv = np.diag(1.0 / model.M.diagonal())  # M is diagonal for every model here
    Z = np.zeros((n, n))
    A = np.block([[Z, np.eye(n)], [-Minv @ model.K, -Minv @ model.C]])
    Bq = np.vstack([np.zeros((n, nc)), Minv @ model.Kt])
    Bqd = np.vstack([np.zeros((n, nc)), Minv @ model.Ct])
    Bf = np.vstack([np.zeros((n, nc)), Minv @ model.D.T])

    # Each channel is a linear map of [z, z', z'', q, q'] (accelerations from the equation of motion).
    rows_x, rows_q, rows_qd, rows_f = [], [], [], []
    acc_x, acc_q, acc_qd, acc_f = A[n:], Bq[n:], Bqd[n:], Bf[n:]
    zeros_q = np.zeros(nc)
    corners = _corner_names(model.name)
    body_index = {b: nc + i for i, b in enumerate(model.body_names)}
    for ch in channels:
        if ch in ("heave_acc", "roll_acc", "pitch_acc"):
            i = body_index[ch.removesuffix("_acc")]
            rows = (acc_x[i], acc_q[i], acc_qd[i], acc_f[i])
        else:
            kind, corner = (ch, "") if ch in _PER_CORNER else (ch.rsplit("_", 1)[0], ch.rsplit("_", 1)[1])
            c = corners.index(corner)
            sel = np.zeros(n)
            sel[c] = 1.0  # wheel c
            body = np.zeros(n)
            body[nc:] = model.T[c]  # body corner c
            e_c = np.eye(nc)[c]
            zx = np.zeros(n)
            if kind == "body_acc":
                rows = (body @ acc_x, body @ acc_q, body @ acc_qd, body @ acc_f)
            elif kind == "wheel_acc":
                rows = (acc_x[c], acc_q[c], acc_qd[c], acc_f[c])
            elif kind == "body_vel":
                rows = (np.concatenate([zx, body]), zeros_q, zeros_q, zeros_q)
            elif kind == "wheel_vel":
                rows = (np.concatenate([zx, sel]), zeros_q, zeros_q, zeros_q)
            elif kind == "susp_defl":
                rows = (np.concatenate([model.D[c], zx]), zeros_q, zeros_q, zeros_q)
            elif kind == "susp_vel":
                rows = (np.concatenate([zx, model.D[c]]), zeros_q, zeros_q, zeros_q)
            elif kind == "tire_defl":  # wheel minus road (negative = tire compressed beyond static)
                rows = (np.concatenate([sel, zx]), -e_c, zeros_q, zeros_q)
            else:  # tire_force: dynamic tire load, k_t (q - z_w) + c_t (q' - z_w') [N]
                kt, ct = model.k_tire[c], model.c_tire[c]
                rows = (np.concatenate([-kt * sel, -ct * sel]), kt * e_c, ct * e_c, zeros_q)
        for acc, r in zip((rows_x, rows_q, rows_qd, rows_f), rows, strict=True):
            acc.append(r)

    def stack(rows: list[np.ndarray], width: int) -> np.ndarray:
        return np.array(rows).reshape(len(channels), width)

    return StateSpace(
        A=A,
        Bq=Bq,
        Bqd=Bqd,
        Bf=Bf,
        C=stack(rows_x, 2 * n),
        Dq=stack(rows_q, nc),
        Dqd=stack(rows_qd, nc),
        Df=stack(rows_f, nc),
        channels=channels,
        model=model,
    )


@dataclass(frozen=True, eq=False)
class DiscreteStateSpace:
    """Exact sampled model for a road linear between samples and forces held over each step (ZOH)::

        x[k+1] = Ad x[k] + B0 q[k] + B1 q[k+1] + Bfd f[k]
        y[k]   = C x[k] + Dq q[k] + Dqd q'[k] + Df f[k]

    The road velocity over a step is the slope ``(q[k+1] − q[k]) / dt``, so ``q'`` needs no separate input.
    """

    Ad: np.ndarray
    B0: np.ndarray
    B1: np.ndarray
    Bfd: np.ndarray
    dt: float
    continuous: StateSpace

    def step(self, x: np.ndarray, q0: np.ndarray, q1: np.ndarray, f: np.ndarray | None = None) -> np.ndarray:
        """Advance states ``x`` (..., n_x) one step; ``q0``/``q1`` (..., n_c) road now / next; ``f`` (..., n_c)."""
        x1 = x @ self.Ad.T + q0 @ self.B0.T + q1 @ self.B1.T
        return x1 if f is None else x1 + f @ self.Bfd.T

    def output(self, x: np.ndarray, q: np.ndarray, qd: np.ndarray, f: np.ndarray | None = None) -> np.ndarray:
        """Channels (..., n_y) for states ``x`` with road ``q``, road velocity ``qd`` and forces ``f``."""
        ss = self.continuous
        y = x @ ss.C.T + q @ ss.Dq.T + qd @ ss.Dqd.T
        return y if f is None else y + f @ ss.Df.T


def with_actuator_lag(ss: StateSpace, tau_s: float) -> StateSpace:
    """``ss`` with a first-order lag ``τ ḟ = u − f`` [s] between the commanded corner forces ``u`` and the forces
    ``f`` acting on the car: the state becomes ``[z; ż; f]`` (n_x + n_c) and the force input is ``u``.

    ``A' = [[A, Bf], [0, −I/τ]]``, ``B'_f = [0; I/τ]``, ``C' = [C, Df]``, ``D'_f = 0`` (the outputs see the acting
    force, not the command); road inputs unchanged. :func:`discretize` then holds ``u`` over a step (ZOH) and
    integrates the lag exactly. ``tau_s`` > 0.
    """
    tau = positive("tau_s", tau_s, "s")
    nx, nc = ss.A.shape[0], ss.Bf.shape[1]
    A = np.block([[ss.A, ss.Bf], [np.zeros((nc, nx)), -np.eye(nc) / tau]])
    pad = np.zeros((nc, nc))
    return StateSpace(
        A=A,
        Bq=np.vstack([ss.Bq, pad]),
        Bqd=np.vstack([ss.Bqd, pad]),
        Bf=np.vstack([np.zeros((nx, nc)), np.eye(nc) / tau]),
        C=np.hstack([ss.C, ss.Df]),
        Dq=ss.Dq,
        Dqd=ss.Dqd,
        Df=np.zeros_like(ss.Df),
        channels=ss.channels,
        model=ss.model,
    )


def discretize(ss: StateSpace, dt: float) -> DiscreteStateSpace:
    """Exact discretisation with ``scipy.linalg.expm`` of the block matrix [[A, I, 0], [0, 0, I], [0, 0, 0]]·dt.

    Its top row gives Φ = e^{A dt}, Γ0 = ∫₀^dt e^{As} ds and Γ1 = ∫₀^dt e^{As}(dt − s) ds, from which a road linear
    over the step (first-order hold) and a constant force (zero-order hold) enter exactly. ``dt`` [s] > 0.
    """
    dt = positive("dt", dt, "s")
    nx = ss.n_states
    big = np.zeros((3 * nx, 3 * nx))
    big[:nx, :nx] = ss.A
    big[:nx, nx : 2 * nx] = np.eye(nx)
    big[nx : 2 * nx, 2 * nx :] = np.eye(nx)
    E = scipy.linalg.expm(big * dt)
    Phi, G0, G1 = E[:nx, :nx], E[:nx, nx : 2 * nx], E[:nx, 2 * nx :]
    # x(dt) = Φx + Γ0(Bq q0 + Bqd s + Bf f) + Γ1 Bq s with slope s = (q1 − q0)/dt
    slope = G0 @ ss.Bqd + G1 @ ss.Bq
    return DiscreteStateSpace(
        Ad=Phi,
        B0=G0 @ ss.Bq - slope / dt,
        B1=slope / dt,
        Bfd=G0 @ ss.Bf,
        dt=float(dt),
        continuous=ss,
    )
