"""Upload records in PostgreSQL COPY formats, and the batch's content digest.

Observations go as binary COPY: timestamps as microseconds since 2000-01-01, μ and
speeds as float4, the point as EWKB. Formatting a row costs a few struct packs, and the
database parses binary faster than text (bench/README.md). Rows are formatted without
the per-batch values (run id, receipt time), which come last in each row, so the same
bytes also serve as the batch's canonical content for the idempotency digest.
Events, a handful per batch, go as COPY text.
"""

from __future__ import annotations

import hashlib
import struct
from dataclasses import dataclass
from datetime import UTC, datetime, timedelta
from functools import lru_cache

from domain.upload import UploadBatch

OBSERVATION_COLUMNS = (
    "t, fix_time, geom, mu, speed_mps, heading_deg, applicator_on, applicator_reason, "
    "quality, calibration_id, alt_m, spread_rate_kg_per_lane_km, run_id, received_at"
)
EVENT_COLUMNS = "run_id, t, received_at, event, reason, geom"

PG_EPOCH = datetime(2000, 1, 1, tzinfo=UTC)
_US = timedelta(microseconds=1)
_HEADER = b"PGCOPY\n\xff\r\n\x00" + struct.pack(">ii", 0, 0)
_TRAILER = struct.pack(">h", -1)
_NCOLS = struct.pack(">h", 14)
_NULL = struct.pack(">i", -1)
_TS = struct.Struct(">iq")
_F4 = struct.Struct(">if")
_POINT = struct.Struct("<BIIdd")
_EWKB_POINT_4326 = 0x20000001  # point type with the "has SRID" flag
_GEOM_LEN = struct.pack(">i", _POINT.size)
_VARCHAR_OID = 1043
TEXT_NULL = "\\N"
_ESCAPES = str.maketrans({"\\": "\\\\", "\t": "\\t", "\n": "\\n", "\r": "\\r"})


def ewkb_point(lon: float, lat: float) -> bytes:
    """EWKB of a 2-D point in SRID 4326."""
    return _POINT.pack(1, _EWKB_POINT_4326, 4326, lon, lat)


def ewkb_point_hex(lon: float, lat: float) -> str:
    return ewkb_point(lon, lat).hex()


def pg_microseconds(t: datetime) -> int:
    """A timestamptz in PostgreSQL's binary form: microseconds since 2000-01-01 UTC."""
    return (t - PG_EPOCH) // _US


def _varchar(value: str | None) -> bytes:
    if value is None:
        return _NULL
    data = value.encode()
    return struct.pack(">i", len(data)) + data


@lru_cache(maxsize=256)
def _flag_and_reason(on: bool, reason: str) -> bytes:
    return struct.pack(">ib", 1, on) + _varchar(reason)


@lru_cache(maxsize=256)
def _varchar_array(values: tuple[str, ...]) -> bytes:
    if not values:
        body = struct.pack(">iiI", 0, 0, _VARCHAR_OID)
    else:
        body = struct.pack(">iiIii", 1, 0, _VARCHAR_OID, len(values), 1)
        body += b"".join(_varchar(v) for v in values)
    return struct.pack(">i", len(body)) + body


@dataclass(frozen=True)
class ObservationRows:
    """The batch's observations as binary-COPY row bodies (without run id and receipt).

    ``altitudes`` holds each row's ``alt_m`` field apart from its body, so the content
    digest of a batch without altitudes is what it was before the column existed (a
    truck retrying across a server upgrade is not refused as a conflict); ``rates``
    holds the optional spread rate the same way."""

    bodies: list[bytes]
    altitudes: list[bytes]
    rates: list[bytes]

    def copy_data(self, run_id: int, received_at: datetime) -> bytes:
        """The complete binary COPY stream, columns ``OBSERVATION_COLUMNS``."""
        tail = struct.pack(">iqiq", 8, run_id, 8, pg_microseconds(received_at))
        if not self.bodies:
            return b""
        rows = [
            body + alt + rate
            for body, alt, rate in zip(self.bodies, self.altitudes, self.rates, strict=True)
        ]
        return _HEADER + _NCOLS + (tail + _NCOLS).join(rows) + tail + _TRAILER


def observation_rows(batch: UploadBatch) -> ObservationRows:
    """Format every observation once; see the module docstring."""
    cal = _varchar(batch.calibration_id)
    pack_ts, pack_f4, pack_point = _TS.pack, _F4.pack, _POINT.pack
    epoch, us = PG_EPOCH, _US
    bodies, altitudes, rates = [], [], []
    for o in batch.observations:
        altitudes.append(_NULL if o.alt_m is None else pack_f4(4, o.alt_m))
        rate = o.spread_rate_kg_per_lane_km
        rates.append(_NULL if rate is None else pack_f4(4, rate))
        fix, speed, heading = o.fix_time, o.speed_mps, o.heading_deg
        bodies.append(
            b"".join(
                (
                    pack_ts(8, (o.t - epoch) // us),
                    _NULL if fix is None else pack_ts(8, (fix - epoch) // us),
                    _GEOM_LEN,
                    pack_point(1, _EWKB_POINT_4326, 4326, o.lon, o.lat),
                    pack_f4(4, o.mu),
                    _NULL if speed is None else pack_f4(4, speed),
                    _NULL if heading is None else pack_f4(4, heading),
                    _flag_and_reason(o.applicator_on, o.applicator_reason.value),
                    _varchar_array(tuple([q.value for q in o.quality])),
                    cal,
                )
            )
        )
    return ObservationRows(bodies, altitudes, rates)


def _text(value: str | None) -> str:
    return TEXT_NULL if value is None else value.translate(_ESCAPES)


def event_rows(run_id: int, batch: UploadBatch, received_at: datetime) -> bytes:
    """The batch's applicator events as COPY text, columns ``EVENT_COLUMNS``."""
    rx = received_at.isoformat()
    lines = []
    for e in batch.events:
        geom = TEXT_NULL if e.lat is None or e.lon is None else ewkb_point_hex(e.lon, e.lat)
        lines.append(f"{run_id}\t{e.t.isoformat()}\t{rx}\t{e.event}\t{e.reason.value}\t{geom}\n")
    return "".join(lines).encode()


def content_digest(batch: UploadBatch, rows: ObservationRows) -> str:
    """SHA-256 of the batch's content as it is stored: equal content, equal digest, however
    it was serialised (key order, ``Z`` or ``+00:00``, ``0.5`` or ``0.50``)."""
    h = hashlib.sha256()
    header = (str(batch.batch_id), batch.run_id, _text(batch.calibration_id))
    h.update("\t".join(header).encode() + b"\n")
    for body, alt, rate in zip(rows.bodies, rows.altitudes, rows.rates, strict=True):
        h.update(body)
        if alt != _NULL:
            h.update(b"alt" + alt)
        if rate != _NULL:
            h.update(b"spread" + rate)
    for e in batch.events:
        lat_lon = TEXT_NULL if e.lat is None else f"{e.lat!r} {e.lon!r}"
        h.update(f"{e.t.isoformat()}\t{e.event}\t{e.reason.value}\t{lat_lon}\n".encode())
    return h.hexdigest()
