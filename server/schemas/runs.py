"""Runs and a run's track (GeoJSON with its μ profile)."""

from __future__ import annotations

from datetime import datetime
from typing import Literal

from pydantic import BaseModel, Field


class RunOut(BaseModel):
    id: int
    truck_id: int
    truck_name: str
    client_run_id: str = Field(description="the truck's own id for the run")
    calibration_id: str | None
    started_at: datetime | None = Field(description="earliest device time stored")
    ended_at: datetime | None = Field(description="latest device time stored")
    observation_count: int
    event_count: int
    first_received_at: datetime
    last_received_at: datetime


class RunPage(BaseModel):
    items: list[RunOut]
    total: int
    limit: int
    offset: int


class MuProfile(BaseModel):
    """Per-vertex values of the track, parallel to its coordinates (time order)."""

    t: list[datetime] = Field(description="device time of each vertex")
    distance_m: list[float] = Field(description="distance along the track, metres")
    mu: list[float]
    speed_mps: list[float | None]
    applicator_on: list[bool]


class TrackProperties(BaseModel):
    run_id: int
    truck_id: int
    started_at: datetime | None
    ended_at: datetime | None
    observation_count: int
    length_m: float
    mu_min: float | None
    mu_mean: float | None
    coordinateProperties: MuProfile = Field(  # noqa: N815  (GeoJSON convention's name)
        description="per-vertex μ profile (the GeoJSON coordinateProperties convention)"
    )


class LineStringGeometry(BaseModel):
    type: Literal["LineString"] = "LineString"
    coordinates: list[tuple[float, float]] = Field(description="[lon, lat] in time order")


class TrackFeature(BaseModel):
    """A run's track as a GeoJSON Feature (RFC 7946)."""

    type: Literal["Feature"] = "Feature"
    geometry: LineStringGeometry | None = Field(
        description="null when the run has fewer than two observations"
    )
    properties: TrackProperties
