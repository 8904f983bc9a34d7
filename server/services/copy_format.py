"""Upload records as PostgreSQL COPY text, formatted in one pass.

psycopg's per-row ``Copy.write_row`` costs several times more CPU than formatting the
rows here (bench/README.md); the values are few and simple: enum values and numbers
need no escaping, free text (``calibration_id``) is escaped, NULL is ``\\N``.
"""

from __future__ import annotations

import struct
from datetime import datetime

from domain.upload import UploadBatch

OBSERVATION_COLUMNS = (
    "run_id, t, fix_time, received_at, geom, mu, speed_mps, heading_deg, "
    "applicator_on, applicator_reason, quality, calibration_id"
)
EVENT_COLUMNS = "run_id, t, received_at, event, reason, geom"

_POINT = struct.Struct("<BIIdd")
_EWKB_POINT_4326 = 0x20000001  # point type with the "has SRID" flag
NULL = "\\N"
_ESCAPES = str.maketrans({"\\": "\\\\", "\t": "\\t", "\n": "\\n", "\r": "\\r"})


def ewkb_point_hex(lon: float, lat: float) -> str:
    """Hex EWKB of a 2-D point in SRID 4326 (what PostGIS parses fastest from COPY)."""
    return _POINT.pack(1, _EWKB_POINT_4326, 4326, lon, lat).hex()


def text_value(value: str | None) -> str:
    """A free-text value in COPY text format."""
    return NULL if value is None else value.translate(_ESCAPES)


def observation_rows(run_id: int, batch: UploadBatch, received_at: datetime) -> bytes:
    """The batch's observations, one COPY text line each, columns ``OBSERVATION_COLUMNS``."""
    head = f"{run_id}\t"
    tail = f"\t{text_value(batch.calibration_id)}\n"
    rx = f"\t{received_at.isoformat()}\t"
    pack = _POINT.pack
    lines = []
    for o in batch.observations:
        fix, speed, heading = o.fix_time, o.speed_mps, o.heading_deg
        lines.append(
            f"{head}{o.t.isoformat()}\t{NULL if fix is None else fix.isoformat()}{rx}"
            f"{pack(1, _EWKB_POINT_4326, 4326, o.lon, o.lat).hex()}\t{o.mu!r}\t"
            f"{NULL if speed is None else repr(speed)}\t"
            f"{NULL if heading is None else repr(heading)}\t"
            f"{'t' if o.applicator_on else 'f'}\t{o.applicator_reason.value}\t"
            f"{{{','.join([q.value for q in o.quality])}}}{tail}"
        )
    return "".join(lines).encode()


def event_rows(run_id: int, batch: UploadBatch, received_at: datetime) -> bytes:
    """The batch's applicator events, columns ``EVENT_COLUMNS``."""
    rx = received_at.isoformat()
    lines = []
    for e in batch.events:
        geom = NULL if e.lat is None or e.lon is None else ewkb_point_hex(e.lon, e.lat)
        lines.append(f"{run_id}\t{e.t.isoformat()}\t{rx}\t{e.event}\t{e.reason.value}\t{geom}\n")
    return "".join(lines).encode()
