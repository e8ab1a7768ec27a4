"""Shipped, trained P2 road estimators (``estimators/defaults/``) and :func:`default_estimator`.

``defaults/defaults.json`` lists each shipped file with its sensors, lag, the exact command that produced it,
its training time and the held-out figures it reached (mean causal band R, full-band R and band NRMSE on fresh
``test``-split records, 60 km/h, classes B and C, 5 % noise) — tests check that a fresh record reaches at least
95 % of them.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from .window import WienerEstimator

__all__ = ["DEFAULTS_DIR", "default_entries", "default_estimator"]

DEFAULTS_DIR = Path(__file__).with_name("defaults")
INDEX = DEFAULTS_DIR / "defaults.json"


def default_entries() -> list[dict[str, Any]]:
    """The entries of ``defaults/defaults.json`` (one per shipped sensor set and lag)."""
    if not INDEX.exists():
        return []
    return json.loads(INDEX.read_text())["estimators"]


def default_estimator(
    sensors: Sequence[str] = ("heave_acc", "pitch_acc"), lag_s: float = 0.5
) -> WienerEstimator:
    """Load the shipped estimator for ``sensors`` at ``lag_s`` [s].

    ``predict(u)`` takes ``(T, n_sensors)`` SI signals sampled at dt = 0.01 s (columns in the order of
    ``sensors``) and returns the front-left road [m] aligned with the input: element k estimates the road at
    sample k, the last ``lag_s / 0.01`` (and the first window) samples are NaN. One model serves 30–100 km/h and
    classes A–E (it is linear, so road amplitude needs no scaling).
    """
    key = tuple(sensors)
    entries = default_entries()
    for e in entries:
        if tuple(e["sensors"]) == key and abs(float(e["lag_s"]) - float(lag_s)) < 1e-9:
            return WienerEstimator.load(DEFAULTS_DIR / e["file"])
    have = sorted({(",".join(e["sensors"]), float(e["lag_s"])) for e in entries})
    raise ValueError(
        f"no shipped estimator for sensors={key} lag_s={lag_s!r}; available (sensors, lag_s): {have}"
    )
