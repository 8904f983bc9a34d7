"""The route package (``route-package/1``): what a truck downloads to treat its routes offline.

Defined once, here: the server builds it (``server.services.route_package``) and answers
with it; the truck validates what it downloaded or cached with the same models
(``edge_agent.runtime.route``), so a field renamed on one side fails the round-trip test,
not a truck on the road. Distances along a route (``start_m``, ``end_m``) are metres from
the route line's first vertex; positions are WGS 84 ``[lon, lat(, altitude_m)]``.
"""

from __future__ import annotations

import math
from datetime import datetime
from typing import Any, Final, Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator

from domain.fields import Number
from domain.vocabulary import SegmentKind

ROUTE_PACKAGE_FORMAT: Final = "route-package/1"


class LineString(BaseModel):
    """A GeoJSON LineString: ``[lon, lat]`` or ``[lon, lat, altitude_m]`` positions (WGS 84)."""

    model_config = ConfigDict(extra="forbid")

    type: Literal["LineString"] = "LineString"
    coordinates: list[list[Number]] = Field(min_length=2)

    @field_validator("coordinates")
    @classmethod
    def _positions(cls, coords: list[list[Number]]) -> list[list[Number]]:
        for i, c in enumerate(coords):
            if len(c) not in (2, 3):
                raise ValueError(f"coordinates[{i}] has {len(c)} numbers; give [lon, lat(, z)]")
            if not all(math.isfinite(v) for v in c):
                raise ValueError(f"coordinates[{i}] has a number that is not finite")
            if not (-180 <= c[0] <= 180 and -90 <= c[1] <= 90):
                raise ValueError(f"coordinates[{i}] = {c[:2]} is outside lon/lat range")
        return coords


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


class WheelCorrectionAdvice(BaseModel):
    """The fleet's correction of this truck's wheel, from cross-calibration, as an admin
    accepted it (docs/maps.md). The truck reports ``gain * mu + offset_mu`` instead of its
    own μ, and stamps that data with ``calibration_id``, only while its own calibration
    is ``base_calibration_id`` (the correction was estimated on top of it)."""

    calibration_id: str = Field(min_length=1, max_length=64)
    base_calibration_id: str | None = Field(
        description="the truck's own calibration id it applies to (null: uncalibrated)"
    )
    gain: float = Field(gt=0.5, lt=2.0)
    offset_mu: float = Field(ge=-0.5, le=0.5)
    bias_mu: float = Field(description="the wheel's estimated bias at the fleet's mean μ")
    pairs: int = Field(ge=0, description="pairs of passes the estimate rests on")
    accepted_at: datetime
    accepted_by: str

    def apply(self, mu: float) -> float:
        """The fleet's μ for the wheel's ``mu``."""
        return self.gain * mu + self.offset_mu


class RoutePackage(BaseModel):
    """Everything a truck needs offline: its routes, their enabled treatment segments and
    the fleet's recent slippery spots on them (for the agent's look-ahead)."""

    format: Literal["route-package/1"] = ROUTE_PACKAGE_FORMAT
    truck_id: int
    truck_name: str
    version: int = Field(description="grows by one whenever the content changes")
    etag: str
    generated_at: datetime
    mu_threshold: float
    spots_since: datetime
    routes: list[PackageRoute]
    slippery_spots: list[PackageSpot]
    wheel_correction: WheelCorrectionAdvice | None = Field(
        default=None,
        description="the fleet's correction of this truck's wheel, once an admin accepted it",
    )
