"""Holding tire load and travel at passive levels: the LQ weights per information kind and speed.

The constraint "tire load and suspension travel no worse than passive" is handled as a Lagrangian: the LQ cost's
tire and travel weights are its multipliers. :func:`tune_weights` searches them on a grid (:data:`GRID`) on
*training* seeds (:data:`TUNING_SEEDS`, disjoint from the evaluation's held-out seeds) and keeps the pair with
the lowest Wk RMS heave whose mean RMS tire load and travel stay at or below the passive car's on those seeds
(where no grid point does, the one with the smallest excess, flagged ``"feasible": false``).
The tuned weights are shipped in :data:`WEIGHTS_FILE` (with the command that made them) so that the table does
not re-tune; ``python -m agents.active.tuning`` rewrites it.
"""

from __future__ import annotations

import itertools
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

from road_env.cli import write_json_atomic

from .controllers import PassiveActor, active_metrics
from .env import make_active_env
from .lq_preview import PreviewLQController

__all__ = ["GRID", "KINDS", "TUNING_SEEDS", "WEIGHTS_FILE", "load_weights", "tune_weights"]

TUNING_SEEDS: tuple[int, ...] = (0, 1, 2, 3)
#: (travel, tire) multipliers searched.
GRID: dict[str, tuple[float, ...]] = {
    "travel": (3.0, 4.5, 6.0, 8.0, 10.0, 12.0, 15.0, 20.0, 30.0),
    "tire": (0.5, 1.0, 2.0, 3.0, 5.0, 8.0),
}
#: Information kinds with their own weights: road now only, and the wheelbase preview.
KINDS: tuple[str, ...] = ("now", "preview")
SPEEDS_KMH: tuple[float, ...] = (30.0, 60.0, 100.0)
WEIGHTS_FILE = Path(__file__).resolve().parent.parent / "policies" / "active_lq_weights.json"
_DURATION_S = 15.0


def _mean(ms: list[dict[str, float]]) -> dict[str, float]:
    return {k: float(np.mean([m[k] for m in ms])) for k in ms[0]}


def tune_weights(kind: str, speed_kmh: float, seeds: tuple[int, ...] = TUNING_SEEDS) -> dict[str, Any]:
    """The best feasible (travel, tire) weights of the LQ of ``kind`` at ``speed_kmh`` (module docstring)."""
    road = "none" if kind == "now" else "true"
    env = make_active_env(road, speed_kmh=speed_kmh, duration_s=_DURATION_S)
    passive = _mean([active_metrics(PassiveActor(), env, s) for s in seeds])
    best: dict[str, Any] | None = None
    least: dict[str, Any] | None = None  # the smallest constraint excess, if no point is feasible
    for travel, tire in itertools.product(GRID["travel"], GRID["tire"]):
        w = {"travel": travel, "tire": tire}
        ctrl = PreviewLQController(env, preview="none" if kind == "now" else "buffer", weights=w)
        m = _mean([active_metrics(ctrl, env, s) for s in seeds])
        excess = max(
            m["rel_dyn_tire_load"] / passive["rel_dyn_tire_load"], m["rms_travel_m"] / passive["rms_travel_m"]
        )
        if excess <= 1.0 and (best is None or m["wk_rms_heave"] < best["wk_rms_heave"]):
            best = {"weights": w, **m, "feasible": True}
        if least is None or excess < least["excess"]:
            least = {"weights": w, **m, "feasible": False, "excess": excess}
    return {"kind": kind, "speed_kmh": speed_kmh, "passive": passive, **(best or least)}  # type: ignore[arg-type]


def load_weights(kind: str, speed_kmh: float) -> dict[str, float]:
    """The shipped tuned weights for ``kind`` at the nearest tuned speed."""
    data = json.loads(WEIGHTS_FILE.read_text())
    rows = [r for r in data["rows"] if r["kind"] == kind]
    row = min(rows, key=lambda r: abs(r["speed_kmh"] - speed_kmh))
    return dict(row["weights"])


def main() -> int:
    rows = []
    for kind, v in itertools.product(KINDS, SPEEDS_KMH):
        rows.append(tune_weights(kind, v))
        print(json.dumps(rows[-1]), flush=True)
    payload = {
        "command": "python -m agents.active.tuning",
        "seeds": list(TUNING_SEEDS),
        "duration_s": _DURATION_S,
        "grid": GRID,
        "rows": rows,
    }
    write_json_atomic(WEIGHTS_FILE, payload)
    return 0


if __name__ == "__main__":
    sys.exit(main())
