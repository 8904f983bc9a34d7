"""What the operator set on the cab screen: the mode, the manual override, map recording.

One owner for the operator's choices (:class:`OperatorState`); the control stage reads
:meth:`OperatorState.manual_for_controller`, the GPS loop feeds the map recording, and the
screen shows the last advisory for its own show time (at least ``ADVISORY_SHOW_S``) of
wall-clock time (a display matter only: nothing here lands in data).
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from domain.vocabulary import SegmentKind
from edge_agent.control import ManualMode
from edge_agent.gps import Fix, Position

log = logging.getLogger(__name__)

ADVISORY_SHOW_S = 10.0
MARK_KINDS = (
    SegmentKind.STOP_SIGN,
    SegmentKind.BRIDGE,
    SegmentKind.INTERSECTION,
    SegmentKind.TRAFFIC_LIGHT,
    SegmentKind.WIND_DRIFT,
)


class Mode:
    STOPPED = "stopped"
    AUTO = "auto"
    MAP = "map"
    ALL = (STOPPED, AUTO, MAP)


@dataclass
class MapRecording:
    """Map-creation mode (report Fig 3.22-3.23): the GPS track and one-tap marks."""

    started_at: float
    track: list[tuple[float, float, float, float | None]] = field(default_factory=list)
    """(t, lat, lon, altitude_m) per fix."""
    marks: list[dict[str, Any]] = field(default_factory=list)

    def geojson(self, truck_id: str) -> dict[str, Any]:
        features: list[dict[str, Any]] = [
            {
                "type": "Feature",
                "geometry": {
                    "type": "LineString",
                    "coordinates": [
                        [lon, lat, alt if alt is not None else 0.0]
                        for _, lat, lon, alt in self.track
                    ],
                },
                "properties": {"kind": "route", "truck": truck_id},
            }
        ]
        for m in self.marks:
            features.append(
                {
                    "type": "Feature",
                    "geometry": {"type": "Point", "coordinates": [m["lon"], m["lat"]]},
                    "properties": {"kind": m["kind"], "t": m["t"]},
                }
            )
        return {"type": "FeatureCollection", "features": features}


class OperatorState:
    """The operator's mode, manual override, map recording and the advisory on show."""

    def __init__(self, clock: Callable[[], float]) -> None:
        self._clock = clock
        self.mode = Mode.AUTO
        self.manual = ManualMode.AUTO
        self.recording: MapRecording | None = None
        self.last_recording: MapRecording | None = None
        self._advisory: tuple[str, float] | None = None

    def manual_for_controller(self) -> ManualMode:
        """The override the controller obeys: the operator's, else off unless in auto mode."""
        if self.manual is not ManualMode.AUTO:
            return self.manual
        return ManualMode.AUTO if self.mode == Mode.AUTO else ManualMode.OFF

    def set_mode(self, mode: str) -> None:
        if mode not in Mode.ALL:
            raise ValueError(f"mode must be one of {Mode.ALL}, got {mode!r}")
        log.info("operator: mode %s -> %s", self.mode, mode)
        if mode == Mode.MAP and self.recording is None:
            self.recording = MapRecording(started_at=time.time())  # names the draft file
        if mode != Mode.MAP and self.recording is not None:
            self.last_recording, self.recording = self.recording, None
        self.mode = mode

    def set_manual(self, manual: ManualMode) -> None:
        log.info("operator: manual override %s -> %s", self.manual, manual)
        self.manual = manual

    def on_fix(self, fix: Fix) -> None:
        if self.recording is not None:
            self.recording.track.append((fix.t, fix.lat, fix.lon, fix.altitude_m))

    def mark(self, kind: str, position: Position | None) -> dict[str, Any]:
        """One tap in map-creation mode: ``position`` marked as ``kind``."""
        try:
            seg = SegmentKind(kind)
        except ValueError:
            raise ValueError(f"unknown mark {kind!r}; expected one of {MARK_KINDS}") from None
        if self.recording is None:
            raise ValueError("marks are taken in map-creation mode only")
        if position is None:
            raise ValueError("no GPS position to mark")
        mark = {"kind": seg.value, "lat": position.lat, "lon": position.lon, "t": position.t}
        self.recording.marks.append(mark)
        log.info("operator: marked %s at %.6f, %.6f", seg.value, position.lat, position.lon)
        return mark

    def advise(self, message: str, show_s: float = ADVISORY_SHOW_S) -> None:
        log.warning("advisory: %s", message)
        self._advisory = (message, self._clock() + show_s)

    @property
    def advisory(self) -> str | None:
        """The last advisory while it is on show."""
        if self._advisory and self._clock() < self._advisory[1]:
            return self._advisory[0]
        return None
