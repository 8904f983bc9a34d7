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
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from datetime import UTC, datetime, timedelta
from functools import lru_cache
from uuid import UUID

from domain.upload import ApplicatorEventIn, ObservationIn, UploadBatch

OBSERVATION_COLUMNS = (
    "t, fix_time, geom, mu, speed_mps, heading_deg, applicator_on, applicator_reason, "
    "quality, calibration_id, alt_m, spread_rate_kg_per_lane_km, run_id, received_at, truck_id"
)
EVENT_COLUMNS = "run_id, t, received_at, event, reason, geom, truck_id"

PG_EPOCH = datetime(2000, 1, 1, tzinfo=UTC)
_US = timedelta(microseconds=1)
COPY_HEADER = b"PGCOPY\n\xff\r\n\x00" + struct.pack(">ii", 0, 0)
COPY_TRAILER = struct.pack(">h", -1)
ROW_HEAD = struct.pack(">h", 15)
NULL_FIELD = struct.pack(">i", -1)
_TS = struct.Struct(">iq")
_F4 = struct.Struct(">if")
_POINT = struct.Struct("<BIIdd")
EWKB_POINT_4326 = 0x20000001  # point type with the "has SRID" flag
_GEOM_LEN = struct.pack(">i", _POINT.size)
_VARCHAR_OID = 1043
TEXT_NULL = "\\N"
_ESCAPES = str.maketrans({"\\": "\\\\", "\t": "\\t", "\n": "\\n", "\r": "\\r"})


def ewkb_point(lon: float, lat: float) -> bytes:
    """EWKB of a 2-D point in SRID 4326."""
    return _POINT.pack(1, EWKB_POINT_4326, 4326, lon, lat)


def ewkb_point_hex(lon: float, lat: float) -> str:
    return ewkb_point(lon, lat).hex()


def pg_microseconds(t: datetime) -> int:
    """A timestamptz in PostgreSQL's binary form: microseconds since 2000-01-01 UTC."""
    return (t - PG_EPOCH) // _US


def varchar(value: str | None) -> bytes:
    """A varchar COPY field (length and UTF-8), or NULL."""
    if value is None:
        return NULL_FIELD
    data = value.encode()
    return struct.pack(">i", len(data)) + data


@lru_cache(maxsize=256)
def flag_and_reason(on: bool, reason: str) -> bytes:
    """The fields ``applicator_on, applicator_reason`` together (a few values, cached)."""
    return struct.pack(">ib", 1, on) + varchar(reason)


@lru_cache(maxsize=256)
def varchar_array(values: tuple[str, ...]) -> bytes:
    """A ``varchar[]`` COPY field (the quality flags)."""
    if not values:
        body = struct.pack(">iiI", 0, 0, _VARCHAR_OID)
    else:
        body = struct.pack(">iiIii", 1, 0, _VARCHAR_OID, len(values), 1)
        body += b"".join(varchar(v) for v in values)
    return struct.pack(">i", len(body)) + body


@dataclass(frozen=True)
class ObservationRows:
    """The batch's observations as binary-COPY row bodies (without run id and receipt).

    ``altitudes`` holds each row's ``alt_m`` field apart from its body, so the content
    digest of a batch without altitudes is what it was before the column existed (a
    truck retrying across a server upgrade is not refused as a conflict)."""

    bodies: list[bytes]
    altitudes: list[bytes]
    rates: list[bytes]

    def copy_data(self, run_id: int, truck_id: int, received_at: datetime) -> bytes:
        """The complete binary COPY stream, columns ``OBSERVATION_COLUMNS``."""
        tail = row_tail(run_id, truck_id, received_at)
        if not self.bodies:
            return b""
        if self._no_optional():  # the common batch: one join, no row built apart
            end = NULL_FIELD + NULL_FIELD + tail
            return COPY_HEADER + ROW_HEAD + (end + ROW_HEAD).join(self.bodies) + end + COPY_TRAILER
        rows = [
            body + alt + rate
            for body, alt, rate in zip(self.bodies, self.altitudes, self.rates, strict=True)
        ]
        return COPY_HEADER + ROW_HEAD + (tail + ROW_HEAD).join(rows) + tail + COPY_TRAILER

    def digest_bytes(self) -> bytes:
        """What the content digest covers: each body, ``alt`` + altitude when given, and
        ``spread`` + spread rate when given."""
        if self._no_optional():
            return b"".join(self.bodies)
        return b"".join(
            body
            + (b"" if alt == NULL_FIELD else b"alt" + alt)
            + (b"" if rate == NULL_FIELD else b"spread" + rate)
            for body, alt, rate in zip(self.bodies, self.altitudes, self.rates, strict=True)
        )

    def _no_optional(self) -> bool:
        """No row has an altitude or a spread rate."""
        return self.altitudes.count(NULL_FIELD) == len(self.altitudes) and self.rates.count(
            NULL_FIELD
        ) == len(self.rates)


def observation_rows(batch: UploadBatch) -> ObservationRows:
    """Format every observation once; see the module docstring."""
    cal = varchar(batch.calibration_id)
    pack_ts, pack_f4, pack_point = _TS.pack, _F4.pack, _POINT.pack
    epoch, us = PG_EPOCH, _US
    bodies, altitudes, rates = [], [], []
    for o in batch.observations:
        altitudes.append(NULL_FIELD if o.alt_m is None else pack_f4(4, o.alt_m))
        rate = o.spread_rate_kg_per_lane_km
        rates.append(NULL_FIELD if rate is None else pack_f4(4, rate))
        fix, speed, heading = o.fix_time, o.speed_mps, o.heading_deg
        bodies.append(
            b"".join(
                (
                    pack_ts(8, (o.t - epoch) // us),
                    NULL_FIELD if fix is None else pack_ts(8, (fix - epoch) // us),
                    _GEOM_LEN,
                    pack_point(1, EWKB_POINT_4326, 4326, o.lon, o.lat),
                    pack_f4(4, o.mu),
                    NULL_FIELD if speed is None else pack_f4(4, speed),
                    NULL_FIELD if heading is None else pack_f4(4, heading),
                    flag_and_reason(o.applicator_on, o.applicator_reason.value),
                    varchar_array(tuple([q.value for q in o.quality])),
                    cal,
                )
            )
        )
    return ObservationRows(bodies, altitudes, rates)


def _text(value: str | None) -> str:
    return TEXT_NULL if value is None else value.translate(_ESCAPES)


def row_tail(run_id: int, truck_id: int, received_at: datetime) -> bytes:
    """The per-batch fields ending every observation row: run id, receipt, truck id."""
    return struct.pack(">iqiqii", 8, run_id, 8, pg_microseconds(received_at), 4, truck_id)


def event_rows(
    run_id: int, truck_id: int, events: Sequence[ApplicatorEventIn], received_at: datetime
) -> bytes:
    """Applicator events as COPY text, columns ``EVENT_COLUMNS``."""
    rx = received_at.isoformat()
    lines = []
    for e in events:
        geom = TEXT_NULL if e.lat is None or e.lon is None else ewkb_point_hex(e.lon, e.lat)
        lines.append(
            f"{run_id}\t{e.t.isoformat()}\t{rx}\t{e.event}\t{e.reason.value}\t{geom}\t{truck_id}\n"
        )
    return "".join(lines).encode()


def content_digest(
    batch_id: UUID,
    run_id: str,
    calibration_id: str | None,
    observations: bytes,
    events: Sequence[ApplicatorEventIn],
) -> str:
    """SHA-256 of the batch's content as it is stored: equal content, equal digest, however
    it was serialised (key order, ``Z`` or ``+00:00``, ``0.5`` or ``0.50``, format 1 or 2).
    ``observations`` is every row's body followed by ``alt`` and its altitude when it has
    one (``ObservationRows.digest_bytes``)."""
    h = hashlib.sha256()
    header = (str(batch_id), run_id, _text(calibration_id))
    h.update("\t".join(header).encode() + b"\n")
    h.update(observations)
    for e in events:
        lat_lon = TEXT_NULL if e.lat is None else f"{e.lat!r} {e.lon!r}"
        h.update(f"{e.t.isoformat()}\t{e.event}\t{e.reason.value}\t{lat_lon}\n".encode())
    return h.hexdigest()


@dataclass(frozen=True)
class Position:
    """A truck's position and state at one observation (what ``trucks.last_*`` keep)."""

    time: datetime
    lon: float
    lat: float
    mu: float
    speed_mps: float | None
    heading_deg: float | None
    applicator_on: bool
    applicator_reason: str


@dataclass(frozen=True)
class PreparedBatch:
    """A checked batch in either format, its rows formatted, ready for ``ingest``."""

    batch_id: UUID
    run_id: str
    calibration_id: str | None
    observation_count: int
    events: Sequence[ApplicatorEventIn]
    first_t: datetime
    last_t: datetime
    months: list[tuple[int, int]]
    """(year, month) of the observations' partitions (UTC)."""
    digest: str
    newest_position: Position | None
    copy_rows: Callable[[int, int, datetime], bytes]
    """(run id, truck id, receipt) -> the observations' binary COPY stream (b"" if none)."""
    observation_times: Callable[[], list[datetime]]


def newest_position(
    observations: Sequence[ObservationIn], received_at: datetime, tolerance_s: float
) -> Position | None:
    """The newest observation by position time (GPS fix, else device time), ignoring
    fixes dated after receipt plus ``tolerance_s``."""
    horizon = received_at + timedelta(seconds=tolerance_s)
    usable = [o for o in observations if (o.fix_time or o.t) <= horizon]
    o = max(usable, key=lambda o: o.fix_time or o.t, default=None)
    if o is None:
        return None
    return Position(
        o.fix_time or o.t, o.lon, o.lat, o.mu, o.speed_mps, o.heading_deg,
        o.applicator_on, o.applicator_reason.value,
    )  # fmt: skip


def prepare_v1(batch: UploadBatch, received_at: datetime, tolerance_s: float) -> PreparedBatch:
    """An ``upload-batch/1`` batch (validated by pydantic) ready for ``ingest``."""
    rows = observation_rows(batch)
    times = [r.t for records in (batch.observations, batch.events) for r in records]
    months = sorted(
        {(o.t.astimezone(UTC).year, o.t.astimezone(UTC).month) for o in batch.observations}
    )
    return PreparedBatch(
        batch_id=batch.batch_id,
        run_id=batch.run_id,
        calibration_id=batch.calibration_id,
        observation_count=len(batch.observations),
        events=batch.events,
        first_t=min(times),
        last_t=max(times),
        months=months,
        digest=content_digest(
            batch.batch_id, batch.run_id, batch.calibration_id, rows.digest_bytes(), batch.events
        ),
        newest_position=newest_position(batch.observations, received_at, tolerance_s),
        copy_rows=rows.copy_data,
        observation_times=lambda: [o.t for o in batch.observations],
    )
