"""The estimator chains: raw samples to mu, detector state and applicator command.

Every method shares the front end (missing-force hold, accelerometer health,
force-to-mu scaling of eq. 2.15) and the back end (per-method calibration
correction, accelerometer fallback to the BQMF, vibration level and rolling gate,
the likelihood-ratio detector bank, applicator decision, reported-mu averaging).
Only the core in between differs (cut-offs from :class:`EstimatorConfig`):

* ``lms``: low-pass (``prefilter_hz``), lateral canceller, LMS feed-forward canceller
  on the acceleration and its integrals, whose bias tap is mu (§2.9, §2.12)
* ``xcorr``: the same low-pass, lateral canceller, cross-correlation canceller, the
  same first-order smoothing as the LMS bias tap (§2.8)
* ``bqmf``: low-pass (``bqmf_prefilter_hz``), lateral canceller, biased quadratic mean
  filter (§2.13)
* ``lowpass``: the naive 0.5 Hz Butterworth (§2.6)

See docs/estimator.md for the reasons behind each choice.

``FrictionEstimator.step`` handles one sample; ``run`` a whole chunk with the same
numbers (vectorised wherever the recursion allows).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from edge_agent.estimator.bqmf import BiasedQuadraticMeanFilter
from edge_agent.estimator.config import EstimatorConfig
from edge_agent.estimator.decision import ApplicatorDecision, Decision
from edge_agent.estimator.detector import LOW, UNDECIDED, DetectorBank
from edge_agent.estimator.health import AccelHealth
from edge_agent.estimator.lms import LmsCanceller
from edge_agent.estimator.lowpass import (
    ButterworthLowpass,
    ExponentialSmoother,
    LeakyIntegrator,
)
from edge_agent.estimator.maneuver import LateralCanceller
from edge_agent.estimator.scaling import CalibratedScaling, MetaScaling
from edge_agent.estimator.smoother import RestartingAverage
from edge_agent.estimator.vibration import VibrationLevel
from edge_agent.estimator.window import MovingMin, MovingWeightedSum
from edge_agent.estimator.xcorr import XcorrCanceller


@dataclass(frozen=True)
class Estimate:
    """One sample's output; ``low_friction`` is the applicator command at the wheel.

    ``force_missing_s``: how long the lateral force has been missing (0 while it is read);
    meanwhile ``mu`` comes from the last reading held, which the truck stops trusting
    after a while (``edge_agent.runtime.pipeline.LOAD_CELL_DEAD_S``).
    """

    t: float
    mu: float
    low_friction: bool
    accel_ok: bool
    force_missing_s: float = 0.0


@dataclass
class EstimateBatch:
    """``run`` output: one value per sample and the applicator decisions made.

    ``mu`` is the reported friction (:mod:`smoother`), ``mu_fast`` the chain's fast
    estimate the detector decides on, ``state`` the detector's LOW/UNDECIDED/HIGH.
    """

    t: np.ndarray
    mu: np.ndarray
    low_friction: np.ndarray
    accel_ok: np.ndarray
    decisions: list[Decision] = field(default_factory=list)
    mu_fast: np.ndarray = field(default_factory=lambda: np.zeros(0))
    state: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int8))


class Core(Protocol):
    """The method-specific part: instantaneous mu (+ references) to raw mu."""

    def reset(self) -> None: ...

    def step(self, mu_inst: float, u: float, x: float, ok: bool) -> float: ...

    def run(
        self, mu_inst: np.ndarray, u: np.ndarray, x: np.ndarray, ok: np.ndarray
    ) -> np.ndarray: ...


class LowpassCore:
    """The naive baseline: a 0.5 Hz Butterworth on the force (report Fig. 2.7)."""

    def __init__(self, cfg: EstimatorConfig, rate_hz: float) -> None:
        self.lp = ButterworthLowpass(cfg.baseline_hz, rate_hz)

    def reset(self) -> None:
        self.lp.reset()

    def step(self, mu_inst: float, u: float, x: float, ok: bool) -> float:
        return self.lp.step(mu_inst)

    def run(self, mu_inst: np.ndarray, u: np.ndarray, x: np.ndarray, ok: np.ndarray) -> np.ndarray:
        return self.lp.run(mu_inst)


class BqmfCore:
    """Low-pass, lateral share out, BQMF (eq. 2.20) in mu units."""

    def __init__(
        self,
        cfg: EstimatorConfig,
        rate_hz: float,
        bias_k: float,
        lat: float,
        adapt_lateral: bool = True,
        window_s: float | None = None,
    ) -> None:
        self.lp = ButterworthLowpass(cfg.bqmf_prefilter_hz, rate_hz)
        self.lp_x = ButterworthLowpass(cfg.bqmf_prefilter_hz, rate_hz)
        step = cfg.lateral_step if adapt_lateral else 0.0
        self.lateral = LateralCanceller(lat, rate_hz, step=step)
        win = cfg.bqmf_window_s if window_s is None else window_s
        n = max(2, int(round(win * rate_hz)))
        self.bqmf = BiasedQuadraticMeanFilter(n, bias_k)

    def reset(self) -> None:
        self.lp.reset()
        self.lp_x.reset()
        self.lateral.reset()
        self.bqmf.reset()

    def step(self, mu_inst: float, u: float, x: float, ok: bool) -> float:
        d = self.lateral.step(self.lp.step(mu_inst), self.lp_x.step(x))
        return -self.bqmf.step(-d)  # the report's sign: force negative

    def run(self, mu_inst: np.ndarray, u: np.ndarray, x: np.ndarray, ok: np.ndarray) -> np.ndarray:
        d = self.lateral.run(self.lp.run(mu_inst), self.lp_x.run(x))
        return np.asarray(-self.bqmf.run(-d))


class LmsCore:
    """Low-passes, lateral share out, LMS canceller; mu is the bias tap (eq. 2.15).

    The references are the filtered vertical acceleration (4 taps, eq. 2.6) and, with
    ``lms_integrated_refs``, its leaky integrals: the wheel's vertical velocity and
    displacement, which carry the arm's damper and spring force in the 1-2 Hz body band
    that a 12 ms FIR on the acceleration cannot represent.
    """

    def __init__(
        self, cfg: EstimatorConfig, rate_hz: float, lat: float, adapt_lateral: bool = True
    ) -> None:
        self.lp_d = ButterworthLowpass(cfg.prefilter_hz, rate_hz)
        self.lp_u = ButterworthLowpass(cfg.prefilter_hz, rate_hz)
        self.lp_x = ButterworthLowpass(cfg.prefilter_hz, rate_hz)
        step = cfg.lateral_step if adapt_lateral else 0.0
        self.lateral = LateralCanceller(lat, rate_hz, step=step)
        self.refs = cfg.lms_integrated_refs
        self.int_v = LeakyIntegrator(cfg.integrator_corner_hz, cfg.integrator_scale_hz, rate_hz)
        self.int_z = LeakyIntegrator(cfg.integrator_corner_hz, cfg.integrator_scale_hz, rate_hz)
        self.lms = LmsCanceller(
            n_taps=cfg.lms_taps,
            step=cfg.lms_step,
            bias_step=cfg.bias_step,
            normalized=cfg.lms_normalized,
            tap_spacing=max(1, int(round(cfg.lms_tap_spacing_s * rate_hz))),
            n_extra=2 if self.refs else 0,
        )

    def reset(self) -> None:
        for stage in (self.lp_d, self.lp_u, self.lp_x, self.lateral, self.int_v, self.int_z):
            stage.reset()
        self.lms.reset()

    def step(self, mu_inst: float, u: float, x: float, ok: bool) -> float:
        xf = self.lp_x.step(x)
        d = self.lateral.step(self.lp_d.step(mu_inst), xf)
        uf = self.lp_u.step(u)
        extra: tuple[float, ...] = ()
        if self.refs:
            v = self.int_v.step(uf)
            extra = (v, self.int_z.step(v))
        return self.lms.step(d, uf, xf, ok, extra)[0]

    def run(self, mu_inst: np.ndarray, u: np.ndarray, x: np.ndarray, ok: np.ndarray) -> np.ndarray:
        xf = self.lp_x.run(x)
        d = self.lateral.run(self.lp_d.run(mu_inst), xf)
        uf = self.lp_u.run(u)
        extra: tuple[np.ndarray, ...] = ()
        if self.refs:
            v = self.int_v.run(uf)
            extra = (v, self.int_z.run(v))
        return self.lms.run(d, uf, xf, ok, extra).bias


class XcorrCore:
    """Low-passes, lateral share out, cross-correlation canceller, smoothing."""

    def __init__(
        self,
        cfg: EstimatorConfig,
        rate_hz: float,
        lat: float,
        scale: float,
        adapt_lateral: bool = True,
    ) -> None:
        self.lp_d = ButterworthLowpass(cfg.prefilter_hz, rate_hz)
        self.lp_u = ButterworthLowpass(cfg.prefilter_hz, rate_hz)
        self.lp_x = ButterworthLowpass(cfg.prefilter_hz, rate_hz)
        step = cfg.lateral_step if adapt_lateral else 0.0
        self.lateral = LateralCanceller(lat, rate_hz, step=step)
        n = max(2, int(round(cfg.xcorr_window_s * rate_hz)))
        self.xcorr = XcorrCanceller(n, scale)
        self.smooth = ExponentialSmoother(cfg.bias_step)

    def reset(self) -> None:
        for stage in (self.lp_d, self.lp_u, self.lp_x, self.lateral, self.xcorr, self.smooth):
            stage.reset()

    def step(self, mu_inst: float, u: float, x: float, ok: bool) -> float:
        d = self.lateral.step(self.lp_d.step(mu_inst), self.lp_x.step(x))
        return self.smooth.step(self.xcorr.step(d, self.lp_u.step(u)))

    def run(self, mu_inst: np.ndarray, u: np.ndarray, x: np.ndarray, ok: np.ndarray) -> np.ndarray:
        d = self.lateral.run(self.lp_d.run(mu_inst), self.lp_x.run(x))
        return self.smooth.run(self.xcorr.run(d, self.lp_u.run(u)))


class FrictionEstimator:
    """One method's whole chain for one truck; see the module docstring."""

    def __init__(
        self,
        method: str,
        sample_rate_hz: float,
        scaling: CalibratedScaling | MetaScaling,
        core: Core,
        correction: tuple[float, float],
        fallback: Core | None,
        fallback_correction: tuple[float, float],
        detector: DetectorBank,
        vibration: VibrationLevel,
        cfg: EstimatorConfig,
        lateral_gain: float = 0.0,
    ) -> None:
        self.method = method
        # the wheel's lateral inertia in the force (§2.12), calibrated: the unloaded-wheel
        # gate looks at the force without it (a wheel in the air reads -k a_lat)
        self.lateral_gain = float(lateral_gain)
        self.sample_rate_hz = float(sample_rate_hz)
        self.cfg = cfg
        self.scaling = scaling
        self.core = core
        self.correction = correction
        self.fallback = fallback
        self.fallback_correction = fallback_correction
        self.detector = detector
        self.vibration = vibration
        self.report = RestartingAverage(max(1, int(round(cfg.report_memory_s * sample_rate_hz))))
        self.decision = ApplicatorDecision(min_on_s=cfg.min_on_s)
        self.health_vert = AccelHealth(
            sample_rate_hz, stuck_s=cfg.health_stuck_s, recover_s=cfg.health_recover_s
        )
        self.health_lat = AccelHealth(
            sample_rate_hz, stuck_s=cfg.health_stuck_s, recover_s=cfg.health_recover_s
        )
        self._t_prev: float | None = None
        self._force_hold: float | None = None
        self._force_missing_since: float | None = None  # the one missing-force tracker
        self._state = UNDECIDED
        # samples without a decision: longer at start (the adaptive taps begin at zero)
        # than after a gap (the taps are kept; only the windows refill)
        self._gap_warm_n = max(0, int(round(cfg.warmup_s * sample_rate_hz)))
        self._warm_n = max(0, int(round(cfg.startup_s * sample_rate_hz)))
        self._since_reset = 0  # samples since the start or the last gap
        self.gaps = 0
        self._unloaded_n = max(1, int(round(cfg.unloaded_hold_s * sample_rate_hz)))
        self._since_unloaded = self._unloaded_n  # samples since the wheel was last unloaded
        # the unloaded gate's lift: the loaded samples' force, steering share out (calibrated)
        n_loaded = max(0, int(round(cfg.loaded_window_s * sample_rate_hz)))
        self._loaded_window_n = n_loaded
        self._loaded_sum = MovingWeightedSum(np.ones(max(n_loaded, 1)))
        self._loaded_count = MovingWeightedSum(np.ones(max(n_loaded, 1)))
        # the force's recent minimum: a force rising fast from it is a landing's rebuild
        self._force_min = MovingMin(max(1, int(round(cfg.rebuild_window_s * sample_rate_hz))))
        n_force = max(2, int(round(cfg.vibration_window_s * sample_rate_hz)))
        self._force_mean = MovingWeightedSum(np.full(n_force, 1.0 / n_force))  # standstill
        self._loaded_hold_n = max(1, int(round(cfg.standstill_hold_s * sample_rate_hz)))
        self._loaded_n = 0  # samples the force's mean has been clear of zero, up to the hold

    def _reset_filters(self) -> None:
        self.gaps += 1
        self._since_reset = 0
        self._warm_n = self._gap_warm_n
        self.scaling.reset()
        self.core.reset()
        if self.fallback is not None:
            self.fallback.reset()
        self.detector.reset()
        self.vibration.reset()
        self._force_mean.reset()
        self._force_min.reset()
        self._loaded_n = 0
        self._loaded_sum.reset()
        self._loaded_count.reset()

    def step(
        self,
        t: float,
        force_lat_n: float,
        acc_vert_ms2: float,
        acc_lat_ms2: float,
        acc_long_ms2: float = math.nan,
    ) -> Estimate:
        """One sample (s, N, m/s^2 x3; NaN = missing). ``acc_long_ms2`` is not used (§2.12 a)."""
        if self._t_prev is not None and t - self._t_prev > self.cfg.gap_s:
            self._reset_filters()
        self._t_prev = t
        ok_v = self.health_vert.step(acc_vert_ms2)
        ok_l = self.health_lat.step(acc_lat_ms2)
        ok = ok_v and ok_l
        missing_s = 0.0
        if math.isnan(force_lat_n):
            if self._force_missing_since is None:
                self._force_missing_since = t
            missing_s = t - self._force_missing_since
            if self._force_hold is None:
                return Estimate(t, math.nan, self.decision.on, ok, missing_s)
            force_lat_n = self._force_hold
        else:
            self._force_missing_since = None
        self._force_hold = force_lat_n
        u = acc_vert_ms2 if ok_v else 0.0
        x = acc_lat_ms2 if ok_l else 0.0
        mu_inst = self.scaling.step(force_lat_n)
        gain, offset = self.correction
        mu = gain * self.core.step(mu_inst, u, x, ok) + offset
        if self.fallback is not None:
            fb_gain, fb_offset = self.fallback_correction
            mu_fb = fb_gain * self.fallback.step(mu_inst, 0.0, x, ok) + fb_offset
            if not ok:
                mu = mu_fb
        level, rolling = self.vibration.step(u)
        force_mean = self._force_mean.step(mu_inst)
        if not ok_v:
            level, rolling = 1.0, True
        if abs(force_mean) >= self.cfg.standstill_mu:
            self._loaded_n = min(self._loaded_n + 1, self._loaded_hold_n)
        else:
            self._loaded_n = 0
        rolling = rolling or self._loaded_n >= self._loaded_hold_n
        contact = mu_inst - self.lateral_gain * x  # the tyre's share of the force
        if contact < self.cfg.unloaded_mu:
            self._since_unloaded = 0
        else:
            self._since_unloaded = min(self._since_unloaded + 1, self._unloaded_n)
        rise = contact - self._force_min.step(contact)
        # the force says nothing about mu while the wheel is unloaded or the force is
        # rebuilding after a landing (DetectorBank; _recently_unloaded), unless the loaded
        # samples' force itself reads below the threshold (a wheel hopping on ice)
        says_low = self._loaded_force_low_step(mu_inst, contact)
        unloaded = (
            self._since_unloaded < self._unloaded_n or rise > self.cfg.rebuild_rise_mu
        ) and not says_low
        state = self.detector.step(mu, level, self.fallback is not None and not ok, unloaded)
        self._since_reset += 1
        if not rolling or self._since_reset <= self._warm_n:
            state = UNDECIDED
        restart = (state == LOW) != (self._state == LOW)  # entering or leaving LOW
        self._state = state
        self.decision.step(t, state)
        mu_reported = self.report.step(mu, restart, not rolling)
        return Estimate(t, mu_reported, self.decision.on, ok, missing_s)

    def run(
        self,
        t: np.ndarray,
        force_lat_n: np.ndarray,
        acc_vert_ms2: np.ndarray,
        acc_lat_ms2: np.ndarray,
        acc_long_ms2: np.ndarray | None = None,
    ) -> EstimateBatch:
        """A chunk of samples; the same numbers as :meth:`step` per sample."""
        t = np.asarray(t, dtype=float)
        f = np.asarray(force_lat_n, dtype=float)
        av = np.asarray(acc_vert_ms2, dtype=float)
        al = np.asarray(acc_lat_ms2, dtype=float)
        n = t.size
        ok_v = self.health_vert.run(av)
        ok_l = self.health_lat.run(al)
        ok = ok_v & ok_l
        mu = np.full(n, np.nan)
        state = np.zeros(n, dtype=np.int8)
        if n == 0:
            return EstimateBatch(t, mu, np.zeros(0, dtype=bool), ok, [], mu.copy(), state)
        # gaps: a jump in sample time restarts the filters at that sample
        prev = np.concatenate([[t[0] if self._t_prev is None else self._t_prev], t[:-1]])
        gap_at = np.flatnonzero(t - prev > self.cfg.gap_s).tolist()
        self._t_prev = float(t[-1])
        # missing force: hold the last reading; before the first one there is no mu
        valid = ~np.isnan(f)
        idx = np.where(valid, np.arange(n), -1)
        last = np.maximum.accumulate(idx)
        hold = np.nan if self._force_hold is None else self._force_hold
        f = np.where(last >= 0, f[np.maximum(last, 0)], hold)
        start = 0 if self._force_hold is not None else int(np.argmax(~np.isnan(f)))
        if np.isnan(f[start]):
            start = n
        if start < n:
            self._force_hold = float(f[-1])
        if valid[-1]:  # the missing-force tracker, as step leaves it
            self._force_missing_since = None
        elif last[-1] >= 0 or self._force_missing_since is None:
            self._force_missing_since = float(t[last[-1] + 1])
        u = np.where(ok_v, av, 0.0)
        x = np.where(ok_l, al, 0.0)
        bounds = sorted({start, n, *[g for g in gap_at if g > start]})
        for g in gap_at:
            if g <= start:
                self._reset_filters()
        rolling = np.ones(n, dtype=bool)
        for lo, hi in zip(bounds[:-1], bounds[1:], strict=True):
            if lo > start and lo in gap_at:
                self._reset_filters()
            sl = slice(lo, hi)
            mu[sl], mu_inst = self._run_segment(f[sl], u[sl], x[sl], ok[sl])
            level, roll = self.vibration.run(u[sl])
            level = np.where(ok_v[sl], level, 1.0)
            rolling[sl] = roll | ~ok_v[sl] | self._force_says_rolling(mu_inst)
            warm = self._since_reset + np.arange(1, hi - lo + 1) > self._warm_n
            contact = mu_inst - self.lateral_gain * x[sl]  # the tyre's share, as step
            unloaded = self._recently_unloaded(contact) & ~self._loaded_force_low(mu_inst, contact)
            self._since_reset += hi - lo
            fb = ~ok[sl] if self.fallback is not None else None
            states = self.detector.run(mu[sl], level, fb, unloaded)
            seg = np.where(rolling[sl] & warm, states, UNDECIDED)
            state[sl] = seg
        low, decisions = self.decision.run(t, state)
        prev_state = np.concatenate([[self._state], state[:-1]])
        restart = (state == LOW) != (prev_state == LOW)
        if start < n:
            self._state = int(state[-1])
        reported = np.full(n, np.nan)
        reported[start:] = self.report.run(mu[start:], restart[start:], ~rolling[start:])
        return EstimateBatch(t, reported, low, ok, decisions, mu, state)

    def _force_says_rolling(self, mu_inst: np.ndarray) -> np.ndarray:
        """Per sample: does the lateral force say the wheel rolls? (as step)

        A standing wheel has no slip and no lateral force; a quiet accelerometer alone
        (a smooth road, a soft mounting: below ``rolling_floor_ms2`` for most of the drive
        on the randomized set's ISO class A roads at 25-45 mph) does not mean the truck
        stands. The force must have been clear of zero for ``standstill_hold_s``: driving
        off, it builds from zero over the first metre (through every low value) while the
        accelerometer is still quiet.
        """
        loaded = np.abs(self._force_mean.run(mu_inst)) >= self.cfg.standstill_mu
        n = loaded.size
        k = np.arange(n)
        last_off = np.maximum.accumulate(np.where(loaded, -1, k))
        # consecutive loaded samples up to each; before the first unloaded one, carry on
        run_n = np.where(last_off >= 0, k - last_off, self._loaded_n + k + 1)
        run_n = np.minimum(run_n, self._loaded_hold_n)
        if n:
            self._loaded_n = int(run_n[-1])
        return np.asarray(run_n >= self._loaded_hold_n)

    def _recently_unloaded(self, contact: np.ndarray) -> np.ndarray:
        """Per sample: may the windows not say LOW? (as step)

        ``contact`` is the calibrated force without the wheel's lateral inertia. While
        the wheel is unloaded and ``unloaded_hold_s`` after: that force at or below
        ``unloaded_mu``, negative readings included (a tyre cannot pull; what is left of
        the inertia and the load cell's noise can read below zero). And while the force is
        rebuilding after a landing: more than ``rebuild_rise_mu`` above its minimum over
        the last ``rebuild_window_s``. Entering ice the force falls; after a landing it
        rises back over the tyre's relaxation length (σ / v: 5-35 ms), while the fast
        estimate, behind it, still dips.
        """
        n = contact.size
        rebuilding = contact - self._force_min.run(contact) > self.cfg.rebuild_rise_mu
        hit = contact < self.cfg.unloaded_mu
        k = np.arange(n)
        last = np.maximum.accumulate(np.where(hit, k, -1))
        # samples since the last unloaded one; before the first, carry on from the state
        since = np.where(last >= 0, k - last, self._since_unloaded + k + 1)
        since = np.minimum(since, self._unloaded_n)
        if n:
            self._since_unloaded = int(since[-1])
        return np.asarray((since < self._unloaded_n) | rebuilding)

    def _loaded_force_low_step(self, mu_inst: float, contact: float) -> bool:
        """One sample of :meth:`_loaded_force_low`."""
        if self._loaded_window_n == 0:
            return False
        loaded = abs(mu_inst) >= self.cfg.loaded_mu
        total = self._loaded_sum.step(contact if loaded else 0.0)
        count = self._loaded_count.step(1.0 if loaded else 0.0)
        full = self._since_reset + 1 >= self._loaded_window_n
        return full and count > 0 and total < self.cfg.threshold_mu * count

    def _loaded_force_low(self, mu_inst: np.ndarray, contact: np.ndarray) -> np.ndarray:
        """Per sample: does the force itself say mu is below the threshold? (as step)

        The mean of ``contact`` (the force in mu units without the wheel's lateral
        inertia, as in :meth:`_recently_unloaded`) over the samples of the last
        ``loaded_window_s`` where the wheel is loaded (``|mu_inst|`` >= ``loaded_mu``).
        A landing on dry road dips the fast estimate, not the force of the loaded
        samples around it (0.8 and more on dry road, whatever the load swing); a wheel
        hopping on ice reads ice whenever it touches. So the unloaded-wheel gate holds
        only while this is not below the threshold. The window must have filled since
        the start or a gap (its padding is the first sample's).
        """
        n = mu_inst.size
        if self._loaded_window_n == 0:
            return np.zeros(n, dtype=bool)
        loaded = np.abs(mu_inst) >= self.cfg.loaded_mu
        total = self._loaded_sum.run(np.where(loaded, contact, 0.0))
        count = self._loaded_count.run(loaded.astype(float))
        full = self._since_reset + np.arange(1, n + 1) >= self._loaded_window_n
        return np.asarray(full & (count > 0) & (total < self.cfg.threshold_mu * count))

    def _run_segment(
        self, f: np.ndarray, u: np.ndarray, x: np.ndarray, ok: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        mu_inst = self.scaling.run(f)
        gain, offset = self.correction
        mu = gain * self.core.run(mu_inst, u, x, ok) + offset
        if self.fallback is not None:
            fb_gain, fb_offset = self.fallback_correction
            mu_fb = fb_gain * self.fallback.run(mu_inst, np.zeros_like(u), x, ok) + fb_offset
            mu = np.where(ok, mu, mu_fb)
        return np.asarray(mu), np.asarray(mu_inst)
