"""Fitting a truck's calibration from one labelled run (the lab side of calibration).

``edge-agent calibrate RUN --labels LABELS.csv --out CAL.json`` runs :func:`calibrate_run`;
the result is a :class:`edge_agent.calibration.Calibration`, the file the truck loads.
The fit absorbs the load cell's sign, offset and gain error, an error in the static
vertical load, the lateral accelerometer's share of the force (and so a reversed
mounting), and each method's own scale, so nothing is tuned to one truck.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from edge_agent.calibration import Calibration, CalibrationError, MethodCalibration
from edge_agent.estimator import METHODS, EstimatorConfig, make_estimator
from edge_agent.estimator.factory import FALLBACK
from edge_agent.estimator.lowpass import ButterworthLowpass
from edge_agent.estimator.vibration import VibrationLevel
from edge_agent.estimator.window import MovingWeightedSum
from edge_agent.runlog import open_run
from edge_agent.runlog.labels import Label, read_labels


class TruckFactsLike(Protocol):
    """What the fit needs from meta.json (``edge_agent.runlog.RunMeta`` has it)."""

    @property
    def sample_rate_hz(self) -> float: ...

    @property
    def vertical_load_n(self) -> float: ...


EDGE_S = 0.75
"""Seconds trimmed at both ends of each label so transitions do not enter the fit."""

SETTLE_S = 3.0
"""Seconds at the start of the run left out while the adaptive filters converge."""

LATERAL_SLOW_HZ = 1.0
LATERAL_MIN_STD_MS2 = 0.3
"""The lateral gain is fitted only if the labelled samples hold this much steering;
otherwise it starts at 0 and the canceller learns it on the road."""

BQMF_K_GRID = (-20.0, -3.0, -1.5, -1.0, -0.6, -0.4, -0.2, -0.1, 0.0)


@dataclass(frozen=True)
class CalibrationSignals:
    """The calibration run's samples (float arrays of one length; NaN = missing)."""

    t: np.ndarray
    force_lat_n: np.ndarray
    acc_vert_ms2: np.ndarray
    acc_lat_ms2: np.ndarray
    acc_long_ms2: np.ndarray


def label_track(t: np.ndarray, labels: list[Label], edge_s: float = EDGE_S) -> np.ndarray:
    """mu label per sample (NaN outside the labels and within ``edge_s`` of their ends)."""
    mu = np.full(t.size, np.nan)
    for lab in labels:
        inside = (t >= lab.t_start + edge_s) & (t <= lab.t_end - edge_s)
        mu[inside] = lab.mu
    return mu


def _lstsq(cols: list[np.ndarray], y: np.ndarray) -> np.ndarray:
    sol, *_ = np.linalg.lstsq(np.column_stack(cols), y, rcond=None)
    return np.asarray(sol)


def _affine(raw: np.ndarray, target: np.ndarray) -> tuple[float, float, float]:
    """The correction ``target ~ gain * raw + offset``; (gain, offset, residual std).

    Fitted the classical-calibration way round: ``raw ~ g target + o`` by least squares
    (the noise is in the estimate, the labels are exact), then inverted, gain = 1/g.
    Regressing the labels on the noisy estimate instead would shrink the gain by the
    estimate's noise share (regression dilution) and bias high mu low on rough roads.
    """
    ok = np.isfinite(raw) & np.isfinite(target)
    if np.ptp(target[ok]) > 0.05:
        slope, _ = _lstsq([target[ok], np.ones(int(ok.sum()))], raw[ok])
        gain = float(np.clip(1.0 / slope if slope > 0 else 2.0, 0.5, 2.0))
    else:  # one friction level only: a pure offset
        gain = 1.0
    offset = float(np.mean(target[ok] - gain * raw[ok]))
    resid = target[ok] - (gain * raw[ok] + offset)
    return gain, offset, float(np.std(resid))


def _window_noise(
    corrected: np.ndarray, target: np.ndarray, use: np.ndarray, windows: list[int], mu_r: float
) -> list[float]:
    """Per detector window: the noise of the window mean at mu_r, relative to mu_r.

    The window mean's RMS error on each labelled level (the level's bias included) is
    taken as affine in mu, an additive part plus the share that scales with mu (eq. 2.2),
    and read at the detector's restricted level mu_r; with one level, relative to it.
    """
    levels = np.unique(target[use])
    rel = []
    for n in windows:
        err = MovingWeightedSum(np.full(n, 1.0 / n)).run(corrected) - target
        if levels.size >= 2:
            rms = [float(np.sqrt(np.mean(err[use & (target == lv)] ** 2))) for lv in levels]
            slope, icpt = np.polyfit(levels, rms, 1)
            rel.append(float(icpt + slope * mu_r) / mu_r)
        else:
            rel.append(float(np.std(err[use] / np.maximum(target[use], 0.1))))
    return rel


def fit_calibration(
    sig: CalibrationSignals,
    labels: list[Label],
    meta: TruckFactsLike,
    truck_id: str = "",
    config: EstimatorConfig | None = None,
    methods: tuple[str, ...] = METHODS,
) -> Calibration:
    """Fit the truck's calibration from one labelled run (pure; see module docstring).

    ``methods``: the chains to fit step 5 for (all by default; the randomized validation
    fits only the one it replays, plus the fallback).

    1. Force, vertical and lateral acceleration through the chain's 5 Hz low-pass.
    2. Least squares on the labelled samples: ``f = alpha mu + beta + k x +
       sum_l c_l mu u(n-l)`` (the vibration's share scales with mu, eq. 2.2); gives
       eq. 2.15's ``a = -1/alpha``, ``b = -beta`` and the lateral gain ``k/alpha``.
    3. The cross-correlation scale on the highest-friction label (§2.8: on asphalt).
    4. The BQMF bias K from a grid, the one whose output follows the labels best.
    5. Each method's chain over the run (and the ``lms``/``xcorr`` chains' BQMF fallback,
       entry ``fallback``); its affine correction, noise sigma and, per detector window,
       the window mean's RMS error at the detector's level mu_r, interpolated between the
       labelled levels (affine in mu) and relative to mu_r.
    """

    cfg = config or EstimatorConfig()
    rate = float(meta.sample_rate_hz)
    target = label_track(sig.t, labels)
    settle = sig.t >= sig.t[0] + SETTLE_S
    use = np.isfinite(target) & settle & np.isfinite(sig.force_lat_n)
    use &= np.isfinite(sig.acc_vert_ms2) & np.isfinite(sig.acc_lat_ms2)
    if np.count_nonzero(use) < rate * 2:
        raise CalibrationError(
            f"labels cover only {np.count_nonzero(use) / rate:.1f} s of usable samples "
            f"(need >= 2 s after the first {SETTLE_S:g} s, {EDGE_S:g} s in from each label end)"
        )

    def lp(x: np.ndarray) -> np.ndarray:
        filled = np.where(np.isfinite(x), x, 0.0)
        return ButterworthLowpass(5.0, rate).run(filled)

    d, u, x = lp(sig.force_lat_n), lp(sig.acc_vert_ms2), lp(sig.acc_lat_ms2)
    # steering lives below ~1 Hz; the lateral axis also sees some vertical vibration
    x_slow = ButterworthLowpass(LATERAL_SLOW_HZ, rate).run(np.where(np.isfinite(x), x, 0.0))
    mu_l = np.where(use, target, 0.0)
    lags = [np.concatenate([np.full(k, u[0]), u[: u.size - k]]) for k in range(8)]
    two_levels = np.ptp(target[use]) > 0.05
    steering = float(np.std(x_slow[use])) >= LATERAL_MIN_STD_MS2
    cols = [mu_l[use]] + [mu_l[use] * lag[use] for lag in lags]
    if two_levels:
        cols.append(np.ones(int(use.sum())))
    if steering:
        cols.append(x_slow[use])
    sol = _lstsq(cols, d[use])
    alpha = float(sol[0])
    beta = float(sol[9]) if two_levels else 0.0
    k_lat = float(sol[-1]) if steering else 0.0
    if abs(alpha) < 1e-6 * max(float(meta.vertical_load_n), 1.0):
        raise CalibrationError("the force does not follow the labelled friction (alpha ~ 0)")
    a, b = -1.0 / alpha, -beta
    lateral_gain = k_lat / alpha  # mu per m/s^2; 0 when the run had no steering to learn from

    # 3. xcorr scale on the highest-friction label, best delay from P = -3..3
    mu_inst = (d - beta) / alpha - lateral_gain * x
    hi = use & (target >= np.nanmax(target[use]) - 0.05)
    best, scale = 0.0, 0.0
    for p in range(-3, 4):
        up = np.roll(u, p)
        dm = mu_inst[hi] - mu_inst[hi].mean()
        um = up[hi] - up[hi].mean()
        c = float(np.dot(dm, um) / np.sqrt(np.dot(dm, dm) * np.dot(um, um) + 1e-300))
        if abs(c) > best:
            best, scale = abs(c), -float(np.dot(dm, um) / (np.dot(um, um) + 1e-300))

    base = Calibration(a=a, b=b, lateral_gain=lateral_gain, xcorr_scale=scale)

    def chain_mu(method: str, cal: Calibration) -> np.ndarray:
        est = make_estimator(method, meta, cal, cfg)
        return est.run(
            sig.t, sig.force_lat_n, sig.acc_vert_ms2, sig.acc_lat_ms2, sig.acc_long_ms2
        ).mu_fast

    # 4. BQMF bias: the K whose (affinely corrected) output follows the labels best
    scores = []
    for k in BQMF_K_GRID:
        cal_k = Calibration(a=a, b=b, lateral_gain=lateral_gain, bqmf_k=k)
        scores.append(_affine(chain_mu("bqmf", cal_k)[use], target[use])[2])
    bqmf_k = BQMF_K_GRID[int(np.argmin(scores))]
    base = Calibration(a=a, b=b, lateral_gain=lateral_gain, xcorr_scale=scale, bqmf_k=bqmf_k)

    # 5. per-method correction and noise: the fast estimate's affine correction, then
    # the spread of each detector window's mean relative to mu (the noise model)
    vib = VibrationLevel(rate, 1.0, window_s=cfg.vibration_window_s)
    raw_u = np.where(np.isfinite(sig.acc_vert_ms2), sig.acc_vert_ms2, 0.0)
    vibration_rms = float(np.mean(vib.run(raw_u)[0][use]))
    windows = [max(2, int(round(w * rate))) for w in cfg.detector_windows_s]
    fitted: dict[str, MethodCalibration] = {}
    fits: dict[str, Any] = {}
    fb_cfg = replace(cfg, bqmf_window_s=cfg.fallback_window_s)
    for m in (*methods, FALLBACK):
        if m == FALLBACK:
            est = make_estimator("bqmf", meta, base, fb_cfg)
            fast = est.run(
                sig.t, sig.force_lat_n, sig.acc_vert_ms2, sig.acc_lat_ms2, sig.acc_long_ms2
            ).mu_fast
        else:
            fast = chain_mu(m, base)
        gain, offset, sigma = _affine(fast[use], target[use])
        corrected = gain * np.where(np.isfinite(fast), fast, 0.0) + offset
        rel = _window_noise(corrected, target, use, windows, cfg.threshold_mu)
        fitted[m] = MethodCalibration(
            gain=gain,
            offset=offset,
            sigma=max(sigma, 0.005),
            rel_noise=tuple(max(r, 0.005) for r in rel),
        )
        fits[m] = {"residual_std": sigma}
    return Calibration(
        a=a,
        b=b,
        lateral_gain=lateral_gain,
        xcorr_scale=scale,
        bqmf_k=bqmf_k,
        vibration_rms_ms2=vibration_rms,
        methods=fitted,
        truck_id=truck_id,
        source={
            "labelled_s": float(np.count_nonzero(use) / rate),
            "labels": len(labels),
            "alpha_n_per_mu": alpha,
            "vertical_load_n_meta": float(meta.vertical_load_n),
            "xcorr_best_abs_corr": best,
            "fits": fits,
        },
    )


def calibrate_run(run_dir: Path, labels_path: Path) -> Calibration:
    """Read a labelled run and fit it (I/O edge of :func:`fit_calibration`).

    Raises :class:`CalibrationError` (the fit) or ``RunLogError`` (the run, its labels), each
    naming the file and line.
    """
    labels = read_labels(labels_path)
    run = open_run(run_dir)
    block = run.sensors().read_all()
    if len(block) == 0:
        raise CalibrationError(f"{run.sensors_path}: no samples")
    t = block.t
    if not any(lab.t_end > t[0] and lab.t_start < t[-1] for lab in labels):
        raise CalibrationError(
            f"{labels_path}: no label overlaps the run's samples "
            f"(t {t[0]:.3f} .. {t[-1]:.3f}); are the times UTC epoch seconds?"
        )
    sig = CalibrationSignals(
        t, block.force_lat_n, block.acc_vert_ms2, block.acc_lat_ms2, block.acc_long_ms2
    )
    cal = fit_calibration(sig, labels, run.meta, truck_id=run.meta.truck_id)
    source = {**cal.source, "run": str(run_dir), "labels_file": str(labels_path)}
    return Calibration(**{**cal.__dict__, "source": source})
