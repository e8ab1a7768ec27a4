"""Held-out evaluation of the classical controllers and the SB3 agents on the semi-active task.

Rows: ``passive``, ``skyhook``, ``groundhook``, ``hybrid``, ``lqr-oracle`` (a reference, not realisable:
clipped-optimal LQR from the true state and the road under all wheels, :mod:`.lqr`),
``agent-no-road``, ``agent-estimated-road``, ``agent-true-road``; conditions: classes B and C at 60 km/h plus a speed sweep (30–100 km/h). Metrics per
condition: the mean over episodes of :func:`agents.rollout.run_episode`'s metrics.

Evaluation seeds: ``EVAL_SEED0 + 1000 · class_index + episode`` (:data:`EVAL_SEED0` = 10000; training uses
seeds < 1000, controller tuning 0–3, policy selection 5000–5002): the same seed on two classes would give
the same road rescaled, so each class gets its own roads.
"""

from __future__ import annotations

import time
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from road_env.parallel import Engine
from road_env.road import ISO_CLASSES

from ...policy_io import POLICY_DIR, load_policy, policy_info
from ...rollout import WARMUP_S, PolicyActor, run_episode
from .controllers import Controller, make_controller
from .env import make_task_env
from .lqr import ClippedLQRController

__all__ = [
    "AGENT_ROWS",
    "CONTROLLER_ROWS",
    "EVAL_SEED0",
    "POLICY_DIR",
    "REFERENCE_ROWS",
    "TABLE_COLUMNS",
    "WARMUP_S",
    "evaluate",
    "load_agent",
    "run_table",
    "summarize",
    "tune_controllers",
    "write_rows",
]

EVAL_SEED0 = 10_000
CONTROLLER_ROWS = ("passive", "skyhook", "groundhook", "hybrid")
REFERENCE_ROWS = ("lqr-oracle",)
AGENT_ROWS = {"agent-no-road": "none", "agent-estimated-road": "estimated", "agent-true-road": "true"}
ALL_ROWS = (*CONTROLLER_ROWS, *REFERENCE_ROWS, *AGENT_ROWS)
MAIN_CONDITIONS = (("B", 60.0), ("C", 60.0))
TABLE_COLUMNS = [
    "controller",
    "road_class",
    "speed_kmh",
    "wk_rms_heave",
    "rms_pitch_acc",
    "rel_dyn_tire_load",
    "rms_travel_m",
    "travel_hits",
    "mean_reward",
]
SWEEP_SPEEDS = (30.0, 45.0, 80.0, 100.0)


def load_agent(path: str | Path, road: str) -> tuple[Any, dict[str, Any]]:
    """A saved policy as an actor (``act(obs, info)``, ``reset()``) and the :func:`~agents.tasks.semi_active.env.make_task_env`
    keywords it was trained with (road mode ``road``; residual, reward and action from its JSON sidecar)::

        actor, task = load_agent(POLICY_DIR / "sac_estimated.zip", "estimated")
        metrics = run_episode(actor, make_task_env(**task, road_class="C", speed_kmh=60.0), seed=0)
    """
    info = policy_info(path)
    task = {
        "road": road,
        "residual": info.get("residual"),
        "reward": info.get("reward", "env"),
        "action": info.get("action", "damping"),
        "residual_scale": info.get("residual_scale", 1.0),
    }
    return PolicyActor(load_policy(path)), task


def _actors(policy_dir: Path, rows: Sequence[str]) -> dict[str, tuple[Any, dict[str, Any]]]:
    """Per row: (actor, task keywords: road mode, residual controller, reward, action) — an agent's from its
    JSON sidecar (a sidecar without those keys: the env reward, damping action)."""
    out: dict[str, tuple[Any, dict[str, Any]]] = {}
    plain = {"road": "none", "residual": None, "reward": "wk", "action": "damping"}
    for name in rows:
        if name in CONTROLLER_ROWS:
            out[name] = (make_controller(name), plain)
        elif name in REFERENCE_ROWS:
            out[name] = (ClippedLQRController(), plain)
        elif name in AGENT_ROWS:
            road = AGENT_ROWS[name]
            path = policy_dir / f"sac_{road}.zip"
            if not path.exists():
                warnings.warn(f"no policy {path}; skipping {name}", stacklevel=3)
                continue
            out[name] = load_agent(path, road)
        else:
            raise ValueError(f"unknown row {name!r}; choose from {list(ALL_ROWS)}")
    return out


def evaluate(
    *,
    quick: bool = False,
    rows: Sequence[str] | None = None,
    n_episodes: int | None = None,
    policy_dir: str | Path = POLICY_DIR,
    conditions: Sequence[tuple[str, float]] | None = None,
    sweep: bool = True,
    seed0: int = EVAL_SEED0,
    engine: Engine | None = None,
) -> list[dict[str, Any]]:
    """Evaluate each row on each condition; returns one dict per (row, class, speed).

    ``engine`` (:class:`road_env.parallel.Engine`, default serial) runs the (row, condition) cells on Ray
    workers; the episodes keep their seeds, so the rows equal the serial ones."""
    rows = list(rows or ALL_ROWS)
    n_ep = n_episodes or (1 if quick else 6)
    conds = list(conditions or MAIN_CONDITIONS)
    if sweep and conditions is None:
        if quick:
            conds += [("C", 30.0), ("C", 100.0)]
        else:
            conds += [(c, v) for c in ("B", "C") for v in SWEEP_SPEEDS]
    actors = _actors(Path(policy_dir), rows)
    engine = engine or Engine()
    if engine.serial:
        return [
            _condition_row(name, *actors[name], cls, v, n_ep, seed0) for name in actors for cls, v in conds
        ]
    # the shipped policies: each worker's own installed copy; another folder: this path on every node
    where = "" if Path(policy_dir).resolve() == POLICY_DIR.resolve() else str(Path(policy_dir).resolve())
    tasks = [(where, name, cls, v, n_ep, seed0) for name in actors for cls, v in conds]
    return engine.map(_worker_row, tasks, star=True, desc="evaluate-agents")


def _condition_row(
    name: str, actor: Any, task: dict[str, Any], cls: str, v: float, n_ep: int, seed0: int
) -> dict[str, Any]:
    """One table row: ``actor`` (row ``name``) over ``n_ep`` held-out episodes of class ``cls`` at ``v`` km/h."""
    env = make_task_env(**task, road_class=cls, speed_kmh=v)
    base = seed0 + 1000 * ISO_CLASSES.index(cls)  # other roads per class (not one road rescaled)
    eps = [run_episode(actor, env, base + i) for i in range(n_ep)]
    env.close()
    row = {"controller": name, "road_class": cls, "speed_kmh": v, "n_episodes": n_ep}
    for key in eps[0]:
        row[key] = float(np.mean([e[key] for e in eps]))
    return row


_WORKER_ACTORS: dict[tuple[str, str], tuple[Any, dict[str, Any]]] = {}


def _worker_row(policy_dir: str, name: str, cls: str, v: float, n_ep: int, seed0: int) -> dict[str, Any]:
    """:func:`_condition_row` on a Ray worker, which loads each row's actor once (from the same files;
    ``policy_dir`` "" is :data:`POLICY_DIR` of the worker's installation)."""
    if (policy_dir, name) not in _WORKER_ACTORS:
        _WORKER_ACTORS[policy_dir, name] = _actors(Path(policy_dir or POLICY_DIR), [name])[name]
    return _condition_row(name, *_WORKER_ACTORS[policy_dir, name], cls, v, n_ep, seed0)


def summarize(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per main condition: agent-estimated-road vs passive / skyhook and its share of the no-road→true gap."""
    out = []
    for cls, v in MAIN_CONDITIONS:
        by = {r["controller"]: r for r in rows if r["road_class"] == cls and r["speed_kmh"] == v}
        if "passive" not in by:
            continue
        p = by["passive"]
        s = {"road_class": cls, "speed_kmh": v}
        sky = by.get("skyhook")
        for name, r in by.items():
            s[f"{name}_wk_vs_passive_%"] = 100 * (r["wk_rms_heave"] / p["wk_rms_heave"] - 1)
            s[f"{name}_tire_vs_passive_%"] = 100 * (r["rel_dyn_tire_load"] / p["rel_dyn_tire_load"] - 1)
            if sky is not None and name not in ("passive", "skyhook"):
                s[f"{name}_wk_vs_skyhook_%"] = 100 * (r["wk_rms_heave"] / sky["wk_rms_heave"] - 1)
        e, n, t = (by.get(k) for k in ("agent-estimated-road", "agent-no-road", "agent-true-road"))
        if e and n and t:
            # the share of the no-road → true-road gain the estimated road captures; undefined (NaN) when the
            # true road gives no gain, where a ratio of two negative differences would read as a success
            gap = n["wk_rms_heave"] - t["wk_rms_heave"]
            s["true_road_wk_gain_%"] = 100 * gap / n["wk_rms_heave"]
            s["estimated_gap_captured_%"] = (
                100 * (n["wk_rms_heave"] - e["wk_rms_heave"]) / gap if gap > 0 else float("nan")
            )
        out.append(s)
    return out


def tune_controllers(
    seeds: Sequence[int] = (0, 1, 2, 3), conditions: Sequence[tuple[str, float]] = MAIN_CONDITIONS
) -> dict[str, Any]:
    """Grid search of the classical gains on training seeds (minimising mean Wk RMS heave; tire load no more
    than 10 % above passive)."""

    def score(ctrl: Controller) -> tuple[float, float]:
        wk, tl = [], []
        for cls, v in conditions:
            env = make_task_env("none", road_class=cls, speed_kmh=v)
            for s in seeds:
                m = run_episode(ctrl, env, s)
                wk.append(m["wk_rms_heave"])
                tl.append(m["rel_dyn_tire_load"])
        return float(np.mean(wk)), float(np.mean(tl))

    t0 = time.perf_counter()
    p_wk, p_tl = score(make_controller("passive"))
    res: dict[str, Any] = {"passive": {"wk": p_wk, "tire": p_tl}}
    grids = {
        "skyhook": [{"c_sky": c} for c in (1000, 2000, 3000, 4000, 6000, 10000)],
        "groundhook": [{"c_gnd": c} for c in (1000, 2000, 4000, 8000)],
        "hybrid": [
            {"c_sky": cs, "c_gnd": cg, "alpha": a}
            for cs in (3000, 6000)
            for cg in (2000, 4000)
            for a in (0.5, 0.8)
        ],
    }
    for name, grid in grids.items():
        best = None
        for g in grid:
            wk, tl = score(make_controller(name, **g))
            ok = tl <= 1.1 * p_tl
            key = (not ok, wk if name != "groundhook" else tl)
            if best is None or key < best[0]:
                best = (key, g, wk, tl)
        assert best is not None
        res[name] = {"gains": best[1], "wk": best[2], "tire": best[3]}
    res["seconds"] = time.perf_counter() - t0
    return res


def write_rows(path: str | Path, rows: list[dict[str, Any]], summary: list[dict[str, Any]]) -> None:
    from road_env.cli import write_json_atomic

    write_json_atomic(path, {"rows": rows, "summary": summary})


def run_table(args: Any) -> int:
    """``road-env evaluate-agents [--task semi-active]`` (``args``: ``quick``, ``episodes``, ``policy_dir``,
    ``no_sweep``, ``json`` and the parallel options)."""
    from road_env.cli import format_table
    from road_env.parallel import engine_from_args

    t0 = time.perf_counter()
    rows = evaluate(
        quick=args.quick,
        n_episodes=args.episodes,
        policy_dir=args.policy_dir or POLICY_DIR,
        sweep=not args.no_sweep,
        engine=engine_from_args(args),
    )
    summary = summarize(rows)
    print(format_table(rows, TABLE_COLUMNS))
    for s in summary:
        print()
        print(format_table([{"metric": k, "value": v} for k, v in s.items()]))
    print(f"\n({time.perf_counter() - t0:.1f} s)")
    if args.json:
        write_rows(args.json, rows, summary)
    return 0
