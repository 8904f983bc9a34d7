"""``make_estimator``: a method's chain for one truck, from meta.json and calibration."""

from __future__ import annotations

from typing import TYPE_CHECKING, Protocol

import numpy as np

from edge_agent.estimator.chains import (
    BqmfCore,
    Core,
    FrictionEstimator,
    LmsCore,
    LowpassCore,
    XcorrCore,
)
from edge_agent.estimator.config import METHODS, EstimatorConfig
from edge_agent.estimator.detector import DetectorBank
from edge_agent.estimator.noise import OnlineNoise
from edge_agent.estimator.scaling import CalibratedScaling, MetaScaling
from edge_agent.estimator.vibration import VibrationLevel

if TYPE_CHECKING:
    from edge_agent.calibration import Calibration

BQMF_K_DEFAULT = -1.0
"""BQMF bias (mu units) without a calibration: a mild variance correction."""

FALLBACK = "fallback"
"""Calibration entry of the accelerometer-free BQMF that the ``lms`` and ``xcorr`` chains
switch to while the accelerometer is not trusted (its window is ``fallback_window_s``)."""

SIGMA_DEFAULT = 0.03
"""Noise floor of the estimate (mu) for the detector without a calibration."""


class TruckFacts(Protocol):
    """What the estimator needs from meta.json (``edge_agent.runlog.RunMeta`` has it)."""

    @property
    def sample_rate_hz(self) -> float: ...

    @property
    def vertical_load_n(self) -> float: ...


def make_estimator(
    method: str,
    meta: TruckFacts,
    calibration: Calibration | None = None,
    config: EstimatorConfig | None = None,
) -> FrictionEstimator:
    """Build the chain of ``method`` (one of :data:`METHODS`) for the truck in ``meta``."""
    if method not in METHODS:
        raise ValueError(f"unknown estimator method {method!r}; expected one of {METHODS}")
    cfg = config or EstimatorConfig()
    rate = float(meta.sample_rate_hz)
    scaling: CalibratedScaling | MetaScaling
    if calibration is None:
        scaling = MetaScaling(meta.vertical_load_n, rate)
        lat, xscale, k = 0.0, 0.0, BQMF_K_DEFAULT
        corr = {m: (1.0, 0.0, SIGMA_DEFAULT) for m in (*METHODS, FALLBACK)}
    else:
        scaling = CalibratedScaling(calibration.a, calibration.b)
        lat, xscale, k = calibration.lateral_gain, calibration.xcorr_scale, calibration.bqmf_k
        corr = {
            m: (
                calibration.method(m).gain,
                calibration.method(m).offset,
                calibration.method(m).sigma,
            )
            for m in METHODS
        }
        # a calibration from before the fallback had its own entry: the BQMF's
        fb = calibration.method(FALLBACK if FALLBACK in calibration.methods else "bqmf")
        corr[FALLBACK] = (fb.gain, fb.offset, fb.sigma)
    # a lateral gain fitted on the labelled run's steering stays as fitted; only a truck
    # without one (no calibration, or a labelled run without steering) learns it online
    adapt_lat = lat == 0.0 or cfg.lateral_adapt_calibrated
    core: Core
    if method == "lms":
        core = LmsCore(cfg, rate, lat, adapt_lateral=adapt_lat)
    elif method == "xcorr":
        core = XcorrCore(cfg, rate, lat, xscale, adapt_lateral=adapt_lat)
    elif method == "bqmf":
        core = BqmfCore(cfg, rate, k, lat, adapt_lateral=adapt_lat)
    else:
        core = LowpassCore(cfg, rate)
    uses_accel = method in ("lms", "xcorr")
    # the fallback's lateral gain stays at the calibrated value (the main core adapts)
    fallback = (
        BqmfCore(cfg, rate, k, lat, adapt_lateral=False, window_s=cfg.fallback_window_s)
        if uses_accel
        else None
    )
    windows = tuple(max(2, int(round(w * rate))) for w in cfg.detector_windows_s)
    rel = cfg.rel_noise_default
    rel_fb = cfg.rel_noise_default
    vib_ref = cfg.vibration_ref_ms2
    if calibration is not None:
        fitted = calibration.method(method).rel_noise
        if len(fitted) == len(windows):
            rel = fitted
        fitted_fb = calibration.method(FALLBACK).rel_noise
        rel_fb = fitted_fb if len(fitted_fb) == len(windows) else rel
        if calibration.vibration_rms_ms2 > 0:
            vib_ref = calibration.vibration_rms_ms2
    online = None
    if cfg.noise_online and method != "lowpass":  # the naive baseline stays as the report's
        prior = np.array([(cfg.noise_prior_factor * r * cfg.threshold_mu) ** 2 for r in rel])
        online = OnlineNoise(
            rate, windows, cfg.noise_tau_s, prior, cfg.noise_delay_s, cfg.noise_clip
        )
    detector = DetectorBank(
        windows_n=windows,
        rel_noise=rel,
        mu_low=cfg.threshold_mu,
        mu_high=cfg.threshold_mu + cfg.hysteresis_mu,
        z=cfg.detector_z,
        sigma_floor=max(corr[method][2] * 0.1, 1e-3),
        fallback_rel_noise=rel_fb,
        online=online,
        online_gain=cfg.noise_online_gain,
        sign_window_n=int(round(cfg.sign_window_s * rate)) if cfg.sign_share > 0 else 0,
        sign_share=cfg.sign_share if cfg.sign_share > 0 else 1.0,
    )
    vibration = VibrationLevel(
        rate, vib_ref, window_s=cfg.vibration_window_s, rolling_floor_ms2=cfg.rolling_floor_ms2
    )
    return FrictionEstimator(
        method=method,
        sample_rate_hz=rate,
        scaling=scaling,
        core=core,
        correction=corr[method][:2],
        fallback=fallback,
        fallback_correction=corr[FALLBACK][:2],
        detector=detector,
        vibration=vibration,
        cfg=cfg,
        lateral_gain=lat,
    )
