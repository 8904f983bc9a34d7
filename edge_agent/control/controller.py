"""The applicator controller: when to switch, scheduled by distance (report §2.4, §3.3-3.6).

Pure, stateful logic with no clock and no I/O: the runtime feeds one
:class:`ControlInput` per tick and sends the returned command to the applicator driver.

Every reason to treat is a *demand*: a stretch of road ``[start_m, end_m]`` that must
receive material.

* friction: the wheel's low-friction decision opens a patch at the wheel's position
  (back-dated by the estimator's detection delay) and closes it where the decision clears;
* GIS: treatment segments of the route package (curves, stop signs, bridges, ...);
* look-ahead: the fleet's recent slippery spots on the route.

The applicator is on while the point where material commanded *now* would land
(:meth:`LandingModel.landing_m`) lies inside a demand, widened by ``pre_m`` / ``post_m``.
So at low speed the controller waits until the applicator has come up to the patch, and
at high speed it switches before the wheel reaches a known segment. When a wheel-found
patch starts behind the landing point, it cannot be covered from its first metre: the
controller says so (an :class:`Advisory` with the speed at which it would be) and counts
the untreated metres when the patch is finished.

Against chatter: once on, the applicator stays on for ``min_on_s``, and it is not
switched off when the next demand begins within ``merge_gap_m``.

Manual override always wins and every change of it is logged.
"""

from __future__ import annotations

import logging
import math
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass, field
from enum import StrEnum

from domain.landing import LandingModel
from domain.units import UnitSystem, format_length, format_speed
from domain.vocabulary import ApplicatorReason

log = logging.getLogger(__name__)

_PRIORITY = {
    ApplicatorReason.FRICTION: 0,
    ApplicatorReason.LOOKAHEAD: 1,
    ApplicatorReason.GIS: 2,
}


class ManualMode(StrEnum):
    """The operator's override: automatic control, or forced on / off."""

    AUTO = "auto"
    ON = "on"
    OFF = "off"


@dataclass(frozen=True)
class Zone:
    """A stretch of road to treat by default: a GIS segment or a look-ahead spot.

    ``start_m``/``end_m`` are road positions in the odometer coordinate of ``s_m``.
    ``zone_id`` identifies it across ticks (its position may be refined as GPS updates).
    """

    zone_id: str
    start_m: float
    end_m: float
    reason: ApplicatorReason

    def __post_init__(self) -> None:
        if not (math.isfinite(self.start_m) and math.isfinite(self.end_m)):
            raise ValueError(f"zone {self.zone_id!r}: start_m and end_m must be finite")
        if self.end_m < self.start_m:
            raise ValueError(
                f"zone {self.zone_id!r}: end_m {self.end_m} is before start_m {self.start_m}"
            )
        if self.reason not in (ApplicatorReason.GIS, ApplicatorReason.LOOKAHEAD):
            raise ValueError(f"zone {self.zone_id!r}: reason must be gis or lookahead")


@dataclass(frozen=True)
class ControlInput:
    """One tick: time (s), wheel odometer (m), speed, the wheel's decision, zones ahead.

    ``zones_complete``: ``segments`` and ``spots`` are all the zones there are now (the
    truck was located on its route, or located off every route): zones given earlier and
    missing here are forgotten, so a truck that leaves its route does not treat the route's
    segments by odometer. False (GPS lost): zones are added or updated, none forgotten.
    """

    t: float
    s_m: float
    speed_mps: float
    low_friction: bool
    segments: Sequence[Zone] = ()
    spots: Sequence[Zone] = ()
    manual: ManualMode = ManualMode.AUTO
    zones_complete: bool = False


@dataclass(frozen=True)
class ApplicatorCommand:
    on: bool
    reason: ApplicatorReason


@dataclass(frozen=True)
class Switch:
    """The applicator was commanded on or off (an applicator event)."""

    t: float
    s_m: float
    landing_m: float
    on: bool
    reason: ApplicatorReason


@dataclass(frozen=True)
class Advisory:
    """The truck is too fast to cover a wheel-found patch from its first metre."""

    t: float
    patch_start_m: float
    speed_mps: float
    cover_speed_mps: float
    predicted_untreated_m: float

    show_s: float = 10.0
    """how long the cab screen shows it"""

    def message(self, units: UnitSystem = UnitSystem.US) -> str:
        """What the cab screen says, in the screen's units."""
        return (
            f"too fast to treat the ice from its start: "
            f"{format_speed(self.speed_mps, units)}, about "
            f"{format_length(self.predicted_untreated_m, units)} untreated; "
            f"slow to {format_speed(self.cover_speed_mps, units)} to cover it"
        )


@dataclass(frozen=True)
class KnownIceAhead:
    """A fleet-reported slippery spot is ahead and the truck is faster than the speed at
    which its own wheel would cover ice from the first metre (if the spot has grown or
    moved): said once per spot, before the truck reaches it."""

    t: float
    spot_id: str
    distance_m: float
    speed_mps: float
    cover_speed_mps: float

    @property
    def show_s(self) -> float:
        """Shown until the truck reaches the spot at its present speed (at least 10 s), so
        the advice is still on the screen when it matters."""
        return max(10.0, self.distance_m / max(self.speed_mps, 1.0))

    def message(self, units: UnitSystem = UnitSystem.US) -> str:
        """What the cab screen says, in the screen's units."""
        return (
            f"known slippery spot {format_length(self.distance_m, units)} ahead at "
            f"{format_speed(self.speed_mps, units)}: slow to "
            f"{format_speed(self.cover_speed_mps, units)} "
            "so ice beyond it is treated from its start"
        )


@dataclass(frozen=True)
class FinishedPatch:
    """A wheel-found patch that the landing point has passed: how much was missed."""

    start_m: float
    end_m: float
    untreated_m: float


@dataclass
class ControlOutput:
    command: ApplicatorCommand
    switches: list[Switch] = field(default_factory=list)
    advisories: list[Advisory | KnownIceAhead] = field(default_factory=list)
    finished: list[FinishedPatch] = field(default_factory=list)


@dataclass(frozen=True)
class ControllerConfig:
    """Tuning of the controller; distances in metres, times in seconds."""

    landing: LandingModel
    detection_delay_s: float = 0.0
    """Estimator latency: a wheel decision at t marks the patch from s(t - this)."""
    pre_m: float = 0.5
    """Material starts landing this far before a demand's start."""
    post_m: float = 0.5
    """...and keeps landing this far past its end."""
    min_on_s: float = 0.5
    merge_gap_m: float = 3.0

    def __post_init__(self) -> None:
        for name in ("detection_delay_s", "pre_m", "post_m", "min_on_s", "merge_gap_m"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"controller {name} must be finite and >= 0, got {value}")


@dataclass
class _Demand:
    start_m: float
    end_m: float  # inf while a friction patch is still open
    reason: ApplicatorReason


class ApplicatorController:
    """Turns the wheel's decision, the route's zones and the operator into on/off commands."""

    def __init__(self, config: ControllerConfig) -> None:
        self.config = config
        self._landing = config.landing
        self._history: deque[tuple[float, float]] = deque()
        self._open_patch: _Demand | None = None
        self._patches: list[_Demand] = []
        self._zones: dict[str, _Demand] = {}
        self._warned_spots: set[str] = set()  # look-ahead spots already advised
        self._covered: list[list[float]] = []  # landed stretches [a, b]; last may be growing
        self._on = False
        self._reason = ApplicatorReason.NONE
        self._on_since_t = -math.inf
        self._manual = ManualMode.AUTO
        self._last: tuple[float, float] | None = None
        self.untreated_m = 0.0
        """Metres of wheel-found patches that got no material (running total)."""
        self.patches = 0

    @property
    def on(self) -> bool:
        return self._on

    @property
    def reason(self) -> ApplicatorReason:
        return self._reason

    def step(self, inp: ControlInput) -> ControlOutput:
        self._check(inp)
        x = self._landing.landing_m(inp.s_m, inp.speed_mps)
        out = ControlOutput(command=ApplicatorCommand(self._on, self._reason))
        self._track_friction(inp, x, out)
        if inp.zones_complete:
            self._zones = {}
        for zone in (*inp.segments, *inp.spots):
            self._zones[zone.zone_id] = _Demand(zone.start_m, zone.end_m, zone.reason)
        self._advise_known_ice(inp, out)
        want, reason = self._automatic(inp, x)
        if inp.manual is not self._manual:
            log.info("manual override %s -> %s at t=%.3f", self._manual, inp.manual, inp.t)
            self._manual = inp.manual
        if inp.manual is not ManualMode.AUTO:
            want, reason = inp.manual is ManualMode.ON, ApplicatorReason.MANUAL
        self._apply(inp, x, want, reason, out)
        self._finish(x, out)
        out.command = ApplicatorCommand(self._on, self._reason)
        return out

    # -- inputs -----------------------------------------------------------------------

    def _check(self, inp: ControlInput) -> None:
        for name in ("t", "s_m", "speed_mps"):
            if not math.isfinite(getattr(inp, name)):
                raise ValueError(f"control input {name} must be finite, got {getattr(inp, name)}")
        if inp.speed_mps < 0:
            raise ValueError(f"control input speed_mps must be >= 0, got {inp.speed_mps}")
        if self._last is not None:
            t0, s0 = self._last
            if inp.t < t0 or inp.s_m < s0:
                raise ValueError(
                    f"control input went backwards: t {t0} -> {inp.t}, s_m {s0} -> {inp.s_m}"
                )
        self._last = (inp.t, inp.s_m)
        self._history.append((inp.t, inp.s_m))
        horizon = inp.t - self.config.detection_delay_s - 1.0
        while len(self._history) > 2 and self._history[1][0] <= horizon:
            self._history.popleft()

    def _s_at(self, t: float) -> float:
        """Wheel odometer at an earlier time ``t`` (linear between ticks)."""
        prev = self._history[0]
        for cur in self._history:
            if cur[0] >= t:
                if cur[0] == prev[0]:
                    return cur[1]
                w = (t - prev[0]) / (cur[0] - prev[0])
                return prev[1] + max(0.0, w) * (cur[1] - prev[1])
            prev = cur
        return prev[1]

    def _track_friction(self, inp: ControlInput, x: float, out: ControlOutput) -> None:
        if inp.low_friction and self._open_patch is None:
            start = self._s_at(inp.t - self.config.detection_delay_s)
            self._open_patch = _Demand(start, math.inf, ApplicatorReason.FRICTION)
            self.patches += 1
            missing = self._missing(start, x)
            if missing > 0.01:
                out.advisories.append(
                    Advisory(
                        t=inp.t,
                        patch_start_m=start,
                        speed_mps=inp.speed_mps,
                        cover_speed_mps=self._landing.cover_speed_mps(
                            self.config.detection_delay_s
                        ),
                        predicted_untreated_m=missing,
                    )
                )
        elif not inp.low_friction and self._open_patch is not None:
            self._open_patch.end_m = max(inp.s_m, self._open_patch.start_m)
            self._patches.append(self._open_patch)
            self._open_patch = None

    def _advise_known_ice(self, inp: ControlInput, out: ControlOutput) -> None:
        cover = self._landing.cover_speed_mps(self.config.detection_delay_s)
        for spot in inp.spots:
            ahead_m = spot.start_m - inp.s_m
            if ahead_m <= 0 or spot.zone_id in self._warned_spots or inp.speed_mps <= cover:
                continue
            self._warned_spots.add(spot.zone_id)
            out.advisories.append(KnownIceAhead(inp.t, spot.zone_id, ahead_m, inp.speed_mps, cover))

    # -- decision ---------------------------------------------------------------------

    def _demands(self) -> list[_Demand]:
        demands = [*self._patches, *self._zones.values()]
        if self._open_patch is not None:
            demands.append(self._open_patch)
        return demands

    def _automatic(self, inp: ControlInput, x: float) -> tuple[bool, ApplicatorReason]:
        cfg = self.config
        covering = [d for d in self._demands() if d.start_m - cfg.pre_m <= x < d.end_m + cfg.post_m]
        if covering:
            best = min(covering, key=lambda d: _PRIORITY[d.reason])
            return True, best.reason
        if self._on and self._reason is not ApplicatorReason.MANUAL:
            if inp.t - self._on_since_t < cfg.min_on_s:
                return True, self._reason
            if any(x <= d.start_m - cfg.pre_m <= x + cfg.merge_gap_m for d in self._demands()):
                return True, self._reason
        return False, ApplicatorReason.NONE

    def _apply(
        self,
        inp: ControlInput,
        x: float,
        want: bool,
        reason: ApplicatorReason,
        out: ControlOutput,
    ) -> None:
        if want and not self._on:
            self._on, self._on_since_t = True, inp.t
            self._covered.append([x, x])
            out.switches.append(Switch(inp.t, inp.s_m, x, True, reason))
        elif not want and self._on:
            self._on = False
            self._covered[-1][1] = max(self._covered[-1][1], x)
            # an off switch says which treatment ended (or that the operator forced it)
            why = reason if reason is ApplicatorReason.MANUAL else self._reason
            out.switches.append(Switch(inp.t, inp.s_m, x, False, why))
        if self._on:
            self._covered[-1][1] = max(self._covered[-1][1], x)
        self._reason = reason

    # -- bookkeeping --------------------------------------------------------------------

    def _missing(self, start: float, x: float) -> float:
        """Metres of ``[start, x]`` behind the landing point ``x`` that got no material."""
        if x <= start:
            return 0.0
        covered = self._covered_length(start, x)
        if self._on:  # the running applicator also covers up to x from its front
            covered += max(0.0, x - max(start, self._covered[-1][1]))
        return max(0.0, (x - start) - covered)

    def _covered_length(self, a: float, b: float) -> float:
        return sum(max(0.0, min(b, hi) - max(a, lo)) for lo, hi in self._covered)

    def _finish(self, x: float, out: ControlOutput) -> None:
        """Retire demands the landing point has passed; count a patch's untreated metres."""
        post = self.config.post_m
        for patch in [p for p in self._patches if x >= p.end_m + post]:
            self._patches.remove(patch)
            untreated = (patch.end_m - patch.start_m) - self._covered_length(
                patch.start_m, patch.end_m
            )
            untreated = max(0.0, untreated)
            self.untreated_m += untreated
            out.finished.append(FinishedPatch(patch.start_m, patch.end_m, untreated))
        for key in [k for k, z in self._zones.items() if x >= z.end_m + post]:
            del self._zones[key]
        oldest = min((d.start_m for d in self._demands()), default=x)
        keep_from = min(oldest, x) - 1.0
        self._covered = [c for c in self._covered if c[1] >= keep_from or c is self._covered[-1]]
