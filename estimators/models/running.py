"""Causal running statistics shared by the amplitude-scheduled estimators and their streaming forms: the
bias-corrected exponential running mean and RMS, the hat weights of a bank of bins, and the feature settings
of :class:`~estimators.models.neural_residual.NeuralResidualEstimator`.

Batch (``predict``) forms: :mod:`estimators.models.wiener_bank`, :mod:`estimators.models.neural_residual`;
step-by-step forms: :mod:`estimators.streaming.bank`, :mod:`estimators.streaming.tcn`.
"""

from __future__ import annotations

import numpy as np
import scipy.signal

__all__ = ["FEATURE_CLIP", "RMS_FLOOR", "SHAPE_TAU_FACTOR", "blend_weights", "running_mean", "running_rms"]

#: The residual's normalised features are clipped to ±FEATURE_CLIP.
FEATURE_CLIP = 8.0
#: The residual's running skewness / kurtosis average over SHAPE_TAU_FACTOR · rms_tau_s.
SHAPE_TAU_FACTOR = 5.0
#: Floor added to a running RMS [channel units], so that its log and the ratios by it stay finite.
RMS_FLOOR = 1e-9


def running_mean(x: np.ndarray, a: float) -> np.ndarray:
    """Causal running mean along the last axis: the bias-corrected exponential mean (factor ``a``), started at
    the first sample."""
    m = scipy.signal.lfilter([1.0 - a], [1.0, -a], x, axis=-1)
    return m / (1.0 - a ** np.arange(1, x.shape[-1] + 1))


def running_rms(x: np.ndarray, a: float) -> np.ndarray:
    """Causal running RMS along the last axis: :func:`running_mean` of ``x²``, plus :data:`RMS_FLOOR`."""
    return np.sqrt(running_mean(x * x, a)) + RMS_FLOOR


def blend_weights(log_rms: np.ndarray, centers: np.ndarray) -> np.ndarray:
    """Piecewise-linear (hat) weights of each bin at ``log_rms`` (..., ) -> (..., n_bins); constant outside."""
    eye = np.eye(len(centers))
    return np.stack([np.interp(log_rms, centers, eye[b]) for b in range(len(centers))], axis=-1)
