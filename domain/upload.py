"""Wire format of a truck's upload batch: defined once, imported by the agent and the server.

Three clocks are kept apart: ``t`` is device time (when the truck sampled), ``fix_time``
the GPS fix the position comes from, and the server stamps its own receipt time.
Times are timezone-aware UTC datetimes (ISO 8601 on the wire).
"""

from __future__ import annotations

from datetime import datetime
from typing import Literal
from uuid import UUID

from pydantic import BaseModel, ConfigDict, Field, model_validator

from domain.vocabulary import ApplicatorReason, QualityFlag

MAX_RECORDS_PER_BATCH = 5000


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)


class ObservationIn(_Strict):
    """One μ-tagged position of the friction wheel."""

    t: datetime = Field(description="device time of the sample (UTC)")
    fix_time: datetime | None = Field(
        default=None, description="time of the GPS fix the position is derived from (UTC)"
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
    quality: list[QualityFlag] = Field(default_factory=list, description="quality flags")


class ApplicatorEventIn(_Strict):
    """The applicator was commanded on or off."""

    t: datetime = Field(description="device time the command was sent (UTC)")
    event: Literal["applicator_on", "applicator_off"]
    reason: ApplicatorReason
    lat: float | None = Field(default=None, ge=-90, le=90)
    lon: float | None = Field(default=None, ge=-180, le=180)


class UploadBatch(_Strict):
    """A batch of observations and events from one truck's run.

    ``batch_id`` is made by the truck; sending the same batch again is harmless.
    Records within a batch are in strictly increasing device time.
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
        for name, records in (("observations", self.observations), ("events", self.events)):
            for i in range(1, len(records)):
                if records[i].t <= records[i - 1].t:
                    kind = "duplicate" if records[i].t == records[i - 1].t else "unsorted"
                    raise ValueError(
                        f"{name}[{i}]: {kind} time {records[i].t.isoformat()} "
                        f"(previous {records[i - 1].t.isoformat()}); times must increase"
                    )
        return self
