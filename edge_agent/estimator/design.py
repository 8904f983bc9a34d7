"""The few filter designs the truck's chains are built from, without importing scipy.signal.

``import scipy.signal`` loads scipy's stats, optimize, sparse, spatial, interpolate and
integrate packages (about 700 modules, 77 MB resident), all for four designs made once when
an estimator is built. These functions make them with numpy in the very operations
scipy.signal performs (scipy 1.17: ``butter`` -> ``buttap``, ``lp2lp_zpk``,
``bilinear_zpk``, ``zpk2sos``; ``sosfilt_zi`` -> ``lfilter_zi``; ``bilinear``;
``windows.hann``), so the coefficients are scipy's to the last bit -
``tests/edge_agent/test_estimator_stages.py`` holds them equal to scipy.signal's. The
batch paths (replay, validation) filter in the compiled loops of ``kernels.py``, which
the tests hold equal to ``scipy.signal.sosfilt`` / ``lfilter``: the replay never imports
scipy.signal (a second of its start-up).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.polynomial import Polynomial


def butter2_lowpass_sos(cutoff_hz: float, sample_rate_hz: float) -> np.ndarray:
    """``scipy.signal.butter(2, cutoff_hz, fs=sample_rate_hz, output="sos")``: one section."""
    order = 2
    wn = 2 * cutoff_hz / sample_rate_hz
    if not 0 < wn < 1:
        raise ValueError(
            f"cutoff_hz must be between 0 and half the sample rate ({sample_rate_hz / 2} Hz), "
            f"got {cutoff_hz}"
        )
    m = np.arange(-order + 1, order, 2)
    p = -np.exp(1j * np.pi * m / (2 * order))  # analog prototype poles (buttap)
    z = np.array([])
    k = 1.0
    fs = 2.0
    warped = 2 * fs * np.tan(np.pi * wn / fs)
    z, p = warped * z, warped * p  # lp2lp_zpk
    k = k * warped ** (len(p) - len(z))
    fs2 = 2.0 * fs  # bilinear_zpk
    z_z = np.append((fs2 + z) / (fs2 - z), -np.ones(len(p) - len(z)))
    p_z = (fs2 + p) / (fs2 - p)
    k_z = k * np.real(np.prod(fs2 - z) / np.prod(fs2 - p))
    b = np.real(k_z * np.poly(z_z))  # zpk2sos of one conjugate pair
    a = np.real(np.poly(p_z))
    return np.concatenate([b, a])[None, :]


def sosfilt_zi(sos: np.ndarray) -> np.ndarray:
    """``scipy.signal.sosfilt_zi``: each section's state for a unit step at rest."""
    zi = np.empty((sos.shape[0], 2), dtype=sos.dtype)
    scale = 1.0
    for i in range(sos.shape[0]):
        b, a = sos[i, :3], sos[i, 3:]
        zi[i] = scale * _lfilter_zi(b, a)
        scale *= b.sum() / a.sum()
    return zi


def _lfilter_zi(b: np.ndarray, a: np.ndarray) -> np.ndarray:
    """``scipy.signal.lfilter_zi`` for a biquad (``len(a) == len(b) == 3``)."""
    if a[0] != 1.0:
        b, a = b / a[0], a / a[0]
    n = len(a)
    companion = np.zeros((n - 1, n - 1), dtype=a.dtype)
    companion[0] = -a[1:] / (1.0 * a[0])
    companion[1:, :-1] = np.eye(n - 2, dtype=a.dtype)
    i_minus_a = np.eye(n - 1) - companion.T
    return np.asarray(np.linalg.solve(i_minus_a, b[1:] - a[1:] * b[0]))


def bilinear(b: list[float], a: list[float], fs: float) -> tuple[np.ndarray, np.ndarray]:
    """``scipy.signal.bilinear``: an analog ``b(s)/a(s)`` to a digital filter at ``fs``."""
    fac = np.sqrt(fs * 2)
    zp1 = Polynomial((+1, 1)) / fac
    zm1 = Polynomial((-1, 1)) * fac
    n = max(len(a), len(b)) - 1
    num = sum(b_ * zp1 ** (n - q) * zm1**q for q, b_ in enumerate(b[::-1]))
    den = sum(a_ * zp1 ** (n - p) * zm1**p for p, a_ in enumerate(a[::-1]))
    assert isinstance(num, Polynomial) and isinstance(den, Polynomial)
    num_c, den_c = num.coef[::-1].copy(), den.coef[::-1].copy()
    return num_c / den_c[0], den_c / den_c[0]


def hann(m: int) -> np.ndarray:
    """``scipy.signal.windows.hann(m, sym=True)``."""
    if m <= 1:
        return np.ones(m)
    fac = np.linspace(-math.pi, math.pi, m, dtype=np.float64)
    w = np.zeros(m, dtype=np.float64)
    for k, coeff in enumerate((0.5, 1.0 - 0.5)):
        w += coeff * np.cos(k * fac)
    return w
