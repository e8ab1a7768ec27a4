"""``road-env evaluate``: P2 (deployable, at lags 0, wheelbase/speed and 0.5 s) and P3 (offline) on held-out
seeds, for every estimator next to the bounds (``docs/protocols.md``).

Scoring (the choice made here, documented in the report): **P2** band scores apply the 2nd-order Butterworth
30 m high-pass *forward only* (causal) to both estimate and reference (``score_record(..., causal=True)``), so
a causal estimate stays causal; its non-causal bound uses the matching weight |B|² (``physical_limit(...,
passes=1)``). **P3** keeps the zero-phase (forward-backward) filtering and the |B|⁴ bound.

Methods (one row each):

``wiener``        the deployable estimator: one linear long-window model per sensor set and lag, trained on
                  simulated driving across classes A–E, 30–100 km/h, noise 0/5 % (the shipped defaults where one
                  exists for the lag, else trained here the same way).
``causal_bound``  the same estimator fitted on the exact condition (speed, noise) on long data — the empirical
                  best linear causal estimate at the lag (a linear estimator is scale-free, so the class does not
                  matter); it is also the ``R_causal_band`` column of every P2 row.
``kalman``        fixed-lag Kalman filter told the vehicle, speed, class and noise (``KalmanRoadEstimator``).
``narx``          the paper's NARX (input/feedback delays 1:2, 10 logsig), trained closed loop (Adam) on mixed
                  driving; ``bp`` the static MLP and ``arx`` the linear ARX baselines, trained the same way.
``bank``          linear filters blended by the running RMS of the accelerations (amplitude scheduling).
``neural``        the linear filter plus a causal TCN residual, trained on both cars (shipped lags only).
Nonlinear car (``car`` = nonlinear): the same rows; the reference is ``linear_retrained``, the linear filter
retrained on the nonlinear car at exactly the row's class, speed and noise (no analytic bound exists).
``R_band_std``: the spread (sample std) of the band R over the held-out records.
P3: ``wiener_offline`` (two-sided window, 2 s of future), ``kalman_rts`` (RTS smoother).
Mismatch rows: true vehicle with masses and stiffnesses ±20 % off nominal; the Kalman filter assumes nominal,
``wiener`` is the nominal-trained model and ``wiener_retrained`` is trained on data logged from the true vehicle.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from estimators.models.base import torch_single_thread
from estimators.models.kalman import KalmanRoadEstimator
from road_env.parallel import Engine
from road_env.validation import kmh_to_m_s
from road_env.vehicle import FullCarParams

from .bound import physical_limit
from .datasets import chunk_seed, simulate_records
from .deployable_models import Models as _Models
from .metrics import score_record

__all__ = ["COLUMNS", "evaluate", "mismatched_vehicle", "wheelbase_lag"]

COLUMNS = [
    "protocol",
    "method",
    "car",
    "sensors",
    "lag_s",
    "road_class",
    "speed_kmh",
    "noise",
    "R_band",
    "R_band_std",
    "R_full",
    "nrmse_band",
    "R_causal_band",
    "R_bound_band",
    "efficiency",
]
SENSOR_SETS = (("heave_acc", "pitch_acc"), ("heave_acc", "roll_acc", "pitch_acc"))
CARS = ("linear", "nonlinear")
BASELINES = ("narx", "bp", "arx")
DT = 0.01


def mismatched_vehicle(factor: float = 1.2) -> FullCarParams:
    """The paper's car with sprung mass, inertias and tyre/suspension stiffnesses scaled by ``factor``
    (masses up, stiffnesses down for factor > 1: the "true" car is ±20 % off what the Kalman filter assumes)."""
    p = FullCarParams()
    return dataclasses.replace(
        p,
        m=p.m * factor,
        Ix=p.Ix * factor,
        Iy=p.Iy * factor,
        k_susp=tuple(k / factor for k in p.k_susp),
        k_tire=tuple(k / factor for k in p.k_tire),
    )


def wheelbase_lag(speed_kmh: float) -> float:
    """Wheelbase / speed rounded to the 0.01 s sample [s]."""
    return round(FullCarParams().wheelbase / kmh_to_m_s(speed_kmh), 2)


def _records(sensors, cls, speed, noise, n, duration, seed, tag, vehicle: Any = None):
    rng = np.random.default_rng(chunk_seed(seed, "test", tag))
    rec = simulate_records(
        rng,
        n,
        sensors=sensors,
        road_classes=cls,
        speeds_kmh=speed,
        noise=noise,
        duration_s=duration,
        dt=DT,
        vehicle=vehicle,
    )
    return rec.u, rec.y


def _score(preds: Any, ys: np.ndarray, speed_kmh: float, causal: bool) -> dict[str, float]:
    """Mean scores over the records and the records' spread of the band R (sample std; seed spread)."""
    rows = [
        score_record(e, r, dt=DT, speed=kmh_to_m_s(speed_kmh), causal=causal)
        for e, r in zip(preds, ys, strict=True)
    ]
    rb = np.array([r["r_band"] for r in rows])
    return {
        "R_band": float(rb.mean()),
        "R_band_std": float(rb.std(ddof=1)) if len(rb) > 1 else math.nan,
        "R_full": float(np.mean([r["r_full"] for r in rows])),
        "nrmse_band": float(np.mean([r["nrmse_band"] for r in rows])),
    }


def _bounds(sensors, cls, speed, noise, vehicle=None) -> tuple[float, float]:
    kw = {"speed_kmh": speed, "road_class": cls, "noise": noise, "vehicle": vehicle, "n_freq": 2000}
    return physical_limit(sensors, passes=1, **kw).R_max, physical_limit(sensors, passes=2, **kw).R_max


@dataclass(frozen=True)
class Grid:
    """The conditions of one ``evaluate`` run (see :func:`grid`)."""

    sensor_sets: tuple[tuple[str, ...], ...]
    classes: tuple[str, ...]
    speeds: tuple[float, ...]
    noises: tuple[float, ...]
    n_records: int
    duration_s: float
    baselines: tuple[str, ...]
    mismatch_factors: tuple[float, ...]
    cars: tuple[str, ...] = CARS

    def conditions(self) -> list[tuple[tuple[str, ...], str, float, float, str]]:
        """(sensors, class, speed [km/h], noise, car) of every P2/P3 condition, in a fixed order."""
        return [
            (s, c, v, nz, car)
            for car in self.cars
            for s in self.sensor_sets
            for c in self.classes
            for v in self.speeds
            for nz in self.noises
        ]


def grid(
    quick: bool,
    classes: tuple[str, ...] | None = None,
    speeds: tuple[float, ...] | None = None,
    noises: tuple[float, ...] | None = None,
    cars: tuple[str, ...] | None = None,
    baselines: tuple[str, ...] | None = None,
    sensor_sets: tuple[tuple[str, ...], ...] | None = None,
) -> Grid:
    """The evaluation grid: ``quick`` (CI) is both sensor sets at class B, 60 km/h, 5 % noise, short records,
    small training sets; the full grid is classes A–E, 30 / 60 / 100 km/h, noise 0 and 5 %; both on the linear and
    the nonlinear car. ``classes``, ``speeds`` [km/h], ``noises`` and ``cars`` restrict it."""
    bad = sorted(set(cars or ()) - set(CARS))
    if bad:
        raise ValueError(f"unknown cars {bad}; choose from {list(CARS)}")
    bad = sorted(set(baselines or ()) - set(BASELINES))
    if bad:
        raise ValueError(f"unknown baselines {bad}; choose from {list(BASELINES)}")
    if quick:
        base = Grid(SENSOR_SETS, ("B",), (60.0,), (0.05,), 2, 30.0, ("narx",), (1.2,))
    else:
        base = Grid(
            SENSOR_SETS,
            ("A", "B", "C", "D", "E"),
            (30.0, 60.0, 100.0),
            (0.0, 0.05),
            3,
            60.0,
            ("narx", "bp", "arx"),
            (1.2, 1 / 1.2),
        )
    return dataclasses.replace(
        base,
        classes=classes or base.classes,
        speeds=speeds or base.speeds,
        noises=noises or base.noises,
        cars=cars or base.cars,
        baselines=base.baselines if baselines is None else tuple(baselines),
        sensor_sets=tuple(tuple(x) for x in sensor_sets) if sensor_sets else base.sensor_sets,
    )


def _row(protocol: str, method: str, base: dict[str, Any], lag: float, sc: dict[str, float], **extra: Any):
    return {"protocol": protocol, "method": method, **base, "lag_s": lag, **sc, **extra}


def _p2_rows(models: _Models, g: Grid, cond: tuple, u: np.ndarray, y: np.ndarray, b1: float) -> list[dict]:
    """P2 rows of one condition: every method at lags 0, wheelbase / speed and 0.5 s. The reference (column
    ``R_causal_band``, denominator of ``efficiency``) is the causal bound on the linear car and the linear filter
    retrained on exactly this condition on the nonlinear car (``linear_retrained``: no analytic bound there)."""
    sensors, cls, speed, noise, car = cond
    base = {"car": car, "sensors": ",".join(sensors), "road_class": cls, "speed_kmh": speed, "noise": noise}
    rows = []
    for lag in sorted({0.0, wheelbase_lag(speed), 0.5}):
        if car == "linear":
            ref_name, ref = "causal_bound", models.causal_bound(sensors, lag, speed, noise)
        else:
            ref_name, ref = "linear_retrained", models.retrained(sensors, lag, cls, speed, noise)
        cb = _score(ref.predict_batch(u), y, speed, True)
        ests: dict[str, Any] = {"wiener": models.wiener(sensors, lag).predict_batch(u), ref_name: None}
        for kind in ("bank", "neural"):
            est = models.learned(kind, sensors, lag)
            if est is not None:
                ests[kind] = est.predict_batch(u)
        k = KalmanRoadEstimator(sensors, speed_kmh=speed, road_class=cls, noise=noise, lag_s=lag).fit()
        ests["kalman"] = [k.predict(r) for r in u]
        run_baselines = (
            (cls in ("B", "C")) and (noise == 0.05) and (models.quick or lag in (0.0, 0.5) or speed == 60.0)
        )
        for kind in g.baselines if run_baselines else ():
            ests[kind] = models.neural(kind, sensors, lag).predict(list(u))
        for name, pred in ests.items():
            sc = cb if pred is None else _score(pred, y, speed, True)
            rows.append(
                _row(
                    "P2",
                    name,
                    base,
                    lag,
                    sc,
                    R_causal_band=cb["R_band"],
                    R_bound_band=b1,
                    efficiency=sc["R_band"] / cb["R_band"],
                )
            )
    return rows


def _p3_rows(models: _Models, cond: tuple, u: np.ndarray, y: np.ndarray, b2: float) -> list[dict]:
    """P3 (offline, zero-phase band) rows of one condition."""
    sensors, cls, speed, noise, car = cond
    base = {"car": car, "sensors": ",".join(sensors), "road_class": cls, "speed_kmh": speed, "noise": noise}
    ks = KalmanRoadEstimator(sensors, speed_kmh=speed, road_class=cls, noise=noise, smoother=True).fit()
    off = {
        "wiener_offline": models.offline(sensors).predict_batch(u),
        "kalman_rts": [ks.predict(r) for r in u],
    }
    rows = []
    for name, pred in off.items():
        sc = _score(pred, y, speed, False)
        rows.append(
            _row(
                "P3",
                name,
                base,
                math.inf,
                sc,
                R_causal_band=math.nan,
                R_bound_band=b2,
                efficiency=sc["R_band"] / b2,
            )
        )
    return rows


def condition_rows(models: _Models, g: Grid, cond: tuple, seed: int, tag: int) -> list[dict[str, Any]]:
    """P2 and P3 rows of one condition on its own held-out records (test stream ``tag`` of ``seed``); the
    nonlinear car has P2 rows only (no analytic bound, no offline rows)."""
    sensors, cls, speed, noise, car = cond
    vehicle = "nonlinear" if car == "nonlinear" else None
    u, y = _records(sensors, cls, speed, noise, g.n_records, g.duration_s, seed, tag, vehicle=vehicle)
    if car != "linear":
        return _p2_rows(models, g, cond, u, y, math.nan)
    b1, b2 = _bounds(sensors, cls, speed, noise)
    return _p2_rows(models, g, cond, u, y, b1) + _p3_rows(models, cond, u, y, b2)


def mismatch_rows(models: _Models, g: Grid, seed: int, tag0: int) -> list[dict[str, Any]]:
    """Vehicle-parameter mismatch (true car ±20 % off nominal), 60 km/h, class B, 5 % noise."""
    rows: list[dict[str, Any]] = []
    for _, unit in _mismatch_units(g, tag0):
        rows += _mismatch_unit_rows(models, g, seed, *unit)
    return rows


def _mismatch_units(g: Grid, tag0: int) -> list[tuple[str, tuple[int, float, tuple[str, ...]]]]:
    """(test stream tag, mismatch factor, sensors) of each mismatch block, in row order."""
    pairs = [(f, s) for f in g.mismatch_factors for s in g.sensor_sets]
    return [("mismatch", (tag0 + k, f, s)) for k, (f, s) in enumerate(pairs, start=1)]


def _mismatch_unit_rows(models: _Models, g: Grid, seed: int, tag: int, factor: float, sensors) -> list[dict]:
    """Mismatch rows of one (factor, sensors) block on its own held-out records."""
    rows = []
    base = {"car": "linear", "road_class": "B", "speed_kmh": 60.0, "noise": 0.05}
    veh = mismatched_vehicle(factor)
    vtag = f"x{factor:.3f}"
    u, y = _records(sensors, "B", 60.0, 0.05, g.n_records, g.duration_s, seed, tag, vehicle=veh)
    b1, _ = _bounds(sensors, "B", 60.0, 0.05, vehicle=veh)
    for lag in (0.0, 0.5):
        ests = {
            "kalman_nominal": [
                KalmanRoadEstimator(sensors, noise=0.05, lag_s=lag).fit().predict(r) for r in u
            ],
            "kalman_true_model": [
                KalmanRoadEstimator(sensors, vehicle=veh, noise=0.05, lag_s=lag).fit().predict(r) for r in u
            ],
            "wiener": models.wiener(sensors, lag).predict_batch(u),
            "wiener_retrained": models.wiener(sensors, lag, vehicle=veh, tag=vtag).predict_batch(u),
        }
        for name, pred in ests.items():
            rows.append(
                _row(
                    f"P2-mismatch{vtag}",
                    name,
                    {"sensors": ",".join(sensors), **base},
                    lag,
                    _score(pred, y, 60.0, True),
                    R_causal_band=math.nan,
                    R_bound_band=b1,
                    efficiency=math.nan,
                )
            )
    return rows


def _task_rows(models: _Models, g: Grid, seed: int, kind: str, args: tuple) -> list[dict[str, Any]]:
    """The rows of one independent piece of :func:`evaluate` (a condition or a mismatch block)."""
    with torch_single_thread():
        if kind == "condition":
            cond, tag = args
            return condition_rows(models, g, cond, seed, tag)
        return _mismatch_unit_rows(models, g, seed, *args)


def _submit_order(tasks: list[tuple[str, tuple]], g: Grid) -> list[int]:
    """Ray pick-up order: the sensor sets side by side (their models differ, so two workers do not wait for
    the same model), conditions before mismatch blocks; the rows keep the task order."""

    def sensors(k: int) -> tuple[str, ...]:
        kind, args = tasks[k]
        return args[0][0] if kind == "condition" else args[2]

    def key(k: int) -> tuple[bool, int, int]:
        rank = sum(1 for j in range(k) if tasks[j][0] == tasks[k][0] and sensors(j) == sensors(k))
        return (tasks[k][0] != "condition", rank, g.sensor_sets.index(sensors(k)))

    return sorted(range(len(tasks)), key=key)


def evaluate(
    quick: bool = False,
    seed: int = 0,
    progress: bool = True,
    *,
    classes: tuple[str, ...] | None = None,
    speeds: tuple[float, ...] | None = None,
    noises: tuple[float, ...] | None = None,
    cars: tuple[str, ...] | None = None,
    baselines: tuple[str, ...] | None = None,
    sensor_sets: tuple[tuple[str, ...], ...] | None = None,
    engine: Engine | None = None,
) -> list[dict[str, Any]]:
    """All P2/P3 rows (see the module docstring) over :func:`grid` ``(quick, classes, speeds, noises, cars,
    baselines, sensor_sets)``; the mismatch rows (linear car) when ``cars`` includes the linear car.

    ``engine`` (:class:`road_env.parallel.Engine`, default serial) runs the conditions and mismatch blocks on
    Ray workers; each model is trained once, by the first worker that needs it (the same seeded training as
    the serial run), and shared, so the rows are the serial rows bit for bit, in the same order.
    """
    g = grid(quick, classes, speeds, noises, cars, baselines, sensor_sets)
    engine = engine or Engine()
    conds = g.conditions()
    tasks = [("condition", (cond, tag)) for tag, cond in enumerate(conds, start=1)]
    if "linear" in g.cars:
        tasks += _mismatch_units(g, len(conds))
    with engine:
        models = _Models(quick, seed, progress, engine.shared_cache())
        parts = engine.map(
            functools.partial(_task_rows, models, g, seed),
            tasks,
            star=True,
            desc="evaluate",
            progress=progress,
            submit_order=None if engine.serial else _submit_order(tasks, g),
        )
    return [row for part in parts for row in part]
