"""Road estimators, one per module, all following :class:`~estimators.models.base.RoadEstimator`, and the one
registry of the kinds a file or the command line can name.

====================  ==================================================================================
kind                  model
====================  ==================================================================================
``wiener``            :class:`~estimators.models.wiener.WienerEstimator` — long-window linear filter (the
                      shipped default)
``kalman``            :class:`~estimators.models.kalman.KalmanRoadEstimator` — model-based filter / smoother
``narx``              :class:`~estimators.models.narx.NARXEstimator` — the paper's NARX network
``bp``                :class:`~estimators.models.bp.BPEstimator` — static MLP baseline
``arx``               :class:`~estimators.models.arx.ARXEstimator` — linear ARX baseline
``neural``            :class:`~estimators.models.neural_residual.NeuralResidualEstimator` — the linear
                      filter plus a causal TCN residual (deployable on the nonlinear car)
``bank``              :class:`~estimators.models.wiener_bank.WienerBankEstimator` — linear filters
                      scheduled by the running RMS of the accelerations (baseline)
====================  ==================================================================================

Models are imported lazily (``import estimators.models`` does not import torch).

>>> sorted(KINDS)
['arx', 'bank', 'bp', 'kalman', 'narx', 'neural', 'wiener']
>>> estimator_class("wiener").__name__
'WienerEstimator'
"""

from __future__ import annotations

import importlib
import os
from typing import Any

__all__ = ["KINDS", "available_kinds", "estimator_class", "kind_of", "load_estimator"]

#: Registered estimator kinds: short name -> (module, class name). The one list of kinds.
KINDS: dict[str, tuple[str, str]] = {
    "wiener": ("estimators.models.wiener", "WienerEstimator"),
    "kalman": ("estimators.models.kalman", "KalmanRoadEstimator"),
    "narx": ("estimators.models.narx", "NARXEstimator"),
    "bp": ("estimators.models.bp", "BPEstimator"),
    "arx": ("estimators.models.arx", "ARXEstimator"),
    "neural": ("estimators.models.neural_residual", "NeuralResidualEstimator"),
    "bank": ("estimators.models.wiener_bank", "WienerBankEstimator"),
}


def available_kinds() -> list[str]:
    """The registered kind names."""
    return list(KINDS)


def estimator_class(kind: str) -> type:
    """The estimator class registered as ``kind`` (a short name or the class name)."""
    for name, (module, cls) in KINDS.items():
        if kind in (name, cls):
            return getattr(importlib.import_module(module), cls)
    raise ValueError(f"unknown estimator kind {kind!r}; choose one of {available_kinds()}")


def kind_of(cls_name: str) -> str | None:
    """The registered short name of an estimator class name (None if it is not registered)."""
    return next((name for name, (_, cls) in KINDS.items() if cls == cls_name), None)


def load_estimator(path: str | os.PathLike[str]) -> Any:
    """Load any saved estimator, dispatching on the kind stored in the file.

    Raises ``FileNotFoundError`` if the file does not exist and ``ValueError`` (one line, naming the file) if
    it is not a valid estimator file or holds a kind this road_env cannot load.
    """
    from .io import checkpoint_kind

    stored = checkpoint_kind(path)
    if kind_of(stored) is None:
        raise ValueError(
            f"{path} holds a {stored!r}, which cannot be loaded from a file; loadable kinds: "
            f"{sorted(cls for _, cls in KINDS.values())}"
        )
    return estimator_class(stored).load(path)
