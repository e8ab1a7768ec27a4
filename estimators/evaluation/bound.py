"""The physical limit of road estimation from body signals (``docs/protocols.md``).

For a linear vehicle on a Gaussian road with white sensor noise, the best possible (non-causal, linear = MMSE)
estimate of the front-left road from the chosen channels follows frequency by frequency from the transfer matrix
``H(f)`` (road tracks → channels, rear corners delayed by wheelbase/v), the track cross-spectral matrix ``S_q``
(ISO PSD and left/right coherency) and the noise PSD ``S_n``::

    S_e(f) = S_LL − S_Ly S_yy⁻¹ S_yL,    S_yy = H S_q Hᴴ + S_n

With the reference filtered by ``W(f)`` (the 30 m distance high-pass, or 1 for the full band),
``R_max² = 1 − ∫ |W|² S_e df / ∫ |W|² S_LL df`` (for the MMSE estimate, R² = 1 − MSE / variance).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from estimators.band import REFERENCE_CUTOFF_M, reference_power_gain
from road_env.road import DEFAULT_BAND, validate_band
from road_env.road.iso8608 import as_gd_n0
from road_env.spectral import channel_rms, frequency_grid, track_cross_spectrum, track_response
from road_env.validation import kmh_to_m_s
from road_env.vehicle import FullCarParams, HalfCarParams, QuarterCarParams, build_model, state_space

__all__ = ["Bound", "physical_limit"]


@dataclass(frozen=True)
class Bound:
    """``R_max`` and the spectra it came from (f [Hz], error and reference PSDs [m²/Hz], weight)."""

    R_max: float
    f: np.ndarray
    S_error: np.ndarray
    S_ref: np.ndarray
    weight: np.ndarray

    @property
    def nrmse_min(self) -> float:
        """Smallest achievable RMSE / std(reference): √(1 − R_max²)."""
        return float(np.sqrt(max(0.0, 1.0 - self.R_max**2)))


def physical_limit(
    channels: Sequence[str] = ("heave_acc", "pitch_acc"),
    *,
    model: str = "full",
    vehicle: FullCarParams | HalfCarParams | QuarterCarParams | None = None,
    speed_kmh: float = 60.0,
    road_class: str | float = "B",
    noise: float = 0.0,
    dt: float = 0.01,
    band: Sequence[float] = DEFAULT_BAND,
    cutoff_wavelength_m: float | None = REFERENCE_CUTOFF_M,
    n_freq: int = 4000,
    passes: int = 2,
) -> Bound:
    """Best possible linear estimate of the front-left road from ``channels`` (non-causal, infinite record).

    Parameters
    ----------
    channels : sequence of str
        Sensor channels (``"speed"`` carries no road information and is ignored).
    model : {"full", "half", "quarter"}
        The car model; ``vehicle`` its parameters (default: the paper's car).
    speed_kmh : float
        Speed [km/h].
    road_class : str or float
        ISO class or Gd(n0) [m³].
    noise : float
        White sensor-noise std as a fraction of each channel's RMS (as in the simulation), sampled at ``dt``
        [s], i.e. one-sided PSD 2σ²·dt up to the Nyquist frequency 1/(2 dt).
    band : (float, float)
        Road band [cycles/m].
    cutoff_wavelength_m : float or None
        Reference high-pass wavelength [m] (30 m by default; ``None`` = full band).
    n_freq : int
        Frequency grid points.
    passes : {1, 2}
        2: the reference filter applied forward and backward (P3 scoring); 1: forward only (P2's causal band
        score, :func:`estimators.evaluation.metrics.score_record` with ``causal=True``).

    Returns
    -------
    Bound
        ``R_max`` and the spectra it came from.

    Notes
    -----
    Road content above the sensors' Nyquist frequency cannot be estimated and counts as error.
    """
    if speed_kmh <= 0 or not np.isfinite(speed_kmh):
        raise ValueError(f"speed_kmh must be a finite number > 0 [km/h], got {speed_kmh!r}")
    if noise < 0 or not np.isfinite(noise):
        raise ValueError(f"noise must be a finite fraction >= 0, got {noise!r}")
    if dt <= 0 or not np.isfinite(dt):
        raise ValueError(f"dt must be a finite number > 0 [s], got {dt!r}")
    band = validate_band(band)
    gd = as_gd_n0(road_class)
    car = build_model(model, vehicle)
    chans = tuple(c for c in channels if c != "speed")
    if not chans:
        raise ValueError("physical_limit needs at least one channel other than 'speed'")
    v = kmh_to_m_s(speed_kmh)
    ss = state_space(car, chans)
    f = frequency_grid(v, band, n_freq)
    n_tracks = 2 if car.name == "full" else 1
    H = track_response(ss, f, v)  # (n_f, n_y, n_t)
    Sq = track_cross_spectrum(f, gd, v, n_tracks, car.track or 1.0, band)  # (n_f, n_t, n_t)
    sigma = noise * channel_rms(car, chans, gd, v, band)
    Sn = np.diag(2.0 * sigma**2 * dt)
    Syy = H @ Sq @ np.conj(np.swapaxes(H, 1, 2)) + Sn
    SyL = H @ Sq[:, :, 0:1]  # (n_f, n_y, 1)
    S_LL = Sq[:, 0, 0]
    # Tiny relative ridge keeps S_yy invertible without noise where channels are (numerically) dependent.
    ridge = 1e-12 * np.trace(Syy, axis1=1, axis2=2).real[:, None, None] * np.eye(len(chans))
    gain = np.linalg.solve(Syy + ridge, SyL)
    explained = np.einsum("fyo,fyo->f", np.conj(SyL), gain).real
    S_e = np.clip(S_LL - explained, 0.0, None)
    S_e = np.where(f > 0.5 / dt, S_LL, S_e)
    w = reference_power_gain(f / v, cutoff_wavelength_m, passes)
    ratio = np.trapezoid(w * S_e, f) / np.trapezoid(w * S_LL, f)
    return Bound(R_max=float(np.sqrt(max(0.0, 1.0 - ratio))), f=f, S_error=S_e, S_ref=S_LL, weight=w)
