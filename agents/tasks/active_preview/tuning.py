"""Holding tire load and travel at passive levels: the LQ weights per information kind and speed.

The constraint "tire load and suspension travel no worse than passive" is handled as a Lagrangian: the LQ cost's
tire and travel weights are its multipliers, found for *every* controller of the table (each information
condition and speed) so that the rows compare at equal constraints. :func:`tune_weights` searches them on a
grid (:data:`GRID`) on
*training* seeds (:data:`TUNING_SEEDS`, disjoint from the evaluation's held-out seeds) and keeps the pair with
the lowest Wk RMS heave whose mean RMS tire load and travel stay at or below the passive car's on those seeds
(where no grid point does, the one with the smallest excess, flagged ``"feasible": false``).
The tuned weights are shipped in :data:`WEIGHTS_FILE` (with the command that made them) so that the table does
not re-tune; ``python -m agents.tasks.active_preview.tuning`` rewrites it.
"""

from __future__ import annotations

import itertools
import json
import sys
from pathlib import Path
from typing import Any

from road_env.cli import write_json_atomic

from ...rollout import PassiveActor, active_metrics, mean_metrics
from .specs import cases, make_actor, make_env, spec_key

__all__ = ["GRID", "TUNING_SEEDS", "WEIGHTS_FILE", "load_weights", "tune_weights"]

TUNING_SEEDS: tuple[int, ...] = (0, 1)
#: (travel, tire) multipliers searched.
GRID: dict[str, tuple[float, ...]] = {
    "travel": (4.5, 6.0, 8.0, 10.0, 12.0, 15.0, 20.0, 30.0),
    "tire": (0.5, 1.0, 2.0, 3.0, 5.0, 8.0),
}
WEIGHTS_FILE = Path(__file__).with_name("active_lq_weights.json")
_DURATION_S = 12.0


def tune_weights(spec: Any, speed_kmh: float, seeds: tuple[int, ...] = TUNING_SEEDS) -> dict[str, Any]:
    """The best feasible (travel, tire) weights of the controller ``spec`` of :mod:`~agents.tasks.active_preview.specs` at
    ``speed_kmh`` (module docstring)."""

    env = make_env(spec, speed_kmh, _DURATION_S)
    passive = mean_metrics([active_metrics(PassiveActor(), env, s) for s in seeds])
    best: dict[str, Any] | None = None
    least: dict[str, Any] | None = None  # the smallest constraint excess, if no point is feasible
    for travel, tire in itertools.product(GRID["travel"], GRID["tire"]):
        w = {"travel": travel, "tire": tire}
        m = mean_metrics([active_metrics(make_actor(spec, env, w), env, s) for s in seeds])
        excess = max(
            m["rel_dyn_tire_load"] / passive["rel_dyn_tire_load"], m["rms_travel_m"] / passive["rms_travel_m"]
        )
        if excess <= 1.0 and (best is None or m["wk_rms_heave"] < best["wk_rms_heave"]):
            best = {"weights": w, **m, "feasible": True}
        if least is None or excess < least["excess"]:
            least = {"weights": w, **m, "feasible": False, "excess": excess}
    return {"spec": spec_key(spec), "speed_kmh": speed_kmh, "passive": passive, **(best or least)}  # type: ignore[arg-type]


def load_weights(key: str, speed_kmh: float) -> dict[str, float]:
    """The shipped tuned weights of the controller ``key`` at ``speed_kmh``."""
    data = json.loads(WEIGHTS_FILE.read_text())
    for r in data["rows"]:
        if r["spec"] == key and abs(r["speed_kmh"] - speed_kmh) < 1e-9:
            return dict(r["weights"])
    raise ValueError(f"no tuned LQ weights for {key!r} at {speed_kmh:g} km/h in {WEIGHTS_FILE}; run "
                     "python -m agents.tasks.active_preview.tuning")  # fmt: skip


def main() -> int:

    todo: dict[tuple[str, float], Any] = {}
    for _, v, spec, oracle in cases():
        for sp in (spec, oracle):
            if sp is not None and dict(sp)["ctrl"] != "passive":
                todo[spec_key(sp), v] = sp
    rows = []
    if WEIGHTS_FILE.exists():  # resume: keep the rows already tuned
        rows = [r for r in json.loads(WEIGHTS_FILE.read_text())["rows"] if "spec" in r]
    done = {(r["spec"], r["speed_kmh"]) for r in rows}
    for (key, v), sp in todo.items():
        if (key, v) in done:
            continue
        rows.append(tune_weights(sp, v))
        print(json.dumps(rows[-1]), flush=True)
        payload = {
            "command": "python -m agents.tasks.active_preview.tuning",
            "seeds": list(TUNING_SEEDS),
            "duration_s": _DURATION_S,
            "grid": GRID,
            "rows": rows,
        }
        write_json_atomic(WEIGHTS_FILE, payload)
    return 0


if __name__ == "__main__":
    sys.exit(main())
