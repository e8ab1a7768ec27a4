"""The active-preview ablation table (``road-env evaluate-agents --task active-preview``).

Every row is one information condition on class B (held-out seeds :data:`EVAL_SEEDS`, disjoint from the
tuning seeds), scored by :func:`~agents.active.controllers.active_metrics` as mean and seed spread (sample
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
* the shipped RL agents (:func:`agent_rows`), each beside the LQ with the same information.

LQ weights: every controller has its own tire/travel multipliers, tuned on training seeds so that both stay at
passive (:mod:`agents.active.tuning`), so that rows compare at equal constraints.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from .controllers import PassiveActor, active_metrics, mean_metrics
from .env import PreviewError, ShuffledPreview, make_active_env
from .lq_preview import PreviewLQController
from .lqg import LQGController
from .tuning import load_weights

__all__ = ["EVAL_SEEDS", "TABLE_COLUMNS", "active_preview_table", "cases"]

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

Spec = tuple[tuple[str, Any], ...]


def _spec(ctrl: str, road: str = "none", **kw: Any) -> Spec:
    return tuple(sorted({"ctrl": ctrl, "road": road, **kw}.items()))


NOW = _spec("lq", preview="none")
TRUE = _spec("lq", "true", preview="buffer", lag=0.0)
EST = _spec("lq", "estimated", preview="buffer", lag=0.0)
SHUFFLED = _spec("lq", "estimated", preview="buffer", shuffle=True)


def cases(quick: bool = False) -> list[tuple[str, float, Spec, Spec | None]]:
    """``(row, speed_kmh, spec, oracle_spec)`` of the table (module docstring); ``quick``: the 60 km/h core."""
    rows: list[tuple[str, float, Spec, Spec | None]] = [
        ("passive", 60.0, _spec("passive"), None),
        ("no road (LQG on sensors)", 60.0, _spec("lqg"), NOW),
        ("road now (LQ, true state)", 60.0, NOW, NOW),
    ]
    lags = (0.0,) if quick else (0.0, 0.07, 0.13)
    for lag in lags:
        est = _spec("lq", "estimated", preview="buffer", lag=lag)
        rows.append(
            (f"estimated preview, lag {lag:g} s", 60.0, est, _spec("lq", "true", preview="buffer", lag=lag))
        )
    rows.append(("true preview", 60.0, TRUE, TRUE))
    rows.append(("shuffled buffer", 60.0, SHUFFLED, _spec("lq", "true", preview="buffer", shuffle=True)))
    if quick:
        return rows
    for e in (1.0, 2.0, 4.0):
        rows.append(
            (f"true preview + {e:g} mm error", 60.0, _spec("lq", "true", preview="buffer", error_mm=e), TRUE)
        )
    for v in (30.0, 100.0):
        rows += [
            ("passive", v, _spec("passive"), None),
            ("no road (LQG on sensors)", v, _spec("lqg"), NOW),
            ("road now (LQ, true state)", v, NOW, NOW),
            ("estimated preview, lag 0 s", v, EST, TRUE),
            ("true preview", v, TRUE, TRUE),
        ]
    for t in (0.1, 0.2):
        la = _spec("lq", "true", preview="episode", h_front=round(t / 0.01))
        rows.append((f"look-ahead {t:g} s (upper bound)", 60.0, la, la))
    return rows


def spec_key(spec: Spec) -> str:
    """The spec as a short stable string (the key of its tuned weights)."""
    return ",".join(f"{k}={v}" for k, v in spec)


def make_actor(spec: Spec, env: Any, weights: dict[str, float] | None) -> Any:
    """The controller of ``spec`` on ``env`` with LQ ``weights`` (None: the shipped tuned ones are not used)."""
    s = dict(spec)
    if s["ctrl"] == "passive":
        return PassiveActor()
    if s["ctrl"] == "lqg":
        return LQGController(env, weights=weights)
    return PreviewLQController(
        env,
        preview=s.get("preview", "none"),
        h_front=int(s.get("h_front", 0)),
        source_lag_s=float(s.get("lag", 0.0)),
        weights=weights,
    )


def make_env(spec: Spec, speed_kmh: float, duration_s: float, road_class: Any = "B") -> Any:
    """The task env of ``spec`` (with its error / shuffle wrappers)."""
    s = dict(spec)
    env = make_active_env(
        s["road"], road_class=road_class, speed_kmh=speed_kmh, duration_s=duration_s,
        estimator_lag_s=s.get("lag", 0.0),
    )  # fmt: skip
    if s.get("error_mm"):
        env = PreviewError(env, s["error_mm"] * 1e-3, seed=7)
    if s.get("shuffle"):
        env = ShuffledPreview(env, seed=7)
    return env


def _run(spec: Spec, speed_kmh: float, seeds: tuple[int, ...], duration_s: float) -> dict[str, float]:
    env = make_env(spec, speed_kmh, duration_s)
    weights = None if dict(spec)["ctrl"] == "passive" else load_weights(spec_key(spec), speed_kmh)
    actor = make_actor(spec, env, weights)
    ms = [active_metrics(actor, env, seed) for seed in seeds]
    out = mean_metrics(ms)
    out["wk_spread"] = float(np.std([m["wk_rms_heave"] for m in ms], ddof=1)) if len(ms) > 1 else 0.0
    return out


#: Shipped agents of the active task: ``active_<algo>_<road>_s<seed>.zip`` in ``agents/policies``.
POLICY_DIR = Path(__file__).resolve().parent.parent / "policies"
_AGENT_ORACLE = {
    "none": _spec("lqg"),
    "estimated": EST,
    "true": TRUE,
}


def agent_rows(
    seeds: tuple[int, ...],
    duration_s: float,
    policy_dir: Path = POLICY_DIR,
    oracle: Callable[[Spec], float] | None = None,
    max_per_group: int | None = None,
) -> list[dict[str, Any]]:
    """One row per (algorithm, road) of the shipped active agents at 60 km/h: mean over training seeds of each
    policy's mean over the held-out ``seeds``; spread = standard deviation over training seeds.
    ``max_per_group``: evaluate only the first policies of each group (quick mode)."""
    from ..rollout import PolicyActor
    from ..train import load_policy
    from .agent_env import make_agent_env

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
    progress: Callable[[str], None] | None = None, agents: bool = True,
) -> list[dict[str, Any]]:  # fmt: skip
    """The rows of the table (module docstring); ``quick``: one held-out seed, 15 s, the 60 km/h core rows;
    ``agents``: append the shipped agents' rows (:func:`agent_rows`)."""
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
        for r in agent_rows(seeds, duration_s, oracle=oracle, max_per_group=1 if quick else None):
            r["vs_road_now_pct"] = round(100.0 * (r["wk_rms_heave"] / now - 1.0), 1)
            rows.append(r)
    return rows
