"""A supervisor's acknowledgement of a slippery spot."""

from __future__ import annotations

from datetime import datetime

from pydantic import BaseModel, ConfigDict, Field


class SpotAcknowledgementIn(BaseModel):
    model_config = ConfigDict(extra="forbid")

    note: str = Field(default="", max_length=500, description="what was done or decided")


class SpotAcknowledgement(BaseModel):
    spot_id: int
    by: str = Field(description="the user who acknowledged it")
    at: datetime
    note: str
