"""Routes, treatment segments and route packages: request and response bodies."""

from __future__ import annotations

import math
from datetime import datetime
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from domain.vocabulary import SegmentKind

ParamValue = float | int | str | bool


class LineString(BaseModel):
    """A GeoJSON LineString: ``[lon, lat]`` or ``[lon, lat, altitude_m]`` positions (WGS 84)."""

    model_config = ConfigDict(extra="forbid")

    type: Literal["LineString"] = "LineString"
    coordinates: list[list[float]] = Field(min_length=2)

    @field_validator("coordinates")
    @classmethod
    def _positions(cls, coords: list[list[float]]) -> list[list[float]]:
        for i, c in enumerate(coords):
            if len(c) not in (2, 3):
                raise ValueError(f"coordinates[{i}] has {len(c)} numbers; give [lon, lat(, z)]")
            if not all(math.isfinite(v) for v in c):
                raise ValueError(f"coordinates[{i}] has a number that is not finite")
            if not (-180 <= c[0] <= 180 and -90 <= c[1] <= 90):
                raise ValueError(f"coordinates[{i}] = {c[:2]} is outside lon/lat range")
        return coords


class AutoSegmentParams(BaseModel):
    """Thresholds of the automatic curve and grade segments (report §3.6)."""

    model_config = ConfigDict(extra="forbid")

    curve_radius_max_m: float = Field(
        default=400.0, gt=0, description="a stretch with a smaller radius is a curve segment"
    )
    grade_min_pct: float = Field(
        default=4.0, gt=0, description="a stretch steeper than this is a grade segment"
    )


class RouteCreate(BaseModel):
    model_config = ConfigDict(extra="forbid")

    name: str = Field(min_length=1, max_length=128)
    description: str = ""
    geometry: LineString = Field(description="the route line; altitude (z) enables grades")
    auto_segments: bool = Field(
        default=False,
        description="find curve (and, with altitude, grade) segments from the line; use "
        "for a recorded GPS track, not a line drawn by hand",
    )
    auto: AutoSegmentParams = Field(default_factory=AutoSegmentParams)
    truck_ids: list[int] = Field(default_factory=list, description="trucks that drive it")


class RouteFromRun(BaseModel):
    """Make a route from a recorded run's GPS track, with automatic segments."""

    model_config = ConfigDict(extra="forbid")

    run_id: int
    name: str = Field(min_length=1, max_length=128)
    description: str = ""
    since: datetime | None = Field(default=None, description="use the run from this time")
    until: datetime | None = Field(default=None, description="use the run up to this time")
    auto: AutoSegmentParams = Field(default_factory=AutoSegmentParams)
    truck_ids: list[int] = Field(default_factory=list)


class RoutePatch(BaseModel):
    model_config = ConfigDict(extra="forbid")

    name: str | None = Field(default=None, min_length=1, max_length=128)
    description: str | None = None
    geometry: LineString | None = Field(
        default=None, description="a new line: pieces are rebuilt, segments re-located"
    )
    regenerate_auto: bool = Field(
        default=False, description="replace the automatic segments (manual ones are kept)"
    )
    auto: AutoSegmentParams = Field(default_factory=AutoSegmentParams)


class TruckAssignment(BaseModel):
    model_config = ConfigDict(extra="forbid")

    truck_ids: list[int] = Field(description="the trucks that drive this route (replaces)")


class SegmentIn(BaseModel):
    """A treatment segment, located by ``start_m``/``end_m`` along the route or by a line
    along it (its ends are projected onto the route)."""

    model_config = ConfigDict(extra="forbid")

    kind: SegmentKind
    start_m: float | None = Field(default=None, ge=0)
    end_m: float | None = Field(default=None, ge=0)
    geometry: LineString | None = None
    params: dict[str, ParamValue] = Field(default_factory=dict)
    enabled: bool = True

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

    kind: SegmentKind | None = None
    start_m: float | None = Field(default=None, ge=0)
    end_m: float | None = Field(default=None, ge=0)
    geometry: LineString | None = None
    params: dict[str, ParamValue] | None = None
    enabled: bool | None = None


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


class PackageSegment(BaseModel):
    id: int
    kind: SegmentKind
    source: Literal["auto", "manual"]
    start_m: float
    end_m: float
    params: dict[str, Any]
    geometry: LineString


class PackageRoute(BaseModel):
    id: int
    name: str
    length_m: float
    updated_at: datetime = Field(description="when this version was published")
    version: int = Field(default=1, description="the route's published version")
    published_by: str = ""
    geometry: LineString = Field(description="the route line (z = altitude, 0 when unknown)")
    segments: list[PackageSegment] = Field(description="enabled treatment segments only")


class PackageSpot(BaseModel):
    id: int
    route_id: int
    start_m: float = Field(description="distance along the route where the spot starts")
    end_m: float
    length_m: float
    min_mu: float
    seen_at: datetime
    truck_id: int
    treatment: Literal["fully", "partly", "not"]
    untreated_m: float
    geometry: LineString


class RoutePackage(BaseModel):
    """Everything a truck needs offline: its routes, their enabled treatment segments and
    the fleet's recent slippery spots on them (for the agent's look-ahead)."""

    format: Literal["route-package/1"] = "route-package/1"
    truck_id: int
    truck_name: str
    version: int = Field(description="grows by one whenever the content changes")
    etag: str
    generated_at: datetime
    mu_threshold: float
    spots_since: datetime
    routes: list[PackageRoute]
    slippery_spots: list[PackageSpot]
