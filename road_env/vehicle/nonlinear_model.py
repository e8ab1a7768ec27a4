"""The nonlinear car as the linear model plus residual forces: what the nonlinear features add to it.

A :class:`NonlinearModel` keeps the linear :class:`~road_env.vehicle.SecondOrderModel` (with any anti-roll bars
in its stiffness matrix, as they are linear) and describes, per corner, the forces the linear model lacks:

* the **suspension residual** ``f_c(d, v)`` between wheel and body (positive pushing the body up, like the
  corner forces of :mod:`road_env.vehicle.models`), a function of the corner's extension ``d = D z`` [m] and
  extension rate ``v = D ż`` [m/s]: ``c·v − F_damper(v)`` (the damper table minus the linear damper) plus the
  spring's progression plus the end stops;
* the **tire residual** ``f_w(T)`` on the wheel, a function of the linear tire force ``T = F_static −
  k_t (z_w − q) − c_t (ż_w − q̇)`` (the static tire load plus the linear dynamic force): ``max(0, −T)``, which
  makes the tire force ``max(0, T)`` — it cannot pull.

With every feature off both residuals are identically zero and the model is the linear car. Coordinates are
those of the linear model, deviations from static equilibrium: gravity, the spring preloads and the static tire
loads cancel there, and enter only through ``F_static`` in the tire's contact condition.

:class:`ResidualForces` evaluates both on batches laid out corner-major, ``(n_c, N)`` (the time loop's layout),
with their derivatives for the implicit solve; :meth:`NonlinearModel.static_state` finds the static equilibrium
on a given road.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from road_env.validation import InputTypeError
from road_env.vehicle.models import G, SecondOrderModel, build_model
from road_env.vehicle.nonlinear_params import (
    DamperCurve,
    EndStop,
    NonlinearFullCarParams,
    NonlinearHalfCarParams,
    NonlinearQuarterCarParams,
)
from road_env.vehicle.params import FullCarParams, HalfCarParams, QuarterCarParams
from road_env.vehicle.piecewise import PiecewiseLinear, PiecewiseLinearBank, RowConstants

__all__ = [
    "NONLINEAR",
    "NonlinearModel",
    "NonlinearParams",
    "ResidualForces",
    "as_nonlinear",
    "build_nonlinear_model",
]

NonlinearParams = NonlinearFullCarParams | NonlinearHalfCarParams | NonlinearQuarterCarParams


@dataclass(frozen=True, eq=False)
class NonlinearModel:
    """Linear core plus per-corner nonlinear characteristics (wheel-referred, SI units).

    Attributes
    ----------
    linear: the linear model (anti-roll bars included); the nonlinear car with every feature off.
    params: the parameter set it was built from.
    damper: per corner, the damper force ``F(v)`` [N] opposing the extension rate ``v`` [m/s] (positive for
        v > 0), or None for the linear damper ``c_susp·v``.
    stops: per corner, the end-stop force [N] on the body (positive up) as a function of the extension ``d``
        [m]: the jounce bumper beyond ``jounce_travel`` of compression, the rebound stop beyond
        ``rebound_travel`` of extension; None without stops.
    spring_k_alpha: (n_c,) ``k·α`` [N/m²] of the progressive spring, whose rate is ``k (1 + α c)`` at
        compression ``c`` within ``[−rebound_travel, jounce_travel]`` (0: linear spring).
    jounce_travel, rebound_travel: free travel [m] from the static position to the stops.
    lift_off: whether the tire force is unilateral.
    spring_preload: (n_c,) static spring force [N] (the sprung weight share of the corner).
    """

    linear: SecondOrderModel
    params: NonlinearParams
    damper: tuple[PiecewiseLinear | None, ...]
    stops: tuple[PiecewiseLinear | None, ...]
    spring_k_alpha: np.ndarray
    jounce_travel: float
    rebound_travel: float
    lift_off: bool
    spring_preload: np.ndarray

    @property
    def name(self) -> str:
        return self.linear.name

    @property
    def n_corners(self) -> int:
        return self.linear.n_corners

    @property
    def static_load(self) -> np.ndarray:
        """(n_c,) static tire load [N]: the corner's share of the total weight."""
        return self.linear.static_load

    @property
    def has_damper(self) -> bool:
        return any(d is not None for d in self.damper)

    @property
    def has_stops(self) -> bool:
        return any(s is not None for s in self.stops)

    @property
    def has_spring(self) -> bool:
        return bool(np.any(self.spring_k_alpha != 0))

    @property
    def is_linear(self) -> bool:
        """True when every feature is off (the model is then exactly :attr:`linear`)."""
        return not (self.has_damper or self.has_stops or self.has_spring or self.lift_off)

    def damper_table(self, corner: int) -> PiecewiseLinear:
        """Corner ``corner``'s damper force–velocity function (a 2-point line for the linear damper)."""
        d = self.damper[corner]
        c = float(self.linear.c_susp[corner])
        return d if d is not None else PiecewiseLinear(np.array([-1.0, 1.0]), np.array([-c, c]))

    def static_state(self, q0: np.ndarray, iterations: int = 30) -> np.ndarray:
        """Static equilibrium on the road ``q0`` (n_c, N): states (n_x, N), zero velocities.

        Newton's method on ``K z − Kt q0 − Dᵀ f_c(D z, 0) − E f_w(T) = 0`` (E the wheel rows) from the linear
        equilibrium, with the residuals' slopes in the Jacobian; on a flat road (or with every feature off) the
        linear equilibrium is returned as it is.
        """
        lin = self.linear
        q0 = np.asarray(q0, float)
        z = np.linalg.solve(lin.K, lin.Kt @ q0)
        forces = ResidualForces(self)
        nc = self.n_corners
        for _ in range(iterations):
            d = lin.D @ z
            fc, dfc, _ = forces.suspension(d, np.zeros_like(d))
            t = self.static_load[:, None] - lin.k_tire[:, None] * (z[:nc] - q0)
            fw, dfw = forces.tire(t)
            r = lin.K @ z - lin.Kt @ q0 - lin.D.T @ fc
            r[:nc] -= fw
            if not np.any(np.abs(r) > 1e-12 * np.abs(lin.Kt @ q0).max(initial=1.0)):
                break
            # J = K − Dᵀ diag(∂f_c/∂d) D − E diag(∂f_w/∂z_w) Eᵀ, with ∂f_w/∂z_w = −k_t ∂f_w/∂T
            J = np.broadcast_to(lin.K, (z.shape[1], *lin.K.shape)).copy()
            J -= np.einsum("ci,cn,cj->nij", lin.D, dfc, lin.D)
            J[:, range(nc), range(nc)] += (lin.k_tire[:, None] * dfw).T
            z = z - np.linalg.solve(J, r.T[..., None])[..., 0].T
        return np.concatenate([z, np.zeros_like(z)])


class ResidualForces:
    """Batched residual forces of a :class:`NonlinearModel` (layout ``(n_c, N)``) and their derivatives.

    Each part returns ``(force, slope)`` arrays; :meth:`suspension` sums the parts of the corner force.
    """

    def __init__(self, model: NonlinearModel) -> None:
        self.model = model
        nc = model.n_corners
        self.c = model.linear.c_susp[:, None]
        tables = [model.damper_table(i) for i in range(nc)]
        self._table = PiecewiseLinearBank(tables)  # F(v), for commanded (scaled) dampers
        lines = [
            PiecewiseLinear(t.x, float(c) * t.x - t.y)
            for t, c in zip(tables, model.linear.c_susp, strict=True)
        ]
        self._residual = PiecewiseLinearBank(lines) if model.has_damper else None  # c·v − F(v)
        stops = [s if s is not None else _ZERO for s in model.stops]
        self._stops = PiecewiseLinearBank(stops) if model.has_stops else None
        # the damper (rows < n_c, on v) and the stops (rows >= n_c, on d) in one bank, for the time loop
        self.vd_residual = PiecewiseLinearBank([*lines, *stops])  # c·v − F(v), then the stops
        self.vd_table = PiecewiseLinearBank([*tables, *stops])  # F(v) (for commanded dampers), then the stops
        self.c_rows = RowConstants(model.linear.c_susp)
        self.k_alpha = model.spring_k_alpha[:, None]
        self.half_k_alpha = 0.5 * self.k_alpha
        self.c_lo, self.c_hi = -model.rebound_travel, model.jounce_travel
        self.lift_off = model.lift_off
        self.has_damper, self.has_stops, self.has_spring = model.has_damper, model.has_stops, model.has_spring

    def damper(self, v: np.ndarray, kappa: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Damper residual ``c·v − κ·F(v)`` and its slope in ``v``; ``kappa`` (n_c, N) scales the table (a
        semi-active command, :mod:`road_env.envs.plant`), None = 1. Zero for a linear damper and no command."""
        if kappa is None:
            if self._residual is None:
                return np.zeros_like(v), np.zeros_like(v)
            return self._residual(v)
        F, dF = self._table(v)
        c = self.c_rows(v.shape[-1]) if v.ndim == 2 else self.c
        return c * v - kappa * F, c - kappa * dF

    def spring(self, d: np.ndarray, free: bool = False) -> tuple[np.ndarray, np.ndarray]:
        """Progressive-spring residual and its slope in the extension ``d``. Within the free travel
        (``free=True`` where the caller knows it) it is ``k α d² / 2``; beyond, the rate stays at its end
        value: ``k α c_cl (c − c_cl / 2)`` with ``c = −d`` and ``c_cl`` clipped to the free travel."""
        if free:
            return self.half_k_alpha * d * d, self.k_alpha * d
        cc = np.clip(-d, self.c_lo, self.c_hi)
        return self.k_alpha * cc * (-d - 0.5 * cc), -self.k_alpha * cc

    def stops(self, d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """End-stop force on the body and its slope in the extension ``d``."""
        if self._stops is None:
            return np.zeros_like(d), np.zeros_like(d)
        return self._stops(d)

    def suspension(
        self, d: np.ndarray, v: np.ndarray, kappa: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Whole residual corner force and its slopes ``(f_c, ∂f_c/∂d, ∂f_c/∂v)`` at extension ``d`` and rate
        ``v`` (damper, spring and stops)."""
        f, f_v = self.damper(v, kappa)
        s, s_d = self.stops(d)
        if self.has_spring:
            p, p_d = self.spring(d)
            s, s_d = s + p, s_d + p_d
        return f + s, s_d, f_v

    def tire(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Tire residual ``max(0, −T)`` and its derivative in ``T`` (zeros without lift-off)."""
        if not self.lift_off:
            return np.zeros_like(t), np.zeros_like(t)
        return np.maximum(-t, 0.0), -(t < 0.0).astype(float)


_ZERO = PiecewiseLinear(np.array([-1.0, 1.0]), np.array([0.0, 0.0]))


def _stop_function(jounce: EndStop | None, rebound: EndStop | None, j: float, r: float) -> PiecewiseLinear:
    """End-stop force on the body (up positive) against the extension d: + bumper below −j, − stop above r."""
    xs, ys = [np.array([0.0])], [np.array([0.0])]
    if jounce is not None:
        xs.insert(0, -j - np.asarray(jounce.penetration)[::-1])
        ys.insert(0, np.asarray(jounce.force)[::-1])
    if rebound is not None:
        xs.append(r + np.asarray(rebound.penetration))
        ys.append(-np.asarray(rebound.force))
    return PiecewiseLinear(np.concatenate(xs), np.concatenate(ys))


def _damper_function(curve: DamperCurve | None, c_wheel: float, ratio: float) -> PiecewiseLinear | None:
    """The damper table at the wheel: ``ratio·s·F(ratio·v)`` with ``s`` matching ``ratio²·s·c_eq = c_wheel``."""
    if curve is None:
        return None
    scale = c_wheel / (ratio**2 * curve.equivalent_rate())
    return PiecewiseLinear(*curve.points()).scaled(1.0 / ratio, ratio * scale)


def build_nonlinear_model(
    name: str, params: NonlinearParams | FullCarParams | HalfCarParams | QuarterCarParams | None = None
) -> NonlinearModel:
    """Nonlinear model ``name`` in {"full", "half", "quarter"} from its parameter set (default: every feature
    on, the paper's car). The half and quarter car also accept a :class:`NonlinearFullCarParams`, reduced with
    its ``half_car()`` / ``quarter_car()``; a linear parameter set gives the model with every feature off."""
    kinds = {
        "full": NonlinearFullCarParams,
        "half": NonlinearHalfCarParams,
        "quarter": NonlinearQuarterCarParams,
    }
    if name not in kinds:
        raise ValueError(f"unknown model {name!r}; valid models: {tuple(kinds)}")
    if params is None:
        params = kinds[name]()
    elif isinstance(params, NonlinearFullCarParams) and name != "full":
        params = params.half_car() if name == "half" else params.quarter_car()
    elif isinstance(params, FullCarParams) and name != "full":
        params = kinds[name].all_off(params.half_car() if name == "half" else params.quarter_car())
    elif isinstance(params, (FullCarParams, HalfCarParams, QuarterCarParams)):
        build_model(name, params)  # raises TypeError for a set of another model
        params = kinds[name].all_off(params)  # type: ignore[arg-type]
    if not isinstance(params, kinds[name]):
        raise InputTypeError(f"model {name!r} needs {kinds[name].__name__}, got {type(params).__name__}")
    lin = build_model(name, params.linear)
    nc = lin.n_corners
    if name == "full":
        ratios = [params.motion_ratio_front] * 2 + [params.motion_ratio_rear] * 2
        curves = [params.damper_front] * 2 + [params.damper_rear] * 2
        lin = _with_anti_roll(lin, params.anti_roll_front, params.anti_roll_rear)
    elif name == "half":
        ratios = [params.motion_ratio_front, params.motion_ratio_rear]
        curves = [params.damper_front, params.damper_rear]
    else:
        ratios, curves = [params.motion_ratio], [params.damper]
    damper = tuple(_damper_function(curves[i], float(lin.c_susp[i]), ratios[i]) for i in range(nc))
    has_stops = params.jounce_bumper is not None or params.rebound_stop is not None
    stop = (
        _stop_function(params.jounce_bumper, params.rebound_stop, params.jounce_travel, params.rebound_travel)
        if has_stops
        else None
    )
    j, e, rise = params.jounce_travel, params.rebound_travel, params.spring_rate_rise
    alpha = rise / (j + (1.0 + rise) * e)  # (1 + α j) / (1 − α e) = 1 + rise
    wheel_load = lin.static_load - lin.M.diagonal()[:nc] * G
    return NonlinearModel(
        linear=lin,
        params=params,
        damper=damper,
        stops=(stop,) * nc,
        spring_k_alpha=lin.k_susp * alpha,
        jounce_travel=j,
        rebound_travel=e,
        lift_off=bool(params.tire_lift_off),
        spring_preload=wheel_load,
    )


def _with_anti_roll(model: SecondOrderModel, k_front: float, k_rear: float) -> SecondOrderModel:
    """The full car with anti-roll bars: ``K + Dᵀ K_bar D`` with ``K_bar = k [[1, −1], [−1, 1]]`` per axle."""
    if k_front == 0 and k_rear == 0:
        return model
    K_bar = np.zeros((4, 4))
    for k, (i, j) in ((k_front, (0, 1)), (k_rear, (2, 3))):
        K_bar[np.ix_([i, j], [i, j])] = k * np.array([[1.0, -1.0], [-1.0, 1.0]])
    return dataclasses.replace(model, K=model.K + model.D.T @ K_bar @ model.D)


#: The ``vehicle`` string that selects the default nonlinear car of a model.
NONLINEAR = "nonlinear"


def as_nonlinear(model: str, vehicle: object) -> NonlinearModel | None:
    """The nonlinear model a ``vehicle`` argument asks for: ``"nonlinear"`` (every feature on, the paper's car)
    or a nonlinear parameter set; None for a linear parameter set or None (the linear car)."""
    if isinstance(vehicle, str):
        if vehicle != NONLINEAR:
            raise ValueError(f"vehicle must be a parameter set, None or {NONLINEAR!r}, got {vehicle!r}")
        return build_nonlinear_model(model)
    if isinstance(vehicle, (NonlinearFullCarParams, NonlinearHalfCarParams, NonlinearQuarterCarParams)):
        return build_nonlinear_model(model, vehicle)
    return None
