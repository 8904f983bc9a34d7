"""Routes, treatment segments and route packages: request and response bodies."""

from __future__ import annotations

from datetime import datetime
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, Strict, model_validator

from domain.fields import NotNull
from domain.route_package import (
    LineString,
    PackageRoute,
    PackageSegment,
    PackageSpot,
    RoutePackage,
)
from domain.vocabulary import SegmentKind
from server.schemas.fields import INT8_MAX, BigIdIn, Flag, IdIn, Number, Text, Time

__all__ = ["LineString", "PackageRoute", "PackageSegment", "PackageSpot", "RoutePackage"]

ParamValue = (
    Flag
    | Annotated[int, Strict(), Field(ge=-INT8_MAX, le=INT8_MAX)]
    | Number
    | Annotated[Text, Field(max_length=200)]
)
"""A segment parameter: true/false, an integer, a finite number or a short text."""
Params = Annotated[
    dict[Annotated[Text, Field(min_length=1, max_length=64)], ParamValue], Field(max_length=32)
]
MAX_ALONG_M = 10_000_000.0
"""Distances along a route are below this (10 000 km)."""
Along = Annotated[Number, Field(ge=0, le=MAX_ALONG_M, description="metres along the route")]
RouteName = Annotated[Text, Field(min_length=1, max_length=128)]
Description = Annotated[Text, Field(max_length=2000)]
TruckIds = Annotated[list[IdIn], Field(max_length=1000)]


class AutoSegmentParams(BaseModel):
    """Thresholds of the automatic curve and grade segments (report §3.6)."""

    model_config = ConfigDict(extra="forbid")

    curve_radius_max_m: Number = Field(
        default=400.0,
        gt=0,
        le=100_000,
        description="a stretch with a smaller radius is a curve segment",
    )
    grade_min_pct: Number = Field(
        default=4.0, gt=0, le=100, description="a stretch steeper than this is a grade segment"
    )


class RouteCreate(BaseModel):
    model_config = ConfigDict(extra="forbid")

    name: RouteName
    description: Description = ""
    geometry: LineString = Field(description="the route line; altitude (z) enables grades")
    auto_segments: Flag = Field(
        default=False,
        description="find curve (and, with altitude, grade) segments from the line; use "
        "for a recorded GPS track, not a line drawn by hand",
    )
    auto: AutoSegmentParams = Field(default_factory=AutoSegmentParams)
    truck_ids: TruckIds = Field(default_factory=list, description="trucks that drive it")


class RouteFromRun(BaseModel):
    """Make a route from a recorded run's GPS track, with automatic segments."""

    model_config = ConfigDict(extra="forbid")

    run_id: BigIdIn
    name: RouteName
    description: Description = ""
    since: Time | None = Field(default=None, description="use the run from this time")
    until: Time | None = Field(default=None, description="use the run up to this time")
    auto: AutoSegmentParams = Field(default_factory=AutoSegmentParams)
    truck_ids: TruckIds = Field(default_factory=list)


class RoutePatch(BaseModel):
    model_config = ConfigDict(extra="forbid")

    name: Annotated[RouteName | None, NotNull()] = None
    description: Annotated[Description | None, NotNull()] = None
    geometry: Annotated[LineString | None, NotNull()] = Field(
        default=None, description="a new line: pieces are rebuilt, segments re-located"
    )
    regenerate_auto: Flag = Field(
        default=False, description="replace the automatic segments (manual ones are kept)"
    )
    auto: AutoSegmentParams = Field(default_factory=AutoSegmentParams)


class TruckAssignment(BaseModel):
    model_config = ConfigDict(extra="forbid")

    truck_ids: TruckIds = Field(description="the trucks that drive this route (replaces)")


class SegmentIn(BaseModel):
    """A treatment segment, located by ``start_m``/``end_m`` along the route or by a line
    along it (its ends are projected onto the route)."""

    model_config = ConfigDict(extra="forbid")

    kind: SegmentKind
    start_m: Along | None = None
    end_m: Along | None = None
    geometry: LineString | None = None
    params: Params = Field(default_factory=dict)
    enabled: Flag = True

    @model_validator(mode="after")
    def _located(self) -> SegmentIn:
        if self.start_m is None or self.end_m is None:
            if self.geometry is None:
                raise ValueError("give start_m and end_m, or a geometry along the route")
        elif self.end_m < self.start_m:
            raise ValueError(f"end_m {self.end_m} is before start_m {self.start_m}")
        return self


class SegmentPatch(BaseModel):
    model_config = ConfigDict(extra="forbid")

    kind: Annotated[SegmentKind | None, NotNull()] = None
    start_m: Annotated[Along | None, NotNull()] = None
    end_m: Annotated[Along | None, NotNull()] = None
    geometry: Annotated[LineString | None, NotNull()] = None
    params: Annotated[Params | None, NotNull()] = None
    enabled: Annotated[Flag | None, NotNull()] = None


class SegmentOut(BaseModel):
    id: int
    route_id: int
    kind: SegmentKind
    source: Literal["auto", "manual"]
    start_m: float
    end_m: float
    length_m: float
    params: dict[str, Any]
    enabled: bool
    geometry: LineString
    created_at: datetime
    updated_at: datetime


class TruckFetch(BaseModel):
    truck_id: int
    truck_name: str
    first_fetched_at: datetime = Field(description="when the truck first got this version")
    last_fetched_at: datetime = Field(description="its latest package request with it")


class Publication(BaseModel):
    """A published version of a route: what the trucks get."""

    version: int = Field(description="the route's own version, 1 for its first publication")
    published_at: datetime
    published_by: str = Field(description="the user who published it")
    fetched_by: list[TruckFetch] = Field(description="trucks whose package held it")


class RouteChange(BaseModel):
    """One difference between the working copy and the last published version."""

    change: Literal["unpublished", "renamed", "line", "added", "changed", "removed"]
    segment_id: int | None = None
    kind: SegmentKind | None = None
    start_m: float | None = Field(default=None, description="the segment as it is now")
    end_m: float | None = None
    was_start_m: float | None = Field(default=None, description="a changed segment, before")
    was_end_m: float | None = None
    detail: str = Field(default="", description="what changed, in words without units")


class RouteOut(BaseModel):
    id: int
    name: str
    description: str
    length_m: float
    piece_count: int
    has_elevation: bool = Field(description="the line carries altitude (grades possible)")
    geometry: LineString
    truck_ids: list[int]
    package_version: int | None = Field(
        description="highest route-package version among its trucks (None: no truck yet)"
    )
    segments: list[SegmentOut]
    published: Publication | None = Field(
        default=None, description="the version trucks get (None: never published)"
    )
    unpublished_changes: list[RouteChange] = Field(
        default_factory=list, description="what publishing now would change for the trucks"
    )
    created_at: datetime
    updated_at: datetime


class RouteSummary(BaseModel):
    id: int
    name: str
    description: str
    length_m: float
    segment_count: int
    truck_ids: list[int]
    published_version: int | None = Field(
        default=None, description="the version trucks get (None: never published, a draft)"
    )
    updated_at: datetime


class RoutePage(BaseModel):
    items: list[RouteSummary]


class PackageVersion(BaseModel):
    truck_id: int
    version: int
    etag: str


class PublishOut(BaseModel):
    route_id: int
    version: int | None = Field(description="highest package version among its trucks")
    trucks: list[PackageVersion]
    published: Publication = Field(description="the route version the trucks now get")
    changed: bool = Field(description="False: the working copy equalled the last version")
