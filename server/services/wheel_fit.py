"""The fleet's wheels against each other: a robust fixed-effects fit over road cells.

Pure numpy, no database (``server.services.fleet_calibration`` gathers the passes). A
*pass* is one wheel's mean μ over one road piece; a *cell* is one piece within one time
bucket and one surface state (docs/maps.md, "Cross-calibration of the fleet's wheels").
Each wheel ``u`` reads a cell's true μ ``m_c`` through its own affine response::

    y_i = a_u + g_u * m_c + e_i        (i: a pass of wheel u over cell c)

fitted by iteratively reweighted least squares with Huber weights (k = 1.345 robust
standard deviations, the scale from the residuals' MAD), alternating between the cells'
μ and the wheels' (a, g). The fit fixes only differences between wheels, so the answer
is put in the fleet's frame: the median wheel's gain is 1 and its bias at the fleet's
mean μ ``mu_ref`` is 0 (the median, so one drifting wheel does not move the reference).
A wheel's *bias* is its reading minus the fleet's at ``mu_ref``: ``a_u + (g_u - 1) mu_ref``.
Confidence intervals are percentiles of a bootstrap over cells (resampled with
replacement, refitted), so they carry the cells' own uncertainty.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

HUBER_K = 1.345
"""Huber's tuning constant (95 % efficiency under normal errors), in robust std devs."""
MAD_TO_SIGMA = 1.4826
MIN_SCALE_MU = 1e-3
"""Floor of the residuals' robust scale (μ), so exact data do not divide by zero."""
MIN_GAIN_SPREAD_MU = 0.05
"""A wheel's gain is fitted only when the cells it read spread at least this much (std of
μ); on one surface a gain cannot be told from a bias, and the gain stays 1."""
ITERATIONS = 200
TOLERANCE_MU = 1e-6
BOOTSTRAP_ITERATIONS = 8
"""Iterations of a bootstrap refit started from the full fit (it moves little)."""


@dataclass(frozen=True)
class Passes:
    """The passes to fit: for pass ``i``, its cell, its wheel and its mean μ."""

    cell: NDArray[np.intp]
    unit: NDArray[np.intp]
    mu: NDArray[np.float64]
    n_units: int

    @property
    def n_cells(self) -> int:
        return int(self.cell.max()) + 1 if self.cell.size else 0


@dataclass(frozen=True)
class Fit:
    """Per wheel: bias at ``mu_ref`` (μ), gain, whether the gain was fitted; the cells' μ."""

    bias_mu: NDArray[np.float64]
    gain: NDArray[np.float64]
    gain_fitted: NDArray[np.bool_]
    cell_mu: NDArray[np.float64]
    mu_ref: float
    scale_mu: float
    """the residuals' robust standard deviation (μ) at convergence"""

    @property
    def offset_mu(self) -> NDArray[np.float64]:
        """The intercept ``a_u`` of each wheel's response ``y = a + g m``."""
        return self.bias_mu - (self.gain - 1.0) * self.mu_ref


def huber_weights(r: NDArray[np.float64], scale: float, k: float = HUBER_K) -> NDArray[np.float64]:
    """IRLS weights of the Huber loss: 1 inside ``k * scale``, ``k * scale / |r|`` outside."""
    a = np.abs(r) / scale
    return np.where(a <= k, 1.0, k / np.maximum(a, 1e-12))


def _robust_scale(r: NDArray[np.float64]) -> float:
    return max(float(MAD_TO_SIGMA * np.median(np.abs(r - np.median(r)))), MIN_SCALE_MU)


def _cell_step(
    p: Passes, w: NDArray[np.float64], a: NDArray[np.float64], g: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Each cell's μ given the wheels: weighted LS of ``(y - a) / g``."""
    gu = g[p.unit]
    num = np.bincount(p.cell, w * gu * (p.mu - a[p.unit]), minlength=p.n_cells)
    den = np.bincount(p.cell, w * gu * gu, minlength=p.n_cells)
    return num / np.maximum(den, 1e-12)


def _unit_step(
    p: Passes, w: NDArray[np.float64], m: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.bool_]]:
    """Each wheel's (a, g) given the cells: weighted LS of ``y`` on ``[1, m]``."""
    x = m[p.cell]
    k = p.n_units
    sw = np.bincount(p.unit, w, minlength=k)
    sx = np.bincount(p.unit, w * x, minlength=k)
    sy = np.bincount(p.unit, w * p.mu, minlength=k)
    sxx = np.bincount(p.unit, w * x * x, minlength=k)
    sxy = np.bincount(p.unit, w * x * p.mu, minlength=k)
    sw_safe = np.maximum(sw, 1e-12)
    mx, my = sx / sw_safe, sy / sw_safe
    vxx = sxx / sw_safe - mx * mx
    cxy = sxy / sw_safe - mx * my
    fitted = vxx >= MIN_GAIN_SPREAD_MU**2
    g = np.where(fitted, cxy / np.maximum(vxx, 1e-12), 1.0)
    a = my - g * mx
    return a, g, fitted


def fit(
    p: Passes,
    weights: NDArray[np.float64] | None = None,
    start: Fit | None = None,
    iterations: int = ITERATIONS,
) -> Fit:
    """The robust fixed-effects fit; ``weights`` multiply the Huber weights (a bootstrap's
    resampling counts); ``start`` is a fit to start from (the bootstrap's warm start)."""
    if not p.mu.size:
        raise ValueError("no passes to fit")
    base_w = np.ones(p.mu.size) if weights is None else weights
    a = np.zeros(p.n_units) if start is None else start.offset_mu.copy()
    g = np.ones(p.n_units) if start is None else start.gain.copy()
    w = base_w.copy()
    m = _cell_step(p, w, a, g)
    scale = MIN_SCALE_MU
    fitted = np.zeros(p.n_units, dtype=bool)
    for _ in range(iterations):
        r = p.mu - a[p.unit] - g[p.unit] * m[p.cell]
        scale = _robust_scale(r[base_w > 0])
        w = base_w * huber_weights(r, scale)
        a_new, g_new, fitted = _unit_step(p, w, m)
        m_new = _cell_step(p, w, a_new, g_new)
        change = max(float(np.max(np.abs(a_new - a))), float(np.max(np.abs(m_new - m))))
        a, g, m = a_new, g_new, m_new
        if change < TOLERANCE_MU:
            break
    return _fleet_frame(p, base_w, a, g, m, fitted, scale)


def _fleet_frame(
    p: Passes,
    base_w: NDArray[np.float64],
    a: NDArray[np.float64],
    g: NDArray[np.float64],
    m: NDArray[np.float64],
    fitted: NDArray[np.bool_],
    scale: float,
) -> Fit:
    """Fix the gauge: the median wheel's gain is 1 and its bias at the fleet's mean μ 0.

    The map ``m -> alpha m + beta`` leaves the fit unchanged with ``g -> g / alpha`` and
    ``a -> a - g beta / alpha``; alpha is the median gain, beta makes the median bias
    zero. The median, not the mean: one drifting wheel must not drag the reference.
    """
    present = np.bincount(p.unit, base_w, minlength=p.n_units) > 0
    alpha = float(np.median(g[present]))
    g2 = g / alpha
    used = np.bincount(p.cell, base_w, minlength=p.n_cells) > 0
    mu_ref_old = float(np.average(m[p.cell], weights=base_w))
    beta = float(np.median((a + (g2 - 1.0) * alpha * mu_ref_old)[present]))
    a2 = a - g2 * beta
    m2 = np.where(used, alpha * m + beta, np.nan)
    mu_ref = alpha * mu_ref_old + beta
    bias = a2 + (g2 - 1.0) * mu_ref
    return Fit(bias, g2, fitted, m2, mu_ref, scale)


def bootstrap(
    p: Passes, replicates: int, rng: np.random.Generator, start: Fit | None = None
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Bias and gain of every wheel in ``replicates`` refits on cells drawn with
    replacement (rows: replicates; NaN where a replicate drew none of a wheel's cells)."""
    biases = np.full((replicates, p.n_units), np.nan)
    gains = np.full((replicates, p.n_units), np.nan)
    for b in range(replicates):
        counts = np.bincount(rng.integers(0, p.n_cells, p.n_cells), minlength=p.n_cells)
        w = counts[p.cell].astype(float)
        present = np.bincount(p.unit, w, minlength=p.n_units) > 0
        if not present.any():
            continue
        f = fit(p, w, start, BOOTSTRAP_ITERATIONS if start is not None else ITERATIONS)
        biases[b, present] = f.bias_mu[present]
        gains[b, present] = f.gain[present]
    return biases, gains
