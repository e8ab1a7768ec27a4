"""estimators: road-profile estimators, their training, streaming forms, evaluation protocols and front doors.

One folder per role:

* :mod:`estimators.models` — the estimators (one per module), the :class:`RoadEstimator` contract and the
  registry of kinds;
* :mod:`estimators.training` — Levenberg–Marquardt, Adam, and the linear estimator's training at scale;
* :mod:`estimators.streaming` — step-by-step forms and the Gymnasium observation wrappers;
* :mod:`estimators.evaluation` — metrics, the physical limit, datasets and the P1 / P2 / P3 protocols;
* :mod:`estimators.app` — logs, ``road-env estimate``, figures and the command line;
* :mod:`estimators.defaults` — the shipped estimators and the one policy that picks among them;
* :mod:`estimators.band` — the reference band filter shared by training and scoring.

The public names below are importable from ``estimators`` directly, lazily (``import estimators`` does not
import torch).

>>> from estimators import NARXEstimator
>>> NARXEstimator(hidden_sizes=(20,))
NARXEstimator(hidden_sizes=(20,))
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from .defaults import default_entries, default_estimator, select_default
    from .models import load_estimator
    from .models.arx import ARXEstimator
    from .models.base import NotFittedError, RoadEstimator
    from .models.bp import BPEstimator
    from .models.kalman import KalmanRoadEstimator
    from .models.narx import NARXEstimator
    from .models.neural_residual import NeuralResidualEstimator
    from .models.wiener import WienerEstimator
    from .models.wiener_bank import WienerBankEstimator
    from .streaming import (
        RoadEstimateObservation,
        RoadEstimateVectorObservation,
        TrueRoadObservation,
        TrueRoadVectorObservation,
        stepper,
    )
    from .training import AdamResult, LMResult, adam, levenberg_marquardt

_LAZY = {
    "ARXEstimator": ".models.arx",
    "BPEstimator": ".models.bp",
    "KalmanRoadEstimator": ".models.kalman",
    "NARXEstimator": ".models.narx",
    "NeuralResidualEstimator": ".models.neural_residual",
    "WienerEstimator": ".models.wiener",
    "WienerBankEstimator": ".models.wiener_bank",
    "NotFittedError": ".models.base",
    "RoadEstimator": ".models.base",
    "load_estimator": ".models",
    "default_entries": ".defaults",
    "default_estimator": ".defaults",
    "select_default": ".defaults",
    "RoadEstimateObservation": ".streaming",
    "RoadEstimateVectorObservation": ".streaming",
    "TrueRoadObservation": ".streaming",
    "TrueRoadVectorObservation": ".streaming",
    "stepper": ".streaming",
    "AdamResult": ".training",
    "LMResult": ".training",
    "adam": ".training",
    "levenberg_marquardt": ".training",
}

__all__ = [
    "ARXEstimator",
    "AdamResult",
    "BPEstimator",
    "KalmanRoadEstimator",
    "LMResult",
    "NARXEstimator",
    "NeuralResidualEstimator",
    "NotFittedError",
    "RoadEstimateObservation",
    "RoadEstimateVectorObservation",
    "RoadEstimator",
    "TrueRoadObservation",
    "TrueRoadVectorObservation",
    "WienerBankEstimator",
    "WienerEstimator",
    "adam",
    "default_entries",
    "default_estimator",
    "levenberg_marquardt",
    "load_estimator",
    "select_default",
    "stepper",
]


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name], __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))
