"""Wire format of a truck's upload batch: defined once, imported by the agent and the server.

Three clocks are kept apart: ``t`` is device time (when the truck sampled), ``fix_time``
the GPS fix the position comes from, and the server stamps its own receipt time.
Times are timezone-aware datetimes (ISO 8601 with an offset on the wire; naive times
are refused because they are ambiguous).

Validating with ``UploadBatch.model_validate_json(raw, context={"received_at": now})``
also refuses times more than ``MAX_FUTURE_S`` after ``now``; the server always does.
Errors carry the record's index: in ``loc`` for per-record checks, in ``ctx["index"]``
(with ``ctx["field"]``) for the ordering check across records.
"""

from __future__ import annotations

from datetime import UTC, datetime, timedelta
from typing import Literal
from uuid import UUID

from pydantic import (
    AwareDatetime,
    BaseModel,
    ConfigDict,
    Field,
    ValidationInfo,
    field_validator,
    model_validator,
)
from pydantic_core import PydanticCustomError

from domain.vocabulary import ApplicatorReason, QualityFlag

MAX_RECORDS_PER_BATCH = 5000
MAX_FUTURE_S = 3600.0
"""A time more than this after the server's receipt time is refused (clock far off)."""
EARLIEST_TIME = datetime(2000, 1, 1, tzinfo=UTC)
"""A time before this is refused (an unset device clock)."""


def _check_plausible_time(value: datetime | None, info: ValidationInfo) -> datetime | None:
    """Refuse times before ``EARLIEST_TIME`` or far after the receipt time in the context."""
    if value is None:
        return value
    if value < EARLIEST_TIME:
        raise PydanticCustomError(
            "time_too_early",
            "time {time} is before {earliest}: the device clock is not set",
            {"time": value.isoformat(), "earliest": EARLIEST_TIME.isoformat()},
        )
    received_at = (info.context or {}).get("received_at")
    if received_at is not None and value > received_at + timedelta(seconds=MAX_FUTURE_S):
        raise PydanticCustomError(
            "time_in_future",
            "time {time} is more than {max_future_s} s after the server's receipt time "
            "{received_at}: the truck's clock is wrong",
            {
                "time": value.isoformat(),
                "max_future_s": MAX_FUTURE_S,
                "received_at": received_at.isoformat(),
            },
        )
    return value


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)


class ObservationIn(_Strict):
    """One μ-tagged position of the friction wheel."""

    t: AwareDatetime = Field(description="device time of the sample")
    fix_time: AwareDatetime | None = Field(
        default=None, description="time of the GPS fix the position is derived from"
    )
    lat: float = Field(ge=-90, le=90, description="WGS 84 latitude of the wheel, degrees")
    lon: float = Field(ge=-180, le=180, description="WGS 84 longitude of the wheel, degrees")
    mu: float = Field(ge=0, le=1.5, description="estimated tire-road friction coefficient")
    speed_mps: float | None = Field(default=None, ge=0, le=70, description="ground speed, m/s")
    heading_deg: float | None = Field(
        default=None, ge=0, lt=360, description="course over ground, degrees from true north"
    )
    applicator_on: bool = Field(default=False, description="applicator commanded on at t")
    applicator_reason: ApplicatorReason = Field(
        default=ApplicatorReason.NONE, description="why the applicator is on"
    )
    quality: list[QualityFlag] = Field(
        default_factory=list, max_length=len(QualityFlag), description="quality flags"
    )

    _plausible_times = field_validator("t", "fix_time")(_check_plausible_time)


class ApplicatorEventIn(_Strict):
    """The applicator was commanded on or off."""

    t: AwareDatetime = Field(description="device time the command was sent")
    event: Literal["applicator_on", "applicator_off"]
    reason: ApplicatorReason
    lat: float | None = Field(default=None, ge=-90, le=90, description="degrees, WGS 84")
    lon: float | None = Field(default=None, ge=-180, le=180, description="degrees, WGS 84")

    _plausible_times = field_validator("t")(_check_plausible_time)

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
    run_id: str = Field(min_length=1, max_length=64, description="the truck's id for this run")
    calibration_id: str | None = Field(
        default=None, max_length=64, description="calibration that produced μ"
    )
    observations: list[ObservationIn] = Field(
        default_factory=list, max_length=MAX_RECORDS_PER_BATCH
    )
    events: list[ApplicatorEventIn] = Field(default_factory=list, max_length=MAX_RECORDS_PER_BATCH)

    @model_validator(mode="after")
    def _times_strictly_increasing(self) -> UploadBatch:
        if not self.observations and not self.events:
            raise PydanticCustomError("empty_batch", "the batch has no observations and no events")
        for name, records in (("observations", self.observations), ("events", self.events)):
            for i in range(1, len(records)):
                if records[i].t <= records[i - 1].t:
                    kind = "duplicate" if records[i].t == records[i - 1].t else "unsorted"
                    raise PydanticCustomError(
                        f"{kind}_time",
                        "{field}[{index}].t: {kind} time {time} (previous {previous}); "
                        "device times must strictly increase",
                        {
                            "field": name,
                            "index": i,
                            "kind": kind,
                            "time": records[i].t.isoformat(),
                            "previous": records[i - 1].t.isoformat(),
                        },
                    )
        return self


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
