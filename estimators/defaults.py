"""The shipped, trained road estimators (``estimators/shipped/``) and the one policy that picks among them.

``shipped/defaults.json`` lists each shipped file with its sensors, lag, the exact command that produced it,
its training time and the held-out figures it reached (causal band R, full-band R and band NRMSE on fresh
``test``-split records; conditions in the entry). Tests check that fresh records reach at least 95 % of them.

Every consumer — the observation wrappers, ``road-env estimate`` and ``road-env evaluate`` — chooses through
:func:`select_default`:

1. the first sensor set of :data:`SENSOR_PREFERENCE` whose channels are all available (three body channels
   beat two; a speed-scheduled variant is preferred where the consumer trusts its speed signal — an
   environment's exact speed, not a GPS log's, which may leave the 30–100 km/h training range where a
   quadratic speed schedule extrapolates badly);
2. among the shipped lags of that set, the shortest (``lag="shortest"``: a controller needs the estimate
   now) or the longest (``lag="longest"``: offline survey, most accurate), or an exact lag [s];
3. the estimator kind: the one that measured best on a held-out mix of the linear and the nonlinear car
   (``shipped/selection.json``, written by ``road-env measure-defaults``; :func:`best_kind`) where a file of
   that kind is shipped for the sensors and lag, else the linear filter (``wiener``).

>>> select_default(("heave_acc", "pitch_acc", "roll_acc"), lag="longest").sensors
('heave_acc', 'roll_acc', 'pitch_acc')
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

__all__ = [
    "SENSOR_PREFERENCE",
    "SHIPPED_DIR",
    "best_kind",
    "default_entries",
    "default_estimator",
    "select_default",
]

SHIPPED_DIR = Path(__file__).with_name("shipped")
INDEX = SHIPPED_DIR / "defaults.json"
SELECTION = SHIPPED_DIR / "selection.json"

#: Sensor sets of the shipped estimators, most informative first.
SENSOR_PREFERENCE: tuple[tuple[str, ...], ...] = (
    ("heave_acc", "roll_acc", "pitch_acc", "speed"),
    ("heave_acc", "pitch_acc", "speed"),
    ("heave_acc", "roll_acc", "pitch_acc"),
    ("heave_acc", "pitch_acc"),
)


def default_entries() -> list[dict[str, Any]]:
    """The entries of ``shipped/defaults.json`` (one per shipped sensor set and lag)."""
    if not INDEX.exists():
        return []
    return json.loads(INDEX.read_text())["estimators"]


def best_kind() -> str:
    """The estimator kind that measured best on the held-out mix of both cars (``shipped/selection.json``);
    ``"wiener"`` when no measurement is shipped."""
    if not SELECTION.exists():
        return "wiener"
    return str(json.loads(SELECTION.read_text())["best"])


def _kind(e: dict[str, Any]) -> str:
    return str(e.get("kind", "wiener"))


def _shipped_lags(sensors: tuple[str, ...], kind: str = "wiener") -> list[float]:
    return sorted(
        float(e["lag_s"]) for e in default_entries() if tuple(e["sensors"]) == sensors and _kind(e) == kind
    )


def default_estimator(
    sensors: Sequence[str] = ("heave_acc", "pitch_acc"), lag_s: float = 0.5, kind: str | None = None
) -> Any:
    """Load the shipped estimator for exactly ``sensors`` at ``lag_s`` [s].

    ``predict(u)`` takes ``(T, n_sensors)`` SI signals sampled at dt = 0.01 s (columns in the order of
    ``sensors``) and returns the front-left road [m] aligned with the input: element k estimates the road at
    sample k; the last ``lag_s / 0.01`` (and the first window) samples are NaN. One model serves 30–100 km/h and
    classes A–E. ``kind``: ``"wiener"``, ``"neural"``, ``"bank"``, or None for :func:`best_kind` where it is
    shipped for these sensors and lag (else the linear filter).
    """
    from estimators.models import load_estimator

    key = tuple(sensors)
    entries = default_entries()
    kinds = [kind] if kind is not None else list(dict.fromkeys([best_kind(), "wiener"]))
    for k in kinds:
        for e in entries:
            if _kind(e) == k and tuple(e["sensors"]) == key and abs(float(e["lag_s"]) - float(lag_s)) < 1e-9:
                return load_estimator(SHIPPED_DIR / e["file"])
    have = sorted({(_kind(e), ",".join(e["sensors"]), float(e["lag_s"])) for e in entries})
    raise ValueError(
        f"no shipped {kind or 'default'} estimator for sensors={key} lag_s={lag_s!r}; available (kind, sensors, "
        f"lag_s): {have}"
    )


def select_default(
    available: Sequence[str],
    *,
    lag: str | float = "shortest",
    speed_scheduled: bool = True,
    kind: str | None = None,
) -> Any:
    """The shipped estimator the project's policy picks for the ``available`` channels (module docstring).

    Parameters
    ----------
    available : sequence of str
        Channels the consumer can feed (an environment's ``sensors``, a log's columns).
    lag : {"shortest", "longest"} or float
        Which shipped lag to take, or an exact lag [s].
    speed_scheduled : bool
        Whether the speed-scheduled variants may be chosen (the consumer's ``speed`` is exact and in range).
    kind : str or None
        Estimator kind; None: :func:`best_kind` where it is shipped for a sensor set and lag, else ``"wiener"``.

    Raises
    ------
    ValueError
        If no shipped estimator fits, naming the channels and what the shipped ones need.
    """
    have = set(available)
    if lag not in ("shortest", "longest") and not isinstance(lag, (int, float)):
        raise ValueError(f"lag={lag!r} is not valid; choose 'shortest', 'longest' or a lag in seconds")
    for cand in SENSOR_PREFERENCE:
        if not set(cand) <= have or ("speed" in cand and not speed_scheduled):
            continue
        # the lag is the consumer's requirement (over every kind shipped for the set); the kind then follows the
        # measurement where it is shipped at that lag (default_estimator)
        lags = (
            _shipped_lags(cand, kind)
            if kind is not None
            else sorted({v for k in {_kind(e) for e in default_entries()} for v in _shipped_lags(cand, k)})
        )
        if not lags:
            continue
        if lag == "shortest":
            return default_estimator(cand, lags[0], kind=kind)
        if lag == "longest":
            return default_estimator(cand, lags[-1], kind=kind)
        if any(abs(v - float(lag)) < 1e-9 for v in lags):
            return default_estimator(cand, float(lag), kind=kind)
    need = [list(c) for c in SENSOR_PREFERENCE if not ("speed" in c and not speed_scheduled)]
    raise ValueError(
        f"no shipped estimator reads the channels {sorted(have)} at lag {lag!r}; the shipped ones need one of "
        f"{need} (or pass your own estimator)"
    )
