"""estimators: road-profile estimators (NARX and baselines), their trainers and metrics.

The estimators follow the scikit-learn contract (``fit`` / ``predict`` / ``score`` / ``get_params``) plus
``predict_open_loop`` and atomic ``save`` / ``load``. Names are imported lazily, so
``import estimators.metrics`` does not import torch.

>>> from estimators import NARXEstimator
>>> NARXEstimator(hidden_sizes=(20,))
NARXEstimator(hidden_sizes=(20,))
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from .arx import ARXEstimator
    from .base import NotFittedError
    from .bp import BPEstimator
    from .deploy import default_estimator
    from .kalman import KalmanRoadEstimator
    from .narx import NARXEstimator
    from .scaling import MinMaxScaler
    from .training import AdamResult, LMResult, adam, levenberg_marquardt
    from .window import WienerEstimator

_LAZY = {
    "ARXEstimator": ".arx",
    "BPEstimator": ".bp",
    "NARXEstimator": ".narx",
    "NotFittedError": ".base",
    "MinMaxScaler": ".scaling",
    "WienerEstimator": ".window",
    "KalmanRoadEstimator": ".kalman",
    "default_estimator": ".deploy",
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
    "MinMaxScaler",
    "NARXEstimator",
    "NotFittedError",
    "WienerEstimator",
    "adam",
    "default_estimator",
    "levenberg_marquardt",
]


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name], __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))
