"""The watchdog (10 Hz): every source of trouble, as warnings the operator sees.

* sensor stream stalled (no sample processed for ``STALL_S`` of wall clock) -> the
  applicator is switched off, stamped in *sample* time (just after the last sample: the
  silence is wall-clock time and says nothing about device time), and held off until
  samples flow again;
* accelerometer failed -> the estimator runs BQMF, flagged;
* GPS lost -> friction-only control (no new segments or look-ahead spots can be located;
  those already ahead stay, by odometer; the speed is held); observations cannot be
  located and are not uploaded;
* the load cell silent for ``LOAD_CELL_DEAD_S`` -> no μ, friction control stopped
  (segments and look-ahead still work);
* the applicator board not acknowledging, upload refused or a growing backlog -> warnings.
"""

from __future__ import annotations

import logging
from collections.abc import Callable

from edge_agent.control import ManualMode
from edge_agent.outbox import Outbox
from edge_agent.runtime.operator import OperatorState
from edge_agent.runtime.pipeline import Actuate, Estimate, LivePositioner, Locate
from edge_agent.uplink import Outcome, Uplink

log = logging.getLogger(__name__)

STALL_S = 0.5
BACKLOG_WARN_S = 600.0


class Watchdog:
    """Warnings (code -> text) from the stages' state; the one that acts is the stall."""

    def __init__(
        self,
        clock: Callable[[], float],
        estimate: Estimate,
        locate: Locate,
        positioner: LivePositioner,
        actuate: Actuate,
        operator: OperatorState,
        outbox: Outbox,
        uplink: Uplink | None,
    ) -> None:
        self._clock = clock
        self._estimate, self._locate, self._positioner = estimate, locate, positioner
        self._actuate, self._operator = actuate, operator
        self._outbox, self._uplink = outbox, uplink
        self._last_sample_wall: float | None = None
        self.stalled = False
        self.warnings: dict[str, str] = {}

    def samples_arrived(self) -> None:
        """The sensor loop got samples (wall clock: only the stall check uses it)."""
        self._last_sample_wall = self._clock()
        if self.stalled:
            self.stalled = False
            log.warning("sensor samples flowing again: automatic control resumes")

    def check(self) -> dict[str, str]:
        """Check everything; log what appeared and cleared; return the current warnings."""
        w: dict[str, str] = {}
        self._stall(w)
        self._sensors(w)
        self._gps(w)
        if not self._actuate.applicator.healthy:
            w["applicator"] = "applicator board not acknowledging commands"
        self._upload(w)
        for code in w.keys() - self.warnings.keys():
            log.warning("warning: %s", w[code])
        for code in self.warnings.keys() - w.keys():
            log.info("cleared: %s", self.warnings[code])
        self.warnings = w
        return dict(w)

    def _stall(self, w: dict[str, str]) -> None:
        """No sample processed for STALL_S: switch the applicator off (unless forced on)."""
        last, now = self._last_sample_wall, self._clock()
        if last is None or now - last <= STALL_S:
            return
        w["sensor_stall"] = (
            f"no sensor samples for {now - last:.1f} s: friction control stopped, applicator OFF"
        )
        if self.stalled:
            return
        self.stalled = True
        if self._operator.manual is not ManualMode.ON:
            self._actuate.switch_off_after_last_sample(None)

    def _sensors(self, w: dict[str, str]) -> None:
        est = self._estimate
        if est.load_cell_dead:
            w["load_cell"] = (
                f"load cell silent for {est.force_missing_s:.1f} s: "
                "no μ, friction control stopped (segments and look-ahead still on)"
            )
        if not est.accel_ok:
            w["accel_fallback"] = "accelerometer failed: μ from BQMF (no vibration canceller)"

    def _gps(self, w: dict[str, str]) -> None:
        loc = self._locate
        if loc.t_prev is not None and self._positioner.last_fix is None:
            w["gps_lost"] = (
                "no GPS fix yet: friction control only, distance from a held speed of "
                f"{loc.speed_mps:.1f} m/s"
            )
        elif loc.t_prev is not None and loc.position is None:
            w["gps_lost"] = (
                "GPS lost: friction control continues; no new segments or look-ahead "
                "spots (those already ahead are kept by odometer); speed held at "
                f"{loc.speed_mps:.1f} m/s"
            )
        elif loc.position is not None and loc.position.age_s > 1.5:
            w["gps_dead_reckoning"] = (
                f"GPS fix {loc.position.age_s:.1f} s old: position dead-reckoned"
            )

    def _upload(self, w: dict[str, str]) -> None:
        if self._uplink is None or self._uplink.last is None:
            return
        if self._uplink.last.outcome is Outcome.AUTH:
            w["upload_auth"] = "server refuses the truck's upload token"
        backlog = self._outbox.backlog()
        if backlog.oldest_age_s is not None and backlog.oldest_age_s > BACKLOG_WARN_S:
            w["upload_backlog"] = (
                f"upload backlog {backlog.records} records, oldest "
                f"{backlog.oldest_age_s / 60:.0f} min"
            )
        if backlog.quarantined_batches:
            w["upload_quarantine"] = (
                f"{backlog.quarantined_batches} batch(es) refused by the server, kept aside"
            )
