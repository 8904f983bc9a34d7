"""Spread rates and the material accounting's answer (``server.services.material``)."""

from __future__ import annotations

from datetime import datetime
from typing import Annotated

from pydantic import BaseModel, ConfigDict, Field

from domain.material import LANES_MAX, MATERIAL_NAME_PATTERN, SPREAD_RATE_MAX_KG_PER_LANE_KM
from server.schemas.fields import Number, Time


class SpreadRateIn(BaseModel):
    """A truck's spread rate from ``valid_from`` (default: now) until its next rate."""

    model_config = ConfigDict(extra="forbid")

    material: Annotated[
        str,
        Field(min_length=1, max_length=32, pattern=MATERIAL_NAME_PATTERN),
    ]
    kg_per_lane_km: Annotated[
        Number,
        Field(ge=0, le=SPREAD_RATE_MAX_KG_PER_LANE_KM, description="kg per lane-km"),
    ]
    lanes: Annotated[Number, Field(gt=0, le=LANES_MAX, description="lanes one pass covers")] = 1.0
    valid_from: Time | None = Field(
        default=None, description="from when the rate holds; default: now"
    )


class SpreadRateOut(BaseModel):
    id: int
    truck_id: int
    material: str
    kg_per_lane_km: float
    lanes: float
    valid_from: datetime
    set_by: str
    set_at: datetime


class MaterialFigures(BaseModel):
    """Material laid by passes, and the always-on counterfactual for the same passes.
    ``on_low_mu_kg + on_segments_kg + waste_kg = material_kg``; lengths are lane-km
    (length × lanes a pass covers) except ``km_driven``."""

    passes: int = Field(description="runs that contribute")
    km_driven: float
    lane_km_driven: float
    lane_km_treated: float = Field(description="where material landed")
    low_mu_lane_km: float = Field(description="driven with μ below the threshold")
    low_mu_treated_lane_km: float
    low_mu_treated_share: float | None
    unrated_lane_km: float = Field(description="treated with no known rate (no mass counted)")
    material_kg: float
    on_low_mu_kg: float = Field(description="landed where μ < threshold")
    on_segments_kg: float = Field(description="landed on treatment segments with μ ≥ threshold")
    waste_kg: float = Field(description="landed with μ ≥ threshold outside every segment")
    always_on_kg: float = Field(description="the same passes spreading wherever they drove")
    saved_kg: float = Field(description="always_on_kg − material_kg")
    saved_share: float | None


class MaterialRow(MaterialFigures):
    truck_id: int
    truck: str | None
    route_id: int | None = Field(description="null: driven on no route")
    route: str | None
    material: str


class MaterialTruck(MaterialFigures):
    truck_id: int
    truck: str | None


class MaterialReport(BaseModel):
    since: datetime
    until: datetime
    mu_threshold: float
    truck_id: int | None
    route_id: int | None
    rows: list[MaterialRow] = Field(description="per truck, route and material")
    trucks: list[MaterialTruck] = Field(description="per truck, over routes and materials")
    total: MaterialFigures
