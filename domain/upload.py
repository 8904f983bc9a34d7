"""Wire format of a truck's upload batch: defined once, imported by the agent and the server.

Three clocks are kept apart: ``t`` is device time (when the truck sampled), ``fix_time``
the GPS fix the position comes from, and the server stamps its own receipt time.
Times are timezone-aware datetimes (ISO 8601 with an offset on the wire; naive times
are refused because they are ambiguous).

Bounds (a batch that breaks one is refused whole with a 422 naming the record):

* every time is at or after ``EARLIEST_TIME`` (an unset device clock reads 1970 or 2000);
* with ``context={"received_at": now}`` (the server always passes it), no time is more
  than ``MAX_FUTURE_S`` after ``now``;
* a batch's records span at most ``MAX_BATCH_SPAN_S`` (first to last device time), so a
  batch touches at most two calendar months of the observations table;
* numbers are finite JSON numbers (``"45.0"`` and ``true`` are refused), text holds no NUL.
Errors carry the record's index: in ``loc`` for per-record checks, and in ``ctx`` (keys
``field``, ``index``, ``attr``) for the time checks, which run in one pass over the batch.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from datetime import UTC, datetime, timedelta
from typing import Any, Literal
from uuid import UUID

from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    ValidationInfo,
    model_validator,
)
from pydantic_core import PydanticCustomError

from domain.fields import Flag, Number, Text, Time
from domain.material import SPREAD_RATE_MAX_KG_PER_LANE_KM
from domain.vocabulary import ApplicatorReason, QualityFlag

MAX_RECORDS_PER_BATCH = 5000
MAX_FUTURE_S = 300.0
"""A time more than this after the server's receipt time is refused (clock far off)."""
EARLIEST_TIME = datetime(2008, 1, 1, tzinfo=UTC)
"""A time before this is refused (an unset device clock, or a receiver after a GPS week
rollover reporting 1999, 2000 or 2006). The report's field tests (winter 2008-09) are
the oldest data anyone replays: the simulator starts its runs on 2009-02-10."""
MAX_BATCH_SPAN_S = 24 * 3600.0
"""The records of one batch lie within this much device time (the agent sends a batch
every few seconds; a wider batch is a clock jump or a forged one)."""
ALT_M_RANGE = (-500.0, 9000.0)
"""Plausible GPS altitudes (m above mean sea level) an observation may carry."""


def _plausible(value: datetime, latest: datetime | None) -> bool:
    return value >= EARLIEST_TIME and (latest is None or value <= latest)


def _time_error(
    field: str, index: int, attr: str, value: datetime, received_at: datetime | None
) -> PydanticCustomError:
    """The error for an implausible time of ``field[index].attr`` (see ``_plausible``)."""
    ctx: dict[str, object] = {"field": field, "index": index, "attr": attr}
    ctx["time"] = value.isoformat()
    if value < EARLIEST_TIME:
        ctx["earliest"] = EARLIEST_TIME.isoformat()
        return PydanticCustomError(
            "time_too_early",
            "{field}[{index}].{attr}: time {time} is before {earliest}: "
            "the device clock is not set",
            ctx,
        )
    assert received_at is not None
    ctx.update(max_future_s=MAX_FUTURE_S, received_at=received_at.isoformat())
    return PydanticCustomError(
        "time_in_future",
        "{field}[{index}].{attr}: time {time} is more than {max_future_s} s after the "
        "server's receipt time {received_at}: the truck's clock is wrong",
        ctx,
    )


def _span_error(first: datetime, last: datetime) -> PydanticCustomError:
    return PydanticCustomError(
        "batch_span",
        "the batch's records span {span_s} s of device time ({first} to {last}); "
        "one batch may span at most {max_span_s} s: send it in several batches",
        {
            "span_s": f"{(last - first).total_seconds():.0f}",
            "first": first.isoformat(),
            "last": last.isoformat(),
            "max_span_s": f"{MAX_BATCH_SPAN_S:.0f}",
        },
    )


def _order_error(field: str, index: int, t: datetime, previous: datetime) -> PydanticCustomError:
    kind = "duplicate" if t == previous else "unsorted"
    return PydanticCustomError(
        f"{kind}_time",
        "{field}[{index}].t: {kind} time {time} (previous {previous}); "
        "device times must strictly increase",
        {
            "field": field,
            "index": index,
            "attr": "t",
            "kind": kind,
            "time": t.isoformat(),
            "previous": previous.isoformat(),
        },
    )


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)


class ObservationIn(_Strict):
    """One μ-tagged position of the friction wheel."""

    t: Time = Field(description="device time of the sample")
    fix_time: Time | None = Field(
        default=None, description="time of the GPS fix the position is derived from"
    )
    lat: Number = Field(ge=-90, le=90, description="WGS 84 latitude of the wheel, degrees")
    lon: Number = Field(ge=-180, le=180, description="WGS 84 longitude of the wheel, degrees")
    mu: Number = Field(ge=0, le=1.5, description="estimated tire-road friction coefficient")
    speed_mps: Number | None = Field(default=None, ge=0, le=70, description="ground speed, m/s")
    heading_deg: Number | None = Field(
        default=None, ge=0, lt=360, description="course over ground, degrees from true north"
    )
    alt_m: Number | None = Field(
        default=None,
        ge=ALT_M_RANGE[0],
        le=ALT_M_RANGE[1],
        description="GPS antenna altitude above mean sea level (NMEA GGA), metres; "
        "gives routes made from the run their grades",
    )
    applicator_on: Flag = Field(default=False, description="applicator commanded on at t")
    applicator_reason: ApplicatorReason = Field(
        default=ApplicatorReason.NONE, description="why the applicator is on"
    )
    quality: list[QualityFlag] = Field(
        default_factory=list, max_length=len(QualityFlag), description="quality flags"
    )
    spread_rate_kg_per_lane_km: Number | None = Field(
        default=None,
        ge=0,
        le=SPREAD_RATE_MAX_KG_PER_LANE_KM,
        description="the spread rate the spreader controller applies at t, kg per lane-km, "
        "when it knows it; left out, the server uses the rate an admin set for the truck",
    )


class ApplicatorEventIn(_Strict):
    """The applicator was commanded on or off."""

    t: Time = Field(description="device time the command was sent")
    event: Literal["applicator_on", "applicator_off"]
    reason: ApplicatorReason
    lat: Number | None = Field(default=None, ge=-90, le=90, description="degrees, WGS 84")
    lon: Number | None = Field(default=None, ge=-180, le=180, description="degrees, WGS 84")

    @model_validator(mode="after")
    def _position_complete(self) -> ApplicatorEventIn:
        if (self.lat is None) != (self.lon is None):
            raise PydanticCustomError(
                "position_incomplete", "lat and lon must be given together or not at all"
            )
        return self


class UploadBatch(_Strict):
    """A batch of observations and events from one truck's run.

    ``batch_id`` is made by the truck; sending the same batch again is harmless.
    Records within a batch are in strictly increasing device time; a batch holds at
    least one record.
    """

    batch_id: UUID = Field(description="client-made id; retries reuse it")
    run_id: Text = Field(min_length=1, max_length=64, description="the truck's id for this run")
    calibration_id: Text | None = Field(
        default=None, max_length=64, description="calibration that produced μ"
    )
    observations: list[ObservationIn] = Field(
        default_factory=list, max_length=MAX_RECORDS_PER_BATCH
    )
    events: list[ApplicatorEventIn] = Field(default_factory=list, max_length=MAX_RECORDS_PER_BATCH)

    @model_validator(mode="after")
    def _times_plausible_and_increasing(self, info: ValidationInfo) -> UploadBatch:
        """One pass over the records (fast for 5000): times in order, none implausible."""
        if not self.observations and not self.events:
            raise PydanticCustomError("empty_batch", "the batch has no observations and no events")
        received_at = (info.context or {}).get("received_at")
        latest = received_at + timedelta(seconds=MAX_FUTURE_S) if received_at else None
        groups: tuple[tuple[str, Sequence[ObservationIn | ApplicatorEventIn]], ...] = (
            ("observations", self.observations),
            ("events", self.events),
        )
        for name, records in groups:
            check_record_times(name, records, received_at, latest)
        check_span([r[0].t for _, r in groups if r], [r[-1].t for _, r in groups if r])
        return self


def check_record_times(
    name: str,
    records: Sequence[ObservationIn | ApplicatorEventIn],
    received_at: datetime | None,
    latest: datetime | None,
) -> None:
    """Times of one list of records plausible and strictly increasing (one pass)."""
    previous: datetime | None = None
    for i, record in enumerate(records):
        t, fix_time = record.t, getattr(record, "fix_time", None)
        if not _plausible(t, latest):
            raise _time_error(name, i, "t", t, received_at)
        if fix_time is not None and not _plausible(fix_time, latest):
            raise _time_error(name, i, "fix_time", fix_time, received_at)
        if previous is not None and t <= previous:
            raise _order_error(name, i, t, previous)
        previous = t


def check_span(firsts: Sequence[datetime], lasts: Sequence[datetime]) -> None:
    """The batch's records (first and last of each list) lie within ``MAX_BATCH_SPAN_S``."""
    if max(lasts) - min(firsts) > timedelta(seconds=MAX_BATCH_SPAN_S):
        raise _span_error(min(firsts), max(lasts))


class UploadAck(BaseModel):
    """The server's answer to an accepted batch (sent only after it is stored)."""

    batch_id: UUID
    run_id: int = Field(description="the server's id of the run")
    observations_stored: int = Field(description="observations of this batch now stored")
    events_stored: int = Field(description="events of this batch now stored")
    duplicate: bool = Field(
        description="true when this batch was already stored (a retry); nothing was added"
    )
    received_at: datetime = Field(description="server receipt time of the stored batch")


# --- upload-batch/2: the columnar format -------------------------------------------------

UPLOAD_V1_MEDIA_TYPE = "application/json"
"""``upload-batch/1``: an :class:`UploadBatch`, one JSON object per record."""
UPLOAD_V2_MEDIA_TYPE = "application/vnd.frictionmap.upload-batch.v2+json"
"""``upload-batch/2``: an :class:`UploadBatchV2`, the observations as one array per field.
A server that does not know it answers 415; the truck then sends ``upload-batch/1``."""
UPLOAD_MEDIA_TYPES = {
    "upload-batch/1": UPLOAD_V1_MEDIA_TYPE,
    "upload-batch/2": UPLOAD_V2_MEDIA_TYPE,
}


@dataclass(frozen=True)
class ColumnSpec:
    """One v2 observation column: its wire name, the ``ObservationIn`` field it carries
    (whose bounds it keeps: one definition for both formats), and whether it may be left
    out (then every value is the field's default) or hold ``null``."""

    name: str
    attr: str
    required: bool
    ge: float | None = None
    le: float | None = None
    lt: float | None = None


def _column(name: str, attr: str) -> ColumnSpec:
    info = ObservationIn.model_fields[attr]
    bounds = {k: getattr(m, k) for m in info.metadata for k in ("ge", "le", "lt") if hasattr(m, k)}
    return ColumnSpec(name, attr, info.is_required(), **bounds)


TIME_COLUMNS = ("t_us", "fix_time_us")
NUMBER_COLUMNS = (
    "lat",
    "lon",
    "mu",
    "speed_mps",
    "heading_deg",
    "alt_m",
    "spread_rate_kg_per_lane_km",
)
OBSERVATION_COLUMNS_V2: dict[str, ColumnSpec] = {
    spec.name: spec
    for spec in (
        _column("t_us", "t"),
        _column("fix_time_us", "fix_time"),
        *(_column(name, name) for name in NUMBER_COLUMNS),
        _column("applicator_on", "applicator_on"),
        _column("applicator_reason", "applicator_reason"),
        _column("quality", "quality"),
    )
}
"""The columns of ``observations`` in ``upload-batch/2``, in wire order."""


class ObservationColumns(_Strict):
    """The observations of a v2 batch: one array per field, all of one length, index i of
    every array being observation i. Bounds and meanings are :class:`ObservationIn`'s;
    optional columns may be left out or hold ``null``. (Documentation and the truck's
    side: the server checks these arrays with numpy, see server/services/columnar.py.)"""

    t_us: list[int] = Field(description="device time, µs since 1970-01-01T00:00:00Z")
    fix_time_us: list[int | None] | None = Field(
        default=None, description="GPS fix time, µs since 1970-01-01T00:00:00Z"
    )
    lat: list[float] = Field(description="WGS 84 latitude, degrees")
    lon: list[float] = Field(description="WGS 84 longitude, degrees")
    mu: list[float] = Field(description="estimated tire-road friction coefficient")
    speed_mps: list[float | None] | None = None
    heading_deg: list[float | None] | None = None
    alt_m: list[float | None] | None = None
    spread_rate_kg_per_lane_km: list[float | None] | None = None
    applicator_on: list[bool] | None = None
    applicator_reason: list[ApplicatorReason] | None = None
    quality: list[list[QualityFlag]] | None = None


class BatchHeaderV2(_Strict):
    """Everything of a v2 batch but its observations (the events stay one object each:
    a handful per batch)."""

    batch_id: UUID = Field(description="client-made id; retries reuse it")
    run_id: Text = Field(min_length=1, max_length=64, description="the truck's id for this run")
    calibration_id: Text | None = Field(default=None, max_length=64)
    events: list[ApplicatorEventIn] = Field(default_factory=list, max_length=MAX_RECORDS_PER_BATCH)


class UploadBatchV2(BatchHeaderV2):
    """``upload-batch/2``: the same batch as :class:`UploadBatch`, observations columnar.
    The same content sent in either format has the same digest (a retry may switch)."""

    observations: ObservationColumns | None = None


_UNIX_EPOCH = datetime(1970, 1, 1, tzinfo=UTC)


def unix_us(t: datetime) -> int:
    """A timezone-aware time as integer microseconds since the Unix epoch (exact)."""
    return (t - _UNIX_EPOCH) // timedelta(microseconds=1)


def from_unix_us(us: int) -> datetime:
    """The UTC time ``us`` microseconds after the Unix epoch (inverse of ``unix_us``)."""
    return _UNIX_EPOCH + timedelta(microseconds=us)


def columnar_from_v1(batch: dict[str, Any]) -> dict[str, Any]:
    """The ``upload-batch/2`` form of a v1 batch (a parsed ``UploadBatch`` JSON object):
    deterministic, so a retry of the same batch sends the same bytes."""
    out = {k: v for k, v in batch.items() if k != "observations"}
    records = batch.get("observations") or []
    if not records:
        return out
    cols: dict[str, list[Any]] = {}
    for name in ("t", "fix_time"):
        values = [r.get(name) for r in records]
        if any(v is not None for v in values):
            cols[f"{name}_us"] = [
                None if v is None else unix_us(datetime.fromisoformat(v)) for v in values
            ]
    for name in (*NUMBER_COLUMNS, "applicator_on", "applicator_reason", "quality"):
        values = [r.get(name) for r in records]
        if any(v is not None for v in values):
            default = ObservationIn.model_fields[name].get_default(call_default_factory=True)
            cols[name] = [
                default if v is None and name not in NUMBER_COLUMNS else v for v in values
            ]
    out["observations"] = cols
    return out
