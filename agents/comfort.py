"""ISO 2631-1:1997 Annex A frequency weighting Wk (vertical whole-body vibration) and ride metrics.

Wk is the product of (A.2) band limiting — a 2nd-order Butterworth high-pass at f1 = 0.4 Hz and low-pass at
f2 = 100 Hz — (A.3) the acceleration–velocity transition ``(1 + s/ω3) / (1 + s/(Q4 ω4) + (s/ω4)²)`` with
f3 = f4 = 12.5 Hz, Q4 = 0.63, and (A.4) the upward step ``(1 + s/(Q5 ω5) + (s/ω5)²) / (1 + s/(Q6 ω6) +
(s/ω6)²) · (ω5/ω6)²`` with f5 = 2.37 Hz, Q5 = 0.91, f6 = 3.35 Hz, Q6 = 0.91. The digital filter is the bilinear
transform (:func:`scipy.signal.bilinear_zpk`) of that analog cascade, each section prewarped at its own corner
frequency where it lies below Nyquist; the 100 Hz low-pass is dropped when Nyquist ≤ 100 Hz (at the env's
100 Hz sample rate everything above 50 Hz is gone anyway). Against the standard's Table 3 (1 Hz: 0.482,
6.3 Hz: 1.054, 16 Hz: 0.768) the analog response matches to < 1 %, the 100 Hz digital one to a few % below
10 Hz (see the tests).

:class:`WkFilter` runs the digital filter one sample at a time (the online reward of the tasks);
:func:`wk_state_space` is the analog weighting as a state-space system (the LQ designs).
"""

from __future__ import annotations

import numpy as np
import scipy.linalg
import scipy.signal

__all__ = [
    "TRAVEL_LIMIT_M",
    "WK_TABLE",
    "WkFilter",
    "wk_analog_gain",
    "wk_analog_tf",
    "wk_filter",
    "wk_gain",
    "wk_rms",
    "wk_state_space",
]

#: Suspension travel limit (bump / rebound stop) used to count limit hits [m].
TRAVEL_LIMIT_M = 0.08
#: ISO 2631-1 Table 3, Wk weighting factors (frequency [Hz] → factor).
WK_TABLE = {
    0.5: 0.418,
    1.0: 0.482,
    2.0: 0.531,
    4.0: 0.967,
    5.0: 1.039,
    6.3: 1.054,
    8.0: 1.036,
    10.0: 0.988,
    16.0: 0.768,
}

_F1, _F2, _F3, _F4, _Q4, _F5, _Q5, _F6, _Q6 = 0.4, 100.0, 12.5, 12.5, 0.63, 2.37, 0.91, 3.35, 0.91


def _sections(include_lowpass: bool = True) -> list[tuple[np.ndarray, np.ndarray, float]]:
    """Analog (b, a, prewarp frequency [Hz]) of each Wk section, polynomials in s."""
    w1, w2, w3, w4, w5, w6 = (2 * np.pi * f for f in (_F1, _F2, _F3, _F4, _F5, _F6))
    q = 1 / np.sqrt(2)
    secs = [(np.array([1.0, 0.0, 0.0]), np.array([1.0, w1 / q, w1**2]), _F1)]  # high-pass
    if include_lowpass:
        secs.append((np.array([w2**2]), np.array([1.0, w2 / q, w2**2]), _F2))
    secs.append((np.array([1 / w3, 1.0]), np.array([1 / w4**2, 1 / (_Q4 * w4), 1.0]), _F4))
    secs.append(
        (
            np.array([1 / w5**2, 1 / (_Q5 * w5), 1.0]) * (w5 / w6) ** 2,
            np.array([1 / w6**2, 1 / (_Q6 * w6), 1.0]),
            _F6,
        )
    )
    return secs


def wk_analog_tf(include_lowpass: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """(numerator, denominator) of the analog Wk weighting, polynomials in s (the sections multiplied)."""
    num, den = np.array([1.0]), np.array([1.0])
    for b, a, _ in _sections(include_lowpass):
        num, den = np.polymul(num, b), np.polymul(den, a)
    return num, den


def wk_analog_gain(f: np.ndarray) -> np.ndarray:
    """|Wk(j2πf)| of the analog weighting."""
    s = 2j * np.pi * np.asarray(f, dtype=np.float64)
    num, den = wk_analog_tf()
    return np.abs(np.polyval(num, s) / np.polyval(den, s))


def wk_filter(fs: float) -> np.ndarray:
    """Second-order sections of the digital Wk filter at sample rate ``fs`` [Hz]."""
    sos = []
    for b, a, fp in _sections(include_lowpass=fs / 2 > _F2):
        z, p, k = scipy.signal.tf2zpk(b, a)
        if fp < fs / 2:  # prewarp: the digital gain equals the analog one at fp
            wp = 2 * np.pi * fp
            scale = wp / (2 * fs * np.tan(wp / (2 * fs)))
            # bilinear with the substitution s -> scale * s keeps the response exact at fp
            z, p = z / scale, p / scale
            k = k * scale ** (len(z) - len(p))
        zd, pd, kd = scipy.signal.bilinear_zpk(z, p, k, fs)
        sos.append(scipy.signal.zpk2sos(zd, pd, kd))
    return np.vstack(sos)


def wk_gain(f: np.ndarray, fs: float) -> np.ndarray:
    """|Wk| of the digital filter at frequencies ``f`` [Hz]."""
    _, h = scipy.signal.sosfreqz(wk_filter(fs), worN=np.asarray(f, dtype=np.float64), fs=fs)
    return np.abs(h)


def wk_rms(acc: np.ndarray, dt: float, warmup_s: float = 0.0) -> float:
    """Wk-weighted RMS of a vertical acceleration record [m/s²] (filtered from rest, first ``warmup_s`` dropped)."""
    y = scipy.signal.sosfilt(wk_filter(1.0 / dt), np.asarray(acc, dtype=np.float64))
    k0 = round(warmup_s / dt)
    return float(np.sqrt(np.mean(y[k0:] ** 2)))


def wk_state_space() -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(A, B, C, D) of the analog Wk weighting without its 100 Hz low-pass (input m/s², output m/s²)."""
    return scipy.signal.tf2ss(*wk_analog_tf(include_lowpass=False))


class WkFilter:
    """The digital Wk filter at sample rate ``fs`` [Hz] as a state-space system stepped one sample at a time:
    ``w = C s + D a``, ``s' = A s + B a``, from rest after :meth:`reset`.

    The state is kept divided by its stationary RMS for white unit input (the filter's controllability
    Gramian), so that :attr:`state` is of order one (an observation for an agent).
    """

    def __init__(self, fs: float) -> None:
        a, b, c, d = scipy.signal.zpk2ss(*scipy.signal.sos2zpk(wk_filter(fs)))
        # scipy.signal has no stateful single-sample filter; one small mat-vec per step is cheapest.
        gram = scipy.linalg.solve_discrete_lyapunov(a, b @ b.T)
        sigma = np.sqrt(np.maximum(np.diag(gram), 1e-30))
        # normalised coordinates s_n = s / σ: A_n = S⁻¹ A S, B_n = S⁻¹ B, C_n = C S
        self._A = a * sigma[None, :] / sigma[:, None]
        self._B = b[:, 0] / sigma
        self._C = c[0] * sigma
        self._D = float(d[0, 0])
        self.state = np.zeros(len(sigma))

    @property
    def n_states(self) -> int:
        return len(self.state)

    def reset(self) -> None:
        self.state = np.zeros_like(self.state)

    def step(self, acc: float) -> float:
        """The weighted acceleration [m/s²] of the input ``acc`` [m/s²] at this sample; advances the state."""
        w = float(self._C @ self.state) + self._D * acc
        self.state = self._A @ self.state + self._B * acc
        return w
