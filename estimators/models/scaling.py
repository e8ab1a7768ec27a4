"""The per-channel scaling to [−1, 1] of the neural tapped-delay estimators' inputs and target (MATLAB's
``mapminmax``: a scikit-learn ``MinMaxScaler``), applied to arrays of any shape, and its checkpoint state.

Shared by the estimators (:mod:`estimators.models.neural`, :mod:`estimators.models.narx`) and their streaming
form (:class:`~estimators.streaming.recursive.MLPStepper`).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from sklearn.preprocessing import MinMaxScaler

__all__ = ["SCALER_STATE", "fit_scaler", "scale", "scaler_from_state", "scaler_state", "unscale"]

#: Names of the arrays of a fitted scaler in a checkpoint.
SCALER_STATE = ("data_min", "data_max", "scale", "offset")


def scale(scaler: MinMaxScaler, x: Any) -> np.ndarray:
    """``scaler.transform`` for any shape whose last axis (or a scalar column) is the column axis."""
    return np.asarray(x, dtype=np.float64) * scaler.scale_ + scaler.min_


def unscale(scaler: MinMaxScaler, x: Any) -> np.ndarray:
    """``scaler.inverse_transform`` for any shape (see :func:`scale`)."""
    return (np.asarray(x, dtype=np.float64) - scaler.min_) / scaler.scale_


def fit_scaler(x: np.ndarray) -> MinMaxScaler:
    """A scaler of each column of ``x`` (first axis: samples) to [−1, 1]."""
    return MinMaxScaler(feature_range=(-1.0, 1.0)).fit(np.asarray(x, np.float64).reshape(len(x), -1))


def scaler_state(scaler: MinMaxScaler) -> dict[str, np.ndarray]:
    """The arrays that define a fitted scaler, named as :data:`SCALER_STATE` (for a checkpoint)."""
    return {
        "data_min": scaler.data_min_,
        "data_max": scaler.data_max_,
        "scale": scaler.scale_,
        "offset": scaler.min_,
    }


def scaler_from_state(state: dict[str, np.ndarray]) -> MinMaxScaler:
    """The fitted scaler of :func:`scaler_state`'s arrays."""
    scaler = MinMaxScaler(feature_range=(-1.0, 1.0))
    scaler.data_min_ = np.asarray(state["data_min"], np.float64)
    scaler.data_max_ = np.asarray(state["data_max"], np.float64)
    scaler.data_range_ = scaler.data_max_ - scaler.data_min_
    scaler.scale_ = np.asarray(state["scale"], np.float64)
    scaler.min_ = np.asarray(state["offset"], np.float64)
    scaler.n_features_in_ = scaler.scale_.shape[0]
    scaler.n_samples_seen_ = 0
    return scaler
