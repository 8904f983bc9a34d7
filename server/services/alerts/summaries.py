"""An alert's one-line summary, written from its details in the server's units.

An alert stores facts (``details``, SI units: ``length_m``, ``last_speed_mps``); the
sentence people read is made here whenever it is shown or sent (the alerts API and page,
the delivery log, the webhook body, the e-mail), in ``FRICTIONMAP_UNITS``. So the map
refresh, which judges the spots and sees no settings, never writes a unit, and changing
the setting changes every summary alike. Lengths go through
:func:`domain.units.format_length`, like every other length the server shows.
"""

from __future__ import annotations

from collections.abc import Mapping
from datetime import UTC, datetime
from typing import Any

from domain.units import UnitSystem, format_length
from server.models.alerts import AlertKind


def summary(kind: str, details: Mapping[str, Any], units: UnitSystem) -> str:
    """The alert's summary in ``units``; a kind this server does not know gets its name."""
    if kind == AlertKind.UNTREATED_SPOT:
        return _spot(details, units)
    if kind == AlertKind.TRUCK_OFFLINE:
        return _offline(details)
    if kind == AlertKind.WHEEL_FLAGGED:
        return _wheel(details)
    return str(kind)


def _number(details: Mapping[str, Any], key: str) -> float | None:
    value = details.get(key)
    if isinstance(value, bool) or not isinstance(value, int | float):
        return None
    return float(value)


def _utc_hm(details: Mapping[str, Any], key: str) -> str | None:
    try:
        return f"{datetime.fromisoformat(str(details[key])).astimezone(UTC):%H:%M} UTC"
    except (KeyError, ValueError):
        return None


def _spot(details: Mapping[str, Any], units: UnitSystem) -> str:
    parts = []
    length_m = _number(details, "length_m")
    if length_m is not None:
        parts.append(format_length(length_m, units))
    min_mu = _number(details, "min_mu")
    if min_mu is not None:
        parts.append(f"min μ {min_mu:.2f}")
    found = f"found by {details.get('truck', '?')}"
    at = _utc_hm(details, "seen_at")
    parts.append(f"{found} at {at}" if at else found)
    return f"Untreated slippery spot on route {details.get('route', '?')}: " + ", ".join(parts)


def _offline(details: Mapping[str, Any]) -> str:
    silent_s = _number(details, "silent_s") or _number(details, "offline_after_s") or 0.0
    text = (
        f"Truck {details.get('truck', '?')} has sent nothing for {silent_s / 60:.0f} min "
        "during its shift"
    )
    last = _utc_hm(details, "last_report_at")
    return f"{text} (last report {last})" if last else text


def _wheel(details: Mapping[str, Any]) -> str:
    figures = ", ".join(
        f"{label} {value:+.3f}" if label == "bias" else f"{label} {value:.3f}"
        for label in ("bias", "gain")
        if (value := _number(details, label)) is not None
    )
    text = f"Friction wheel of {details.get('truck', '?')} drifts from the fleet"
    return f"{text} ({figures})" if figures else text
