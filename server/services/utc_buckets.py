"""UTC hour and day boundaries: the buckets the map's aggregates (``piece_state``,
``map_refresh``) and the material tally (``material``) are kept in."""

from __future__ import annotations

from datetime import UTC, datetime, timedelta

HOUR = timedelta(hours=1)
DAY = timedelta(days=1)


def floor_utc(t: datetime, unit: timedelta = HOUR) -> datetime:
    """The start of the UTC hour (or, with ``unit=DAY``, day) that ``t`` falls in."""
    t = t.astimezone(UTC)
    if unit == DAY:
        return t.replace(hour=0, minute=0, second=0, microsecond=0)
    return t.replace(minute=0, second=0, microsecond=0)


def ceil_utc(t: datetime, unit: timedelta = HOUR) -> datetime:
    """``t`` itself when it is on a UTC hour (day) boundary, else the next boundary."""
    f = floor_utc(t, unit)
    return f if f == t else f + unit
