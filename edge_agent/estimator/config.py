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

    prefilter_hz: float = 20.0  # before the cancellers (report §2.9: 5 Hz; see docs)
    baseline_hz: float = 0.5  # the naive low-pass baseline (report §2.6, Fig. 2.7)
    bqmf_prefilter_hz: float = 20.0  # (report §2.12 uses 10 Hz in the maneuver case)
    lms_taps: int = 4  # report §2.9
    lms_tap_spacing_s: float = 0.01  # 4 taps over 30 ms (report: one sample; see docs)
    lms_integrated_refs: bool = True  # + wheel velocity and displacement (leaky integrals)
    integrator_corner_hz: float = 1.0
    integrator_scale_hz: float = 1.5  # the body band; makes the integrals as large as u there
    lms_step: float = 0.005  # rho of eq. 2.14 (the report's 0.005), as an NLMS step
    lms_normalized: bool = True
    bias_step: float = 0.35  # step of the bias tap h0 (and the xcorr smoother)
    lateral_step: float = 0.002  # NLMS step of the lateral canceller's gain (slow band)
    lateral_adapt_calibrated: bool = False  # adapt a calibrated lateral gain too (see docs)
    xcorr_window_s: float = 0.5
    bqmf_window_s: float = 0.1
    fallback_window_s: float = 0.05  # the BQMF that stands in while the accelerometer fails
    detector_windows_s: tuple[float, ...] = (0.02, 0.05, 0.1, 0.2, 0.4)
    detector_z: float = 1.3  # deviation in noise sigmas that eq. 2.17's threshold stands for
    sign_window_s: float = 1.0  # sign test: LOW when, of this last stretch of estimates, ...
    sign_share: float = 0.8  # ... this share was below the threshold (0: no sign test)
    noise_online: bool = True  # measure the window means' noise on the road (noise.py)
    noise_tau_s: float = 5.0  # averaging of the squared difference of window means
    noise_clip: float = 4.0  # a difference counts at most this many model sigmas
    noise_prior_factor: float = 2.0  # start-up: the model's sigma times this, relaxing
    noise_online_gain: float = 1.0  # the measured variance's weight against the model's
    noise_delay_s: float = 0.5  # the squared deviation enters this late (not the change itself)
    rel_noise_default: tuple[float, ...] = (0.10, 0.09, 0.08, 0.07, 0.06)
    vibration_window_s: float = 0.5
    vibration_ref_ms2: float = 3.0  # accelerometer RMS the noise model refers to, uncalibrated
    rolling_floor_ms2: float = 0.3  # standing: the accelerometer's RMS below this ...
    standstill_mu: float = 0.03  # ... and the force's mean over vibration_window_s below this
    standstill_hold_s: float = 2.0  # the force says rolling once clear of zero this long
    unloaded_mu: float = 0.03  # force in mu units below this (or negative): the wheel is in the air
    unloaded_hold_s: float = 0.1  # no LOW decision this long after an unloaded sample
    # ... unless the force itself, over its loaded samples of this last stretch, is below
    # the threshold: a wheel hopping on ice, not a landing on dry road (0: no lift)
    loaded_window_s: float = 0.5
    loaded_mu: float = 0.1  # a sample counts as loaded when its |force| (mu units) is above
    # nor while the force rose more than this (a landing's rebuild) ...
    rebuild_rise_mu: float = 0.3
    rebuild_window_s: float = 0.04  # ... above its minimum over this last stretch
    report_memory_s: float = 1.0  # averaging of the reported mu between detected changes
    threshold_mu: float = MU_THRESHOLD_DEFAULT
    hysteresis_mu: float = 0.1
    min_on_s: float = 0.5
    gap_s: float = 0.1  # a larger jump in sample time restarts the filters
    warmup_s: float = 0.4  # no decision after a gap until the windows are full again
    startup_s: float = 0.0  # no dead time at start: the online noise starts from a prior
    health_stuck_s: float = 0.5
    health_recover_s: float = 0.1
