"""The controllers of the active-preview table as specs: one hashable spec per information condition.

A spec is a sorted tuple of ``(key, value)`` pairs: ``ctrl`` (``passive``, ``lqg``, ``lq``), ``road``
(``none``, ``estimated``, ``true``), and for the LQ ``preview`` (``none``, ``buffer``, ``episode``), ``lag``
[s], ``h_front`` [steps], ``shuffle``, ``error_mm``. :func:`cases` lists the table's rows,
:func:`spec_key` names a spec (the key of its tuned weights), :func:`make_env` and :func:`make_actor` build
its env and controller.
"""

from __future__ import annotations

from typing import Any

from ...rollout import PassiveActor
from .env import PreviewError, ShuffledPreview, make_active_env
from .lq_preview import PreviewLQController
from .lqg import LQGController

__all__ = ["EST", "LQG", "NOW", "SHUFFLED", "TRUE", "Spec", "cases", "make_actor", "make_env", "spec_key"]

Spec = tuple[tuple[str, Any], ...]


def _spec(ctrl: str, road: str = "none", **kw: Any) -> Spec:
    return tuple(sorted({"ctrl": ctrl, "road": road, **kw}.items()))


NOW = _spec("lq", preview="none")
LQG = _spec("lqg")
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
