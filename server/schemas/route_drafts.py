"""A route draft recorded by a truck in map-creation mode (report §3.6, Figures 3.22-3.23).

The body is the GeoJSON FeatureCollection the edge agent writes: one LineString feature
(``kind`` = ``route``) with the recorded GPS track (altitude as z), and a Point feature per
mark the operator tapped (``kind`` = a treatment segment kind, e.g. ``stop_sign``).
"""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

from domain.vocabulary import SegmentKind
from server.schemas.fields import Number
from server.schemas.routes import LineString


class DraftPoint(BaseModel):
    model_config = ConfigDict(extra="forbid")

    type: Literal["Point"] = "Point"
    coordinates: list[Number] = Field(min_length=2, max_length=3)


class DraftFeature(BaseModel):
    model_config = ConfigDict(extra="ignore")

    type: Literal["Feature"] = "Feature"
    geometry: LineString | DraftPoint
    properties: dict[str, Any] = Field(default_factory=dict)


class RouteDraft(BaseModel):
    model_config = ConfigDict(extra="ignore")

    type: Literal["FeatureCollection"] = "FeatureCollection"
    features: list[DraftFeature] = Field(min_length=1)

    @model_validator(mode="after")
    def _one_route_line(self) -> RouteDraft:
        lines = [f for f in self.features if isinstance(f.geometry, LineString)]
        if len(lines) != 1:
            raise ValueError(f"a draft has exactly one LineString (the route); got {len(lines)}")
        for i, f in enumerate(self.features):
            if isinstance(f.geometry, DraftPoint):
                kind = f.properties.get("kind")
                if not isinstance(kind, str) or kind not in {k.value for k in SegmentKind}:
                    raise ValueError(
                        f"features[{i}].properties.kind: {kind!r} is not a segment kind "
                        f"({', '.join(k.value for k in SegmentKind)})"
                    )
        return self

    @property
    def line(self) -> LineString:
        return next(f.geometry for f in self.features if isinstance(f.geometry, LineString))

    @property
    def marks(self) -> list[tuple[SegmentKind, float, float]]:
        """(kind, lon, lat) of every tapped mark."""
        return [
            (
                SegmentKind(f.properties["kind"]),
                f.geometry.coordinates[0],
                f.geometry.coordinates[1],
            )
            for f in self.features
            if isinstance(f.geometry, DraftPoint)
        ]
