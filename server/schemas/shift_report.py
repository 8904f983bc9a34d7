"""The shift report's answer (``server.services.shift_report``): proof of treatment."""

from __future__ import annotations

from datetime import datetime
from typing import Literal

from pydantic import BaseModel, Field


class SegmentPass(BaseModel):
    run_id: int
    truck_id: int
    truck: str | None
    entered_at: datetime
    left_at: datetime
    length_m: float = Field(description="of the segment this pass drove")
    treated_m: float
    untreated_m: float
    treatment: Literal["fully", "partly", "not"]
    treated_at: datetime | None = Field(description="when material first landed on it")


class SegmentRecord(BaseModel):
    segment_id: int
    kind: str
    start_m: float = Field(description="along the route")
    end_m: float
    passes: list[SegmentPass]


class LaterTreatment(BaseModel):
    how: str = Field(description="`treated pass` or `material landed`")
    truck_id: int
    truck: str | None
    at: datetime
    spot_id: int | None = Field(description="the later pass's spot, when it was one")


class LowMuStretch(BaseModel):
    spot_id: int
    run_id: int
    truck_id: int
    truck: str | None
    detected_at: datetime = Field(description="when the wheel reached the stretch")
    length_m: float
    min_mu: float
    treatment: Literal["fully", "partly", "not"] = Field(description="by the detecting pass")
    treated_m: float
    untreated_m: float
    treated_at: datetime | None = Field(description="first material on it, this pass")
    detection_to_treatment_s: float | None = Field(
        description="treated_at (else the later treatment) minus detected_at"
    )
    later: LaterTreatment | None
    status: Literal["treated", "treated later", "untreated"]


class RouteRecord(BaseModel):
    route_id: int | None = Field(description="null: stretches found on no route")
    route: str | None
    segments: list[SegmentRecord]
    low_mu: list[LowMuStretch]


class TruckRecord(BaseModel):
    truck_id: int
    truck: str | None
    segment_passes: int
    segment_passes_fully_treated: int
    low_mu_stretches: int
    low_mu_treated: int
    low_mu_treated_later: int
    low_mu_untreated: int


class ShiftReport(BaseModel):
    since: datetime
    until: datetime
    mu_threshold: float
    route_id: int | None
    truck_id: int | None
    routes: list[RouteRecord] = Field(
        description="per route, all of its road: a pass or a stretch on road that several "
        "routes share is under each of them"
    )
    trucks: list[TruckRecord] = Field(
        description="fleet-wide (of the routes shown): each segment pass and low-μ stretch "
        "once, however many routes share its road"
    )
