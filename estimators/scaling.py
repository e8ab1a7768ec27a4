"""Per-channel min-max scaling, as MATLAB's ``mapminmax`` (the preprocessing ``narxnet`` applies by default).

Hand-written rather than taken from scikit-learn: scikit-learn is not a dependency of this project, and the
estimator needs only three lines of arithmetic plus an exact save/load of its statistics.
"""

from __future__ import annotations

import numpy as np

__all__ = ["MinMaxScaler"]


class MinMaxScaler:
    """Map each column affinely so that its training minimum and maximum go to ``feature_range``.

    ``y = (x - data_min) * scale + low`` with ``scale = (high - low) / (data_max - data_min)``, exactly
    MATLAB's ``mapminmax`` with ``ymin=-1, ymax=1`` by default. A constant column (``data_max == data_min``)
    gets ``scale = 1`` and is shifted to the middle of the range, so it maps to ``(low + high) / 2`` instead
    of dividing by zero.

    Parameters
    ----------
    feature_range
        ``(low, high)`` of the scaled values.

    Attributes
    ----------
    data_min_, data_max_ : ndarray of shape (n_columns,)
        Column minimum and maximum of the fitted data, in the data's units.
    scale_, offset_ : ndarray of shape (n_columns,)
        ``y = x * scale_ + offset_``.
    """

    def __init__(self, feature_range: tuple[float, float] = (-1.0, 1.0)) -> None:
        self.feature_range = feature_range

    def fit(self, x: np.ndarray) -> MinMaxScaler:
        """Fit to ``x`` of shape ``(n_samples, n_columns)`` or ``(n_samples,)`` (one column)."""
        x = np.asarray(x, dtype=np.float64)
        x = x.reshape(len(x), -1)
        low, high = map(float, self.feature_range)
        if not low < high:
            raise ValueError(f"feature_range must have low < high, got {self.feature_range}")
        self.data_min_ = x.min(axis=0)
        self.data_max_ = x.max(axis=0)
        span = self.data_max_ - self.data_min_
        constant = span <= 0.0
        self.scale_ = np.where(constant, 1.0, (high - low) / np.where(constant, 1.0, span))
        mid = 0.5 * (low + high)
        self.offset_ = np.where(constant, mid - self.data_min_, low - self.data_min_ * self.scale_)
        return self

    def transform(self, x: np.ndarray) -> np.ndarray:
        """Scale ``x``; the last axis is the column axis (a one-column scaler broadcasts over any shape)."""
        return np.asarray(x, dtype=np.float64) * self.scale_ + self.offset_

    def inverse_transform(self, y: np.ndarray) -> np.ndarray:
        """Undo :meth:`transform`."""
        return (np.asarray(y, dtype=np.float64) - self.offset_) / self.scale_

    def get_state(self) -> dict[str, np.ndarray]:
        """Fitted statistics, for save files."""
        return {
            "data_min": self.data_min_,
            "data_max": self.data_max_,
            "scale": self.scale_,
            "offset": self.offset_,
        }

    @classmethod
    def from_state(
        cls, state: dict[str, np.ndarray], feature_range: tuple[float, float] = (-1.0, 1.0)
    ) -> MinMaxScaler:
        """Rebuild a fitted scaler from :meth:`get_state` output."""
        scaler = cls(feature_range)
        scaler.data_min_ = np.asarray(state["data_min"], dtype=np.float64)
        scaler.data_max_ = np.asarray(state["data_max"], dtype=np.float64)
        scaler.scale_ = np.asarray(state["scale"], dtype=np.float64)
        scaler.offset_ = np.asarray(state["offset"], dtype=np.float64)
        return scaler

    def __repr__(self) -> str:
        return f"MinMaxScaler(feature_range={self.feature_range})"
