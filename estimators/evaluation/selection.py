"""The measurement behind the defaults: every shipped estimator kind scored on a held-out mix of the linear and
the nonlinear car, and the kind that scores best (``road-env measure-defaults`` writes
``estimators/shipped/selection.json``; :func:`estimators.defaults.best_kind` reads it).

The mix: ``test``-split records (streams ``MIX_TAG + k``, disjoint from training and from ``road-env evaluate``'s
streams), classes A–E, 60 and 100 km/h, 5 % noise, ``n_records`` records of 60 s per class, speed and car;
scored on the causal 30 m band (P2), as in ``road-env evaluate``.
"""

from __future__ import annotations

from functools import lru_cache
from typing import Any

import numpy as np

from road_env.validation import kmh_to_m_s

from .datasets import chunk_seed, simulate_records
from .metrics import score_record

__all__ = ["MIX_TAG", "held_out_mix", "measure_kinds"]

MIX_TAG = 20000
CLASSES = ("A", "B", "C", "D", "E")
SPEEDS = (60.0, 100.0)
CARS = ("linear", "nonlinear")
DT = 0.01


@lru_cache(maxsize=4)
def _mix(sensors: tuple[str, ...], seed: int, n_records: int) -> tuple[tuple[Any, ...], ...]:
    out = []
    k = 0
    for car in CARS:
        for cls in CLASSES:
            for v in SPEEDS:
                k += 1
                rec = simulate_records(
                    np.random.default_rng(chunk_seed(seed, "test", MIX_TAG + k)),
                    n_records,
                    sensors=sensors,
                    road_classes=cls,
                    speeds_kmh=v,
                    noise=0.05,
                    duration_s=60.0,
                    dt=DT,
                    vehicle="nonlinear" if car == "nonlinear" else None,
                )
                out.append((car, cls, v, rec.u, rec.y))
    return tuple(out)


def held_out_mix(est: Any, *, seed: int = 0, n_records: int = 2) -> dict[str, float]:
    """Mean causal band R of ``est`` on the held-out mix, per car and overall, and its spread over records."""
    per_car: dict[str, list[float]] = {c: [] for c in CARS}
    for car, _, v, u, y in _mix(tuple(est.sensors), seed, n_records):
        pred = est.predict_batch(u)
        per_car[car] += [
            score_record(p, r, dt=DT, speed=kmh_to_m_s(v), causal=True)["r_band"]
            for p, r in zip(pred, y, strict=True)
        ]
    allr = per_car["linear"] + per_car["nonlinear"]
    return {
        "R_band": float(np.mean(allr)),
        "R_band_std": float(np.std(allr, ddof=1)),
        **{f"R_band_{c}": float(np.mean(r)) for c, r in per_car.items()},
    }


def measure_kinds(seed: int = 0, lags: tuple[float, ...] = (0.0, 0.5)) -> dict[str, Any]:
    """Score every shipped kind on the mix, for the sensor sets and lags every kind ships; the best kind has the
    highest mean band R over them."""
    from estimators.defaults import default_entries, default_estimator

    entries = default_entries()
    kinds = sorted({e.get("kind", "wiener") for e in entries})
    combos = sorted(
        {(tuple(e["sensors"]), float(e["lag_s"])) for e in entries if "speed" not in e["sensors"]},
        key=lambda c: (len(c[0]), c),
    )
    have = {(e.get("kind", "wiener"), tuple(e["sensors"]), float(e["lag_s"])) for e in entries}
    combos = [c for c in combos if c[1] in lags and all((k, *c) in have for k in kinds)]
    if not combos:
        raise ValueError(f"no sensor set and lag in {lags} is shipped for every kind {kinds}")
    rows, means = [], {}
    for kind in kinds:
        scores = []
        for sensors, lag in combos:
            sc = held_out_mix(default_estimator(sensors, lag, kind=kind), seed=seed)
            scores.append(sc["R_band"])
            for car in CARS:
                rows.append(
                    {
                        "kind": kind,
                        "sensors": ",".join(sensors),
                        "lag_s": lag,
                        "car": car,
                        "R_band": sc[f"R_band_{car}"],
                        "R_band_std": sc["R_band_std"],
                    }
                )
        means[kind] = float(np.mean(scores))
    best = max(means, key=means.get)
    return {
        "best": best,
        "mean_R_band": means,
        "combos": [[list(s), lag] for s, lag in combos],
        "conditions": f"test split streams {MIX_TAG}+, linear and nonlinear car, classes A-E, 60 and 100 km/h, "
        "5 % noise, 2 records x 60 s each, causal 30 m band; mean over the sensor sets and lags listed",
        "command": "road-env measure-defaults",
        "rows": rows,
    }
