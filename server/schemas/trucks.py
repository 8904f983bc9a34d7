"""Trucks: creation, token, and the fleet list with last known state."""

from __future__ import annotations

from datetime import datetime
from typing import Annotated

from pydantic import BaseModel, ConfigDict, Field

from domain.fields import NotNull
from domain.vocabulary import (
    APPLICATOR_DELAY_S_DEFAULT,
    CONVENTIONAL_DROP_HEIGHT_M_DEFAULT,
    ApplicatorKind,
    ApplicatorReason,
)
from server.schemas.fields import Flag, IdIn, Number

TRUCK_NAME_PATTERN = r"^[A-Za-z0-9_. -]+$"
"""Letters, digits, space, ``_ . -``: a name is shown in pages, tooltips, CSV and GPX."""

TruckName = Annotated[
    str,
    Field(
        min_length=1,
        max_length=64,
        pattern=TRUCK_NAME_PATTERN,
        description="1-64 letters, digits, spaces, `_`, `.` or `-`",
    ),
]
"""The one name rule, on create and on rename."""
WheelToApplicatorM = Annotated[
    Number,
    Field(ge=0, le=50, description="distance from the friction wheel back to the applicator, m"),
]
# -- where the truck's material lands (domain.landing.LandingModel); the bounds are the
# truck's own configuration's (edge_agent.runtime.config.TruckSection)
ApplicatorDelayS = Annotated[
    Number,
    Field(ge=0, le=5, description="applicator hardware delay, command to material on road, s"),
]
DropHeightM = Annotated[
    Number,
    Field(ge=0, le=5, description="fall height of a conventional spinner's material, m"),
]


class TruckCreate(BaseModel):
    model_config = ConfigDict(extra="forbid")

    name: TruckName
    applicator_kind: ApplicatorKind
    wheel_to_applicator_m: WheelToApplicatorM
    applicator_delay_s: ApplicatorDelayS = APPLICATOR_DELAY_S_DEFAULT
    drop_height_m: DropHeightM = CONVENTIONAL_DROP_HEIGHT_M_DEFAULT
    route_id: IdIn | None = Field(default=None, description="route the truck plows")


class TruckUpdate(BaseModel):
    """Only the fields given change; ``route_id: null`` unassigns the route. The others
    may be left out but not set to null."""

    model_config = ConfigDict(extra="forbid")

    name: Annotated[TruckName | None, NotNull()] = None
    applicator_kind: Annotated[ApplicatorKind | None, NotNull()] = None
    wheel_to_applicator_m: Annotated[WheelToApplicatorM | None, NotNull()] = None
    applicator_delay_s: Annotated[ApplicatorDelayS | None, NotNull()] = None
    drop_height_m: Annotated[DropHeightM | None, NotNull()] = None
    route_id: IdIn | None = None
    is_active: Annotated[Flag | None, NotNull()] = None


class Position(BaseModel):
    lat: float
    lon: float


class TruckState(BaseModel):
    """A truck's last known state (as of its latest position)."""

    position: Position | None = None
    position_time: datetime | None = Field(
        default=None, description="GPS fix time (else device time) of the last position"
    )
    mu: float | None = None
    speed_mps: float | None = None
    heading_deg: float | None = None
    applicator_on: bool | None = None
    applicator_reason: ApplicatorReason | None = None
    last_report_at: datetime | None = Field(
        default=None, description="server receipt time of the latest accepted upload"
    )
    last_report_age_s: float | None = Field(
        default=None, description="seconds since last_report_at, at answer time"
    )


class TruckOut(BaseModel):
    id: int
    name: str
    applicator_kind: ApplicatorKind
    wheel_to_applicator_m: float
    applicator_delay_s: float
    drop_height_m: float
    route_id: int | None
    is_active: bool
    created_at: datetime
    state: TruckState


class TruckCreated(TruckOut):
    """A new truck (or a rotated token): ``token`` is shown this once and never again."""

    token: str = Field(description="the truck's upload token; store it on the truck")
