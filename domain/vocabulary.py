"""The domain's fixed lists and defaults, defined once."""

from __future__ import annotations

from enum import StrEnum

MU_THRESHOLD_DEFAULT = 0.4
"""Friction coefficient below which the applicator is switched on (report §3.1)."""


APPLICATOR_DELAY_S_DEFAULT = 0.387
"""Applicator hardware delay, command to material on the road (s): fitted so that a
zero-velocity applicator driven by the friction wheel covers patches up to 25 mph with
the report's ~150 ms detection delay and L = 6 m (report §3.3-3.5, Fig 3.20)."""

CONVENTIONAL_DROP_HEIGHT_M_DEFAULT = 1.35
"""Fall height of a conventional spinner's material (m): fitted to the report's +20 ft
lag at about 26 mph (§3.3); the material keeps the truck's speed while it falls."""


class SegmentKind(StrEnum):
    """Kinds of treatment segment that get default applicator use (report §3.6)."""

    CURVE = "curve"
    GRADE = "grade"
    STOP_SIGN = "stop_sign"
    TRAFFIC_LIGHT = "traffic_light"
    BRIDGE = "bridge"
    INTERSECTION = "intersection"
    WIND_DRIFT = "wind_drift"
    CUSTOM = "custom"


class ApplicatorReason(StrEnum):
    """Why the applicator is on (or was switched)."""

    FRICTION = "friction"
    GIS = "gis"
    LOOKAHEAD = "lookahead"
    MANUAL = "manual"
    NONE = "none"


class ApplicatorKind(StrEnum):
    """Applicator hardware (report §3.3)."""

    ZERO_VELOCITY = "zero_velocity"
    CONVENTIONAL = "conventional"


class QualityFlag(StrEnum):
    """Flags attached to a friction observation."""

    NO_FIX = "no_fix"
    DEAD_RECKONED = "dead_reckoned"
    ACCEL_FALLBACK = "accel_fallback"
    SENSOR_GAP = "sensor_gap"
    CALIBRATED = "calibrated"


class TreatmentStatus(StrEnum):
    """How much of a slippery spot the applicator's material covered."""

    FULLY = "fully"
    PARTLY = "partly"
    NOT = "not"
