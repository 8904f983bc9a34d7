"""Response documents of the feed (OGC API - Features Part 1 Core, JSON encodings)."""

from __future__ import annotations

from typing import Any

from pydantic import BaseModel, ConfigDict, Field

CRS84 = "http://www.opengis.net/def/crs/OGC/1.3/CRS84"
GREGORIAN = "http://www.opengis.net/def/uom/ISO-8601/0/Gregorian"


class Link(BaseModel):
    model_config = ConfigDict(extra="forbid")

    href: str
    rel: str
    type: str | None = None
    title: str | None = None


class LandingPage(BaseModel):
    title: str
    description: str
    links: list[Link]


class Conformance(BaseModel):
    conformsTo: list[str]  # noqa: N815 (the standard's name)
    links: list[Link] = []


class SpatialExtent(BaseModel):
    bbox: list[list[float]] = Field(description="[[west, south, east, north]]")
    crs: str = CRS84


class TemporalExtent(BaseModel):
    interval: list[list[str | None]] = Field(description="[[start, end]]; null for open")
    trs: str = GREGORIAN


class Extent(BaseModel):
    spatial: SpatialExtent | None = None
    temporal: TemporalExtent | None = None


class Collection(BaseModel):
    id: str
    title: str
    description: str
    links: list[Link]
    extent: Extent
    itemType: str = "feature"  # noqa: N815
    crs: list[str] = [CRS84]


class Collections(BaseModel):
    links: list[Link]
    collections: list[Collection]


class Feature(BaseModel):
    type: str = "Feature"
    id: int | str
    geometry: dict[str, Any]
    properties: dict[str, Any]
    links: list[Link] | None = Field(default=None, description="on a single feature")


class FeatureCollection(BaseModel):
    type: str = "FeatureCollection"
    features: list[Feature]
    links: list[Link]
    timeStamp: str  # noqa: N815
    numberMatched: int  # noqa: N815
    numberReturned: int  # noqa: N815
