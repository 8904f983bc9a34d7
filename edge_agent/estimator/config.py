"""Tuning of the estimator chains, one place, with the report's values as defaults.

Every number is in physical units (Hz, s) so it does not depend on the sample rate;
none is fitted to the simulator (docs/estimator.md explains each choice).
"""

from __future__ import annotations

from dataclasses import dataclass

from domain.vocabulary import MU_THRESHOLD_DEFAULT

METHODS = ("lms", "xcorr", "bqmf", "lowpass")
"""Selectable estimators: the report's adaptive canceller (default), its cross-correlation
canceller, the biased quadratic mean filter and the naive 0.5 Hz low-pass baseline."""


@dataclass(frozen=True)
class EstimatorConfig:
    """Parameters of the chains (frequencies in Hz, times in s)."""

    prefilter_hz: float = 5.0  # before the cancellers (report §2.9)
    baseline_hz: float = 0.5  # the naive low-pass baseline (report §2.6, Fig. 2.7)
    bqmf_prefilter_hz: float = 10.0  # the maneuver-case low-pass (report §2.12)
    lms_taps: int = 4  # report §2.9
    lms_tap_spacing_s: float = 0.004  # one sample at 250 Hz, as the report
    lms_step: float = 0.02  # NLMS step of the vibration taps
    lms_normalized: bool = True
    bias_step: float = 0.08  # step of the bias tap h0 (and the xcorr smoother)
    lateral_step: float = 0.0005  # NLMS step of the lateral-reference tap
    xcorr_window_s: float = 0.5
    bqmf_window_s: float = 0.2
    detector_window_s: float = 0.04
    lambda_threshold: float = 6.0
    threshold_mu: float = MU_THRESHOLD_DEFAULT
    hysteresis_mu: float = 0.1
    min_on_s: float = 0.5
    gap_s: float = 0.1  # a larger jump in sample time restarts the filters
    health_stuck_s: float = 0.5
    health_recover_s: float = 1.0
