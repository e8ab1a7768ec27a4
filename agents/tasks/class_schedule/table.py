"""The "where class matters" table: skyhook with one gain, with the gain of the estimated class, and with the gain
of the true class, on the linear and the nonlinear car (:mod:`agents.tasks.class_schedule.schedule`).

Protocol: class B–E at 60 km/h. Gains are tuned on training seeds :data:`TRAIN_SEEDS` (12 s episodes): per
class the comfort-optimal ``c_sky`` of :data:`~agents.tasks.class_schedule.schedule.GAIN_GRID` (lowest Wk-weighted RMS heave),
and the one fixed gain with the lowest mean over the classes of Wk heave relative to passive. Rows score held-out
seeds :data:`EVAL_SEEDS` (30 s, the first second dropped); the estimated schedule reads the shipped lag-0
heave+roll+pitch estimator on force-compensated sensors (:class:`~agents.tasks.class_schedule.schedule.DamperCompensation`), the
wheel-motion schedule :class:`~agents.tasks.class_schedule.schedule.WheelRoughness`.
``class_accuracy`` is the fraction of the scheduled samples whose estimated class is the episode's.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np

from ...observation import SENSORS
from ...rollout import PassiveActor, active_metrics, mean_metrics
from ..semi_active.env import ENV_ID, task_env_kwargs
from .schedule import GAIN_GRID, SCHEDULE_CLASSES, DamperCompensation, ScheduledSkyhook

__all__ = [
    "CARS",
    "EVAL_SEEDS",
    "TRAIN_SEEDS",
    "class_schedule_table",
    "format_rows",
    "make_env",
    "run_table",
    "tune_gains",
]

TRAIN_SEEDS = (0, 1)
EVAL_SEEDS = (1000, 1001, 1002, 1003, 1004)
CARS = ("linear", "nonlinear")
SPEED_KMH = 60.0
TRAIN_S, EVAL_S = 12.0, 30.0
_WHEEL = (SENSORS.index("body_vel_LF"), SENSORS.index("susp_vel_LF"))


def make_env(car: str, road_class: str, duration_s: float, estimated: bool = False) -> gym.Env:
    """The semi-active task env on ``car`` (``"linear"``, ``"nonlinear"``); ``estimated``: with the damper
    compensation and the lag-0 road estimate appended (index ``len(SENSORS)``)."""
    if car not in CARS:
        raise ValueError(f"car must be one of {CARS}, got {car!r}")
    env = gym.make(ENV_ID, **task_env_kwargs(
        road_class=road_class, speed_kmh=SPEED_KMH, duration_s=duration_s,
        vehicle="nonlinear" if car == "nonlinear" else None,
    ))  # fmt: skip
    if estimated:
        from estimators.defaults import select_default
        from estimators.streaming import RoadEstimateObservation

        env = RoadEstimateObservation(DamperCompensation(env), select_default(SENSORS, lag=0.0))
    return env


def tune_gains(
    car: str, classes: tuple[str, ...] = SCHEDULE_CLASSES, grid: tuple[float, ...] = GAIN_GRID,
    seeds: tuple[int, ...] = TRAIN_SEEDS, duration_s: float = TRAIN_S,
) -> dict[str, Any]:  # fmt: skip
    """Per-class and fixed skyhook gains of ``car`` on training seeds (module docstring)."""
    wk: dict[str, dict[float, float]] = {}
    for c in classes:
        env = make_env(car, c, duration_s)
        passive = mean_metrics([active_metrics(PassiveActor(), env, s) for s in seeds])["wk_rms_heave"]
        wk[c] = {}
        for g in grid:
            ctrl = ScheduledSkyhook({c: g}, g, source="fixed")
            wk[c][g] = mean_metrics([active_metrics(ctrl, env, s) for s in seeds])["wk_rms_heave"] / passive
    per_class = {c: min(grid, key=lambda g, c=c: wk[c][g]) for c in classes}
    fixed = min(grid, key=lambda g: float(np.mean([wk[c][g] for c in classes])))
    return {"per_class": per_class, "fixed": fixed, "wk_vs_passive": wk}


def class_schedule_table(
    quick: bool = False, progress: Callable[[str], None] | None = None
) -> dict[str, Any]:
    """Rows (car, class, controller) with the metrics of :func:`agents.rollout.active_metrics`
    averaged over held-out seeds, the seed spread of Wk heave, and the tuned gains."""
    classes = ("B", "D") if quick else SCHEDULE_CLASSES
    grid = (3000.0, 10000.0) if quick else GAIN_GRID
    seeds = EVAL_SEEDS[:1] if quick else EVAL_SEEDS
    dur = 10.0 if quick else EVAL_S
    out: dict[str, Any] = {"speed_kmh": SPEED_KMH, "eval_seeds": list(seeds), "train_seeds": list(TRAIN_SEEDS),
                           "gains": {}, "rows": []}  # fmt: skip
    for car in CARS:
        tuned = tune_gains(
            car, classes, grid, TRAIN_SEEDS[:1] if quick else TRAIN_SEEDS, 6.0 if quick else TRAIN_S
        )
        out["gains"][car] = tuned
        gains = {c: float(g) for c, g in tuned["per_class"].items()}
        for c in classes:
            if progress:
                progress(f"{car} car, class {c}")
            plain, est = make_env(car, c, dur), make_env(car, c, dur, estimated=True)
            actors = {
                "passive": (PassiveActor(), plain),
                "skyhook, one gain": (ScheduledSkyhook(gains, tuned["fixed"], "fixed"), plain),
                "skyhook, gain of the class from the road estimate": (
                    ScheduledSkyhook(gains, tuned["fixed"], "estimated", road_index=len(SENSORS)), est),
                "skyhook, gain of the class from wheel motion": (
                    ScheduledSkyhook(gains, tuned["fixed"], "wheel", wheel_index=_WHEEL), plain),
                "skyhook, gain of the true class": (ScheduledSkyhook(gains, tuned["fixed"], "true"), plain),
            }  # fmt: skip
            for name, (actor, env) in actors.items():
                ms, acc = [], []
                for s in seeds:
                    ms.append(active_metrics(actor, env, s))
                    seen = [k for k in getattr(actor, "classes_seen", []) if k != "-"]
                    if seen and actor.source in ("estimated", "wheel"):
                        acc.append(float(np.mean([k == c for k in seen])))
                m = mean_metrics(ms)
                out["rows"].append({
                    "car": car, "class": c, "controller": name,
                    **{k: round(v, 5) for k, v in m.items()},
                    "wk_spread": round(float(np.std([x["wk_rms_heave"] for x in ms], ddof=1)), 5) if len(ms) > 1
                    else 0.0,
                    **({"class_accuracy": round(float(np.mean(acc)), 3)} if acc else {}),
                })  # fmt: skip
    return out


def format_rows(result: dict[str, Any]) -> str:
    """The table as Markdown, with each scheduled row's change against the one-gain skyhook."""
    lines = [
        "| car | class | controller | Wk heave [m/s²] (± seed sd) | vs one gain | tire load / static | travel [mm] "
        "| on bumper | class right |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    rows = result["rows"]
    one = {(r["car"], r["class"]): r["wk_rms_heave"] for r in rows if r["controller"] == "skyhook, one gain"}
    for r in rows:
        ref = one[r["car"], r["class"]]
        scheduled = r["controller"].startswith("skyhook, gain of")
        d = f"{100 * (r['wk_rms_heave'] / ref - 1):+.1f} %" if scheduled else "—"
        bump = f"{100 * r['bumper_fraction']:.1f} %" if "bumper_fraction" in r else "—"
        acc = f"{100 * r['class_accuracy']:.0f} %" if "class_accuracy" in r else "—"
        lines.append(
            f"| {r['car']} | {r['class']} | {r['controller']} | {r['wk_rms_heave']:.3f} ± {r['wk_spread']:.3f} "
            f"| {d} | {r['rel_dyn_tire_load']:.3f} | {1e3 * r['rms_travel_m']:.1f} | {bump} | {acc} |"
        )
    return "\n".join(lines)


def run_table(args: Any) -> int:
    """``road-env evaluate-agents --task class-schedule`` (``args``: ``quick``, ``json``)."""
    import time

    from road_env.cli import write_json_atomic

    t0 = time.perf_counter()
    result = class_schedule_table(quick=args.quick)
    print(format_rows(result))
    for car, g in result["gains"].items():
        print(f"{car} car: per-class c_sky {g['per_class']} N·s/m, one gain {g['fixed']:g} N·s/m")
    print(f"\n({time.perf_counter() - t0:.1f} s)")
    if args.json:
        write_json_atomic(args.json, {"task": "class-schedule", **result})
    return 0
