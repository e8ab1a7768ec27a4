"""Second-order vehicle models ``M z'' + C z' + K z = Kt q + Ct q' + Dᵀ f`` built from parameter sets.

Every model is assembled the same way (``docs/physics.md``): suspension deflection is ``D z`` with ``D = [-I, T]``, where
``T`` maps the body coordinates to the vertical displacement of each body corner, so
``K = Dᵀ diag(k_s) D + diag(k_t, 0)`` and ``C = Dᵀ diag(c_s) D + diag(c_t, 0)``. For the full car this reproduces
every entry of the paper's eq. (5) matrices. Coordinates are measured from static equilibrium (gravity cancels).

Corner forces ``f`` (one per corner, positive pushing the body up and the wheel down) enter as ``Dᵀ f``: this is
how semi-active dampers and active actuators act on the fixed passive LTI core.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from road_env.validation import InputTypeError
from road_env.vehicle.params import (
    FULL_CORNERS,
    HALF_CORNERS,
    FullCarParams,
    HalfCarParams,
    QuarterCarParams,
)

G = 9.80665  # standard gravity [m/s^2]
MODEL_NAMES = ("full", "half", "quarter")


@dataclass(frozen=True, eq=False)
class SecondOrderModel:
    """Linear vehicle model in generalized coordinates (wheels first, then body coordinates).

    Attributes
    ----------
    name: ``"full"``, ``"half"`` or ``"quarter"``.
    M, C, K: (n, n) mass [kg, kg m²], damping [N s/m] and stiffness [N/m] matrices.
    Kt, Ct: (n, n_c) road displacement / road velocity → generalized force maps.
    D: (n_c, n) suspension deflection map (body corner minus wheel displacement).
    T: (n_c, n_body) body coordinates → body corner vertical displacement.
    dof_names, corner_names: coordinate and corner (= road input) labels.
    k_susp, c_susp, k_tire, c_tire: (n_c,) per-corner values.
    static_load: (n_c,) static tire load [N] (sprung share + unsprung mass, times g).
    wheelbase, track: [m]; 0 where the model has no such dimension.
    """

    name: str
    M: np.ndarray
    C: np.ndarray
    K: np.ndarray
    Kt: np.ndarray
    Ct: np.ndarray
    D: np.ndarray
    T: np.ndarray
    dof_names: tuple[str, ...]
    corner_names: tuple[str, ...]
    body_names: tuple[str, ...]
    k_susp: np.ndarray
    c_susp: np.ndarray
    k_tire: np.ndarray
    c_tire: np.ndarray
    static_load: np.ndarray
    wheelbase: float
    track: float

    @property
    def n_dof(self) -> int:
        return self.M.shape[0]

    @property
    def n_corners(self) -> int:
        return self.D.shape[0]

    @property
    def n_states(self) -> int:
        """Length of the state vector ``x = [z; ż]`` (displacements, then velocities)."""
        return 2 * self.n_dof

    def split_state(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Displacements ``z`` and velocities ``ż`` of states ``x`` (..., 2·n_dof), both (..., n_dof), as views.

        Each is ordered as :attr:`dof_names`: the wheels (one per corner, :attr:`corner_names`), then the body
        coordinates (:attr:`body_names`)."""
        x = np.asarray(x)
        if x.shape[-1] != self.n_states:
            raise ValueError(f"a {self.name} car state has {self.n_states} entries, got shape {x.shape}")
        return x[..., : self.n_dof], x[..., self.n_dof :]

    @property
    def is_rear(self) -> np.ndarray:
        """(n_c,) True for corners on the rear axle (their road is the front road delayed by wheelbase/v)."""
        return np.array([c in ("LR", "RR", "R") for c in self.corner_names])

    @property
    def is_right(self) -> np.ndarray:
        """(n_c,) True for corners on the right track."""
        return np.array([c in ("RF", "RR") for c in self.corner_names])

    def with_damping(self, c_susp: np.ndarray) -> SecondOrderModel:
        """Same model with other suspension damping rates [N s/m] (one per corner)."""
        c = np.broadcast_to(np.asarray(c_susp, float), (self.n_corners,))
        return _assemble(
            self.name,
            self.M.diagonal()[: self.n_corners],
            self.M.diagonal()[self.n_corners :],
            self.T,
            self.k_susp,
            c,
            self.k_tire,
            self.c_tire,
            self.static_load,
            self.dof_names,
            self.corner_names,
            self.body_names,
            self.wheelbase,
            self.track,
        )


def _assemble(
    name: str,
    m_wheels: np.ndarray,
    m_body: np.ndarray,
    T: np.ndarray,
    k_s: np.ndarray,
    c_s: np.ndarray,
    k_t: np.ndarray,
    c_t: np.ndarray,
    static_load: np.ndarray,
    dof_names: tuple[str, ...],
    corner_names: tuple[str, ...],
    body_names: tuple[str, ...],
    wheelbase: float,
    track: float,
) -> SecondOrderModel:
    nc = len(corner_names)
    D = np.hstack([-np.eye(nc), T])
    n = D.shape[1]
    tire_k = np.zeros((n, n))
    tire_k[:nc, :nc] = np.diag(k_t)
    tire_c = np.zeros((n, n))
    tire_c[:nc, :nc] = np.diag(c_t)
    Kt = np.zeros((n, nc))
    Kt[:nc] = np.diag(k_t)
    Ct = np.zeros((n, nc))
    Ct[:nc] = np.diag(c_t)
    return SecondOrderModel(
        name=name,
        M=np.diag(np.concatenate([m_wheels, m_body])),
        C=D.T @ np.diag(c_s) @ D + tire_c,
        K=D.T @ np.diag(k_s) @ D + tire_k,
        Kt=Kt,
        Ct=Ct,
        D=D,
        T=T,
        dof_names=dof_names,
        corner_names=corner_names,
        body_names=body_names,
        k_susp=np.asarray(k_s, float),
        c_susp=np.asarray(c_s, float),
        k_tire=np.asarray(k_t, float),
        c_tire=np.asarray(c_t, float),
        static_load=np.asarray(static_load, float),
        wheelbase=float(wheelbase),
        track=float(track),
    )


def full_car(p: FullCarParams | None = None) -> SecondOrderModel:
    """The paper's 7-DOF model. Coordinates z1..z4 wheels LF RF LR RR [m], z5 heave [m], z6 roll φ, z7 pitch θ [rad].

    Body corners: LF ``z5 + (L/2)φ − aθ``, RF ``z5 − (L/2)φ − aθ``, LR ``z5 + (L/2)φ + bθ``, RR ``z5 − (L/2)φ + bθ``.
    """
    p = p or FullCarParams()
    h = p.track / 2
    T = np.array([[1.0, h, -p.a], [1.0, -h, -p.a], [1.0, h, p.b], [1.0, -h, p.b]])
    share = np.array([p.b, p.b, p.a, p.a]) / (2 * p.wheelbase)
    load = (p.m * share + np.asarray(p.m_unsprung)) * G
    return _assemble(
        "full",
        np.asarray(p.m_unsprung),
        np.array([p.m, p.Ix, p.Iy]),
        T,
        np.asarray(p.k_susp),
        np.asarray(p.c_susp),
        np.asarray(p.k_tire),
        np.asarray(p.c_tire),
        load,
        ("z_LF", "z_RF", "z_LR", "z_RR", "heave", "roll", "pitch"),
        FULL_CORNERS,
        ("heave", "roll", "pitch"),
        p.wheelbase,
        p.track,
    )


def half_car(p: HalfCarParams | None = None) -> SecondOrderModel:
    """Pitch-plane model: front wheel, rear wheel [m], body heave [m], pitch θ [rad] (front corner ``z − aθ``)."""
    p = p or HalfCarParams()
    T = np.array([[1.0, -p.a], [1.0, p.b]])
    load = (p.m * np.array([p.b, p.a]) / p.wheelbase + np.asarray(p.m_unsprung)) * G
    return _assemble(
        "half",
        np.asarray(p.m_unsprung),
        np.array([p.m, p.Iy]),
        T,
        np.asarray(p.k_susp),
        np.asarray(p.c_susp),
        np.asarray(p.k_tire),
        np.asarray(p.c_tire),
        load,
        ("z_F", "z_R", "heave", "pitch"),
        HALF_CORNERS,
        ("heave", "pitch"),
        p.wheelbase,
        0.0,
    )


def quarter_car(p: QuarterCarParams | None = None) -> SecondOrderModel:
    """Two-mass quarter car: wheel ``z_u`` [m] then body ``z_s`` [m] (exposed as ``heave``)."""
    p = p or QuarterCarParams()
    load = np.array([(p.m_s + p.m_u) * G])
    return _assemble(
        "quarter",
        np.array([p.m_u]),
        np.array([p.m_s]),
        np.ones((1, 1)),
        np.array([p.k_s]),
        np.array([p.c_s]),
        np.array([p.k_t]),
        np.array([p.c_t]),
        load,
        ("z_u", "heave"),
        ("",),
        ("heave",),
        0.0,
        0.0,
    )


def build_model(
    name: str, params: FullCarParams | HalfCarParams | QuarterCarParams | None = None
) -> SecondOrderModel:
    """Model ``name`` in {"full", "half", "quarter"}. ``params`` may be the model's own parameter set or, for the
    half and quarter car, a :class:`FullCarParams` from which the reduced parameters are derived (``docs/physics.md``)."""
    if name not in MODEL_NAMES:
        raise ValueError(f"unknown model {name!r}; valid models: {MODEL_NAMES}")
    if name == "full":
        if params is not None and not isinstance(params, FullCarParams):
            raise InputTypeError(f"model 'full' needs FullCarParams, got {type(params).__name__}")
        return full_car(params)
    if isinstance(params, FullCarParams):
        params = params.half_car() if name == "half" else params.quarter_car()
    if name == "half":
        if params is not None and not isinstance(params, HalfCarParams):
            raise InputTypeError(
                f"model 'half' needs HalfCarParams or FullCarParams, got {type(params).__name__}"
            )
        return half_car(params)
    if params is not None and not isinstance(params, QuarterCarParams):
        raise InputTypeError(
            f"model 'quarter' needs QuarterCarParams or FullCarParams, got {type(params).__name__}"
        )
    return quarter_car(params)
