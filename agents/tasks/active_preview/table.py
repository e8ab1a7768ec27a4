"""The active-preview ablation table (``road-env evaluate-agents --task active-preview``).

Every row is one information condition on class B (held-out seeds :data:`EVAL_SEEDS`, disjoint from the
tuning seeds), scored by :func:`agents.rollout.active_metrics` as mean and seed spread (sample
standard deviation), beside the value of its *oracle*: the preview LQ given the true road of the same kind.

* ``passive``; ``no road (LQG)``: the deployable controller on the sensors (oracle: LQ with true state, road now);
* ``road now``: LQ with the true state and the road under the four wheels now (buffer length 0);
* ``estimated preview, lag λ``: the LQ fed the two-track wheelbase buffer of the shipped heave+roll+pitch
  estimator of lag λ = 0 / 0.07 / 0.13 s (oracle: the true-road buffer delayed by λ);
* ``true preview``: the LQ fed the true-road buffer;
* ``shuffled``: the estimated (oracle: true) buffer of a random earlier time (:class:`ShuffledPreview`);
* ``error e mm``: the true-road buffer plus a coloured error of e mm RMS (:class:`PreviewError`);
* at 30 and 100 km/h: no road, road now, estimated and true preview;
* ``look-ahead t s``: both axles see the true road t seconds ahead of the front axle (upper bound);
* the RL agents (:func:`agent_rows`, the research seeds in ``research/policies/active``), each beside the LQ
  with the same information.

LQ weights: every controller has its own tire/travel multipliers, tuned on training seeds so that both stay at
passive (:mod:`agents.tasks.active_preview.tuning`), so that rows compare at equal constraints.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from ...policy_io import load_policy, research_policy_dir
from ...rollout import PolicyActor, active_metrics, mean_metrics
from .agent_env import make_agent_env
from .specs import EST, LQG, NOW, SHUFFLED, TRUE, Spec, cases, make_actor, make_env, spec_key
from .tuning import load_weights

__all__ = ["EVAL_SEEDS", "TABLE_COLUMNS", "active_preview_table", "agent_rows", "run_table"]

EVAL_SEEDS: tuple[int, ...] = (1000, 1001, 1002, 1003, 1004)
QUICK_SEEDS: tuple[int, ...] = (1000,)
TABLE_COLUMNS = [
    "row",
    "speed_kmh",
    "wk_rms_heave",
    "wk_spread",
    "rms_pitch_acc",
    "rms_roll_acc",
    "rel_dyn_tire_load",
    "rms_travel_m",
    "oracle_wk_rms_heave",
    "vs_road_now_pct",
]


def _run(spec: Spec, speed_kmh: float, seeds: tuple[int, ...], duration_s: float) -> dict[str, float]:
    env = make_env(spec, speed_kmh, duration_s)
    weights = None if dict(spec)["ctrl"] == "passive" else load_weights(spec_key(spec), speed_kmh)
    actor = make_actor(spec, env, weights)
    ms = [active_metrics(actor, env, seed) for seed in seeds]
    out = mean_metrics(ms)
    out["wk_spread"] = float(np.std([m["wk_rms_heave"] for m in ms], ddof=1)) if len(ms) > 1 else 0.0
    return out


_AGENT_ORACLE = {
    "none": LQG,
    "estimated": EST,
    "true": TRUE,
}


def agent_rows(
    seeds: tuple[int, ...],
    duration_s: float,
    policy_dir: Path | None = None,
    oracle: Callable[[Spec], float] | None = None,
    max_per_group: int | None = None,
) -> list[dict[str, Any]]:
    """One row per (algorithm, road) of the research agents ``active_<algo>_<road>_s<seed>.zip`` in
    ``policy_dir`` (default :data:`agents.policy_io.RESEARCH_POLICY_DIR`) at 60 km/h: mean over training seeds of
    each policy's mean over the held-out ``seeds``; spread = standard deviation over training seeds.
    ``max_per_group``: evaluate only the first policies of each group (quick mode)."""
    policy_dir = research_policy_dir(policy_dir)
    groups: dict[tuple[str, str], list[Path]] = {}
    for f in sorted(policy_dir.glob("active_*_s*.zip")):
        _, label, road, _ = f.stem.split("_")  # label: the algorithm, "-bc" when cloned from the LQ first
        groups.setdefault((label, road), []).append(f)
    if max_per_group is not None:
        groups = {k: v[:max_per_group] for k, v in groups.items()}
    rows = []
    variants = [(label, road, False) for label, road in groups]
    variants += [(label, road, True) for label, road in groups if road == "estimated"]  # timing check
    for label, road, shuffle in variants:
        files = groups[label, road]
        algo = label.split("-")[0]
        env = make_agent_env(road, road_class="B", speed_kmh=60.0, duration_s=duration_s, shuffle=shuffle)
        per = []
        for f in files:
            actor = PolicyActor(load_policy(f, algo))
            ms = [active_metrics(actor, env, s) for s in seeds]
            per.append(mean_metrics(ms))
        mean = mean_metrics(per)
        spread = float(np.std([m["wk_rms_heave"] for m in per], ddof=1)) if len(per) > 1 else 0.0
        spec = SHUFFLED if shuffle else _AGENT_ORACLE[road]
        rows.append({
            "row": f"{label.upper()} residual on LQG, road {road}{', buffer shuffled' if shuffle else ''} "
                   f"({len(files)} training seeds)",
            "speed_kmh": 60.0,
            **{k: round(x, 5) for k, x in mean.items()},
            "wk_spread": round(spread, 5),
            "oracle_wk_rms_heave": None if oracle is None else round(oracle(spec), 5),
            "policies": [f.name for f in files],
        })  # fmt: skip
    return rows


def active_preview_table(
    quick: bool = False, seeds: tuple[int, ...] | None = None, duration_s: float | None = None,
    progress: Callable[[str], None] | None = None, agents: bool = True, policy_dir: Path | None = None,
) -> list[dict[str, Any]]:  # fmt: skip
    """The rows of the table (module docstring); ``quick``: one held-out seed, 15 s, the 60 km/h core rows;
    ``agents``: append the research agents' rows (:func:`agent_rows`, from ``policy_dir``)."""
    seeds = seeds or (QUICK_SEEDS if quick else EVAL_SEEDS)
    duration_s = duration_s or (15.0 if quick else 30.0)
    cache: dict[tuple[Spec, float], dict[str, float]] = {}

    def get(spec: Spec, v: float) -> dict[str, float]:
        if (spec, v) not in cache:
            t0 = time.perf_counter()
            cache[spec, v] = _run(spec, v, seeds, duration_s)
            if progress:
                progress(f"{dict(spec)} @ {v:g} km/h: {time.perf_counter() - t0:.1f} s")
        return cache[spec, v]

    rows = []
    for name, v, spec, oracle in cases(quick):
        m = get(spec, v)
        now = get(NOW, v)["wk_rms_heave"]
        rows.append({
            "row": name,
            "speed_kmh": v,
            **{k: round(x, 5) for k, x in m.items()},
            "oracle_wk_rms_heave": None if oracle is None else round(get(oracle, v)["wk_rms_heave"], 5),
            "vs_road_now_pct": round(100.0 * (m["wk_rms_heave"] / now - 1.0), 1),
            "seeds": list(seeds),
            "duration_s": duration_s,
        })  # fmt: skip
    if agents:
        now = get(NOW, 60.0)["wk_rms_heave"]
        oracle = lambda sp: get(sp, 60.0)["wk_rms_heave"]  # noqa: E731
        for r in agent_rows(seeds, duration_s, policy_dir, oracle=oracle, max_per_group=1 if quick else None):
            r["vs_road_now_pct"] = round(100.0 * (r["wk_rms_heave"] / now - 1.0), 1)
            rows.append(r)
    return rows


def run_table(args: Any) -> int:
    """``road-env evaluate-agents --task active-preview`` (``args``: ``quick``, ``json``, ``policy_dir``)."""
    from road_env.cli import format_table, write_json_atomic

    policy_dir = research_policy_dir(getattr(args, "policy_dir", None))  # before the long rows
    t0 = time.perf_counter()
    rows = active_preview_table(quick=args.quick, policy_dir=policy_dir)
    print(format_table(rows, TABLE_COLUMNS))
    print(f"\n({time.perf_counter() - t0:.1f} s)")
    if args.json:
        write_json_atomic(args.json, {"task": "active-preview", "rows": rows})
    return 0
