"""Friction-map answers (GeoJSON), documented for the OpenAPI schema.

The map endpoints build their JSON in SQL for speed; these models describe it.
"""

from __future__ import annotations

from datetime import datetime
from typing import Any, Literal

from pydantic import BaseModel, Field

from server.schemas.material import MaterialFigures


class PointGeometry(BaseModel):
    type: Literal["Point"] = "Point"
    coordinates: tuple[float, float] = Field(description="[lon, lat]")


class LineGeometry(BaseModel):
    type: Literal["LineString"] = "LineString"
    coordinates: list[tuple[float, float]] = Field(description="[lon, lat] positions")


class WindowMeta(BaseModel):
    since: datetime
    until: datetime


class PieceProperties(BaseModel):
    piece_id: int
    route_id: int
    seq: int = Field(description="order of the piece along its route")
    start_m: float = Field(description="distance along the route, metres")
    end_m: float
    latest_mu: float | None = Field(description="μ of the latest observation in the window")
    min_mu: float | None = Field(description="lowest μ observed in the window")
    observations: int = Field(description="observations snapped to the piece in the window")
    last_observed_at: datetime | None
    last_truck_id: int | None
    last_truck: str | None = Field(description="name of the truck that observed it last")
    treated: bool = Field(description="material landed on the piece in the window")


class PieceFeature(BaseModel):
    type: Literal["Feature"] = "Feature"
    id: int
    geometry: LineGeometry
    properties: PieceProperties


class PiecesMeta(WindowMeta):
    mu_threshold: float
    resolution: Literal["hour"] = Field(
        description="aggregates are per UTC hour: the window is widened to whole hours"
    )


class PieceCollection(BaseModel):
    """Road pieces (≤ 50 m) of the routes in the bbox with their friction in the window."""

    type: Literal["FeatureCollection"] = "FeatureCollection"
    features: list[PieceFeature]
    meta: PiecesMeta


class ObservationProperties(BaseModel):
    run_id: int
    truck_id: int
    t: datetime = Field(description="device time")
    fix_time: datetime | None
    mu: float
    speed_mps: float | None
    heading_deg: float | None
    alt_m: float | None = Field(default=None, description="GPS altitude (GGA), m")
    applicator_on: bool
    applicator_reason: str
    quality: list[str]


class ObservationFeature(BaseModel):
    type: Literal["Feature"] = "Feature"
    geometry: PointGeometry
    properties: ObservationProperties


class ObservationCollection(BaseModel):
    """A page of observations in device-time order."""

    type: Literal["FeatureCollection"] = "FeatureCollection"
    features: list[ObservationFeature]
    next_cursor: str | None = Field(description="pass as `cursor` for the next page; null: last")


class SpotProperties(BaseModel):
    spot_id: int
    run_id: int
    truck_id: int
    truck: str
    seen_at: datetime = Field(description="when the truck's wheel reached the spot")
    seen_until: datetime
    start_m: float = Field(description="distance along the run where the spot starts")
    end_m: float
    length_m: float
    min_mu: float
    mu_threshold: float
    treatment: Literal["fully", "partly", "not"] = Field(
        description="how much of the spot the landed material covered"
    )
    treated_m: float
    untreated_m: float


class SpotFeature(BaseModel):
    type: Literal["Feature"] = "Feature"
    id: int
    geometry: LineGeometry
    properties: SpotProperties


class SpotsMeta(WindowMeta):
    total: int
    limit: int
    offset: int


class SpotCollection(BaseModel):
    """Slippery spots (μ below the threshold) with their treatment, newest first."""

    type: Literal["FeatureCollection"] = "FeatureCollection"
    features: list[SpotFeature]
    meta: SpotsMeta


class Figures(BaseModel):
    km_driven: float
    km_below_threshold: float = Field(description="length of slippery spots")
    km_below_treated: float = Field(description="of which covered by landed material")
    share_treated: float | None = Field(description="km_below_treated / km_below_threshold")
    slippery_spots: int
    untreated_spots: int = Field(description="spots not fully treated")
    untreated_m: float
    material: MaterialFigures | None = Field(
        description="material laid in the window and the always-on counterfactual "
        "(as GET /fleet/material, over the same whole hours); null when the window holds "
        "more runs than are counted at once (GET /fleet/material answers 422 there)"
    )


class TruckFigures(Figures):
    truck_id: int
    truck: str


class FleetFigures(Figures):
    """Fleet figures for a window (whole UTC hours)."""

    since: datetime
    until: datetime
    mu_threshold: float
    trucks: list[TruckFigures]


class SegmentFeatureCollection(BaseModel):
    """Treatment segments as GeoJSON (properties as in SegmentOut)."""

    type: Literal["FeatureCollection"] = "FeatureCollection"
    features: list[dict[str, Any]]
    generated_at: datetime
