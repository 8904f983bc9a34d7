"""Query parameters of the feed, each defined once: parsed here, described in /ogc/api.

Every endpoint names the parameters it takes; any other parameter is a 400 (OGC API -
Features /req/core/query-param-unknown), and so is a bad value (/query-param-invalid).
A ``limit`` above the maximum is not an error: it is served as the maximum.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from datetime import UTC, datetime
from typing import Any

from starlette.datastructures import QueryParams

from server.errors import BadRequestError, FieldProblem

DEFAULT_LIMIT = 100
MAX_LIMIT = 1000
MAX_OFFSET = 1_000_000
FORMATS = ("json", "html")

BBox = tuple[float, float, float, float]

PARAMETERS: dict[str, dict[str, Any]] = {
    "f": {
        "description": "The format of the answer: json (GeoJSON for features) or html. "
        "Without it, the Accept header decides (JSON unless text/html is preferred).",
        "schema": {"type": "string", "enum": list(FORMATS)},
    },
    "bbox": {
        "description": "Only features whose geometry intersects this box: west,south,east,north "
        "in degrees of WGS 84 longitude/latitude (CRS84); six numbers (with heights) are "
        "accepted and the heights ignored. West > east crosses the antimeridian.",
        "schema": {"type": "array", "minItems": 4, "maxItems": 6, "items": {"type": "number"}},
        "style": "form",
        "explode": False,
    },
    "datetime": {
        "description": "An RFC 3339 date-time with a time zone, or an interval start/end with "
        "'..' (or nothing) for an open end. Only features whose time intersects it.",
        "schema": {"type": "string"},
    },
    "limit": {
        "description": f"Page size: 1..{MAX_LIMIT} (larger values are served as {MAX_LIMIT}).",
        "schema": {"type": "integer", "minimum": 1, "maximum": MAX_LIMIT, "default": DEFAULT_LIMIT},
    },
    "offset": {
        "description": "Features to skip (the next and prev links carry it).",
        "schema": {"type": "integer", "minimum": 0, "maximum": MAX_OFFSET, "default": 0},
    },
}

ITEMS_PARAMS = ("f", "bbox", "datetime", "limit", "offset")
TILE_PARAMS = ("datetime",)
PLAIN_PARAMS = ("f",)


def _bad(name: str, message: str, kind: str = "value_error") -> BadRequestError:
    return BadRequestError(
        f"{name}: {message}", [FieldProblem(field=name, message=message, type=kind)]
    )


def check_known(query: QueryParams, allowed: tuple[str, ...]) -> None:
    """400 naming the first parameter this endpoint does not take, or given twice."""
    for name in query:
        if name not in allowed:
            known = ", ".join(allowed)
            raise _bad(name, f"unknown parameter (this endpoint takes: {known})", "unknown")
        if len(query.getlist(name)) > 1:
            raise _bad(name, "given more than once", "repeated")


def parse_bbox(value: str | None) -> list[BBox] | None:
    """The box as one or two (west, south, east, north) boxes; two across the antimeridian."""
    if value is None:
        return None
    parts = value.split(",")
    try:
        nums = [float(p) for p in parts]
    except ValueError:
        raise _bad("bbox", f"{value!r} is not 4 or 6 comma-separated numbers") from None
    if len(nums) not in (4, 6) or not all(math.isfinite(v) for v in nums):
        raise _bad("bbox", f"{value!r} is not 4 or 6 comma-separated finite numbers")
    w, s, e, n = (nums[0], nums[1], nums[2], nums[3]) if len(nums) == 4 else (*nums[:2], *nums[3:5])
    if not (-180 <= w <= 180 and -180 <= e <= 180 and -90 <= s <= n <= 90):
        raise _bad("bbox", "need longitudes in -180..180 and -90 <= south <= north <= 90")
    if w <= e:
        return [(w, s, e, n)]
    return [(w, s, 180.0, n), (-180.0, s, e, n)]


@dataclass(frozen=True)
class Interval:
    """``datetime`` as [start, end]; ``None`` for an open end; an instant has start == end."""

    start: datetime | None
    end: datetime | None


def _instant(text: str) -> datetime:
    try:
        t = datetime.fromisoformat(text)
    except ValueError:
        raise _bad("datetime", f"{text!r} is not an RFC 3339 date-time") from None
    if t.tzinfo is None:
        raise _bad("datetime", f"{text!r} has no time zone; add Z or an offset", "timezone_aware")
    try:
        return t.astimezone(UTC)
    except OverflowError:
        raise _bad("datetime", f"{text!r} is outside the years 1..9999 in UTC") from None


def parse_datetime(value: str | None) -> Interval | None:
    if value is None:
        return None
    if "/" not in value:
        t = _instant(value)
        return Interval(t, t)
    first, _, second = value.partition("/")
    if "/" in second:
        raise _bad("datetime", f"{value!r}: an interval has one '/'")
    start = None if first in ("", "..") else _instant(first)
    end = None if second in ("", "..") else _instant(second)
    if start is not None and end is not None and start > end:
        raise _bad("datetime", f"{value!r}: the start is after the end", "out_of_order")
    return Interval(start, end)


def parse_int(query: QueryParams, name: str, default: int, low: int, high: int | None) -> int:
    """An integer parameter in low..high; above ``high`` clamps only for ``limit``."""
    raw = query.get(name)
    if raw is None:
        return default
    try:
        value = int(raw)
    except ValueError:
        raise _bad(name, f"{raw!r} is not an integer") from None
    if value < low:
        raise _bad(name, f"must be >= {low}, got {value}", "greater_than_equal")
    if high is not None and value > high:
        if name == "limit":
            return high
        raise _bad(name, f"must be <= {high}, got {value}", "less_than_equal")
    return value


def wants_html(query: QueryParams, accept: str | None) -> bool:
    """``f`` if given, else whether the Accept header prefers text/html to JSON."""
    f = query.get("f")
    if f is not None:
        if f not in FORMATS:
            raise _bad("f", f"unknown format {f!r}; use one of {', '.join(FORMATS)}", "enum")
        return f == "html"
    weights: dict[str, float] = {}
    for item in (accept or "").split(","):
        media, *opts = (p.strip() for p in item.split(";"))
        q = 1.0
        for opt in opts:
            if opt.startswith("q="):
                try:
                    q = float(opt[2:])
                except ValueError:
                    q = 0.0
        weights[media.lower()] = max(q, weights.get(media.lower(), 0.0))
    html = weights.get("text/html", 0.0)
    json_q = max(
        weights.get("application/json", 0.0),
        weights.get("application/geo+json", 0.0),
        weights.get("*/*", 0.0) if html == 0.0 else 0.0,
    )
    return html > 0.0 and html >= json_q
