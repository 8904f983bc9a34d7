"""API schemas of the fleet's wheel cross-calibration (docs/maps.md)."""

from __future__ import annotations

from datetime import datetime

from pydantic import BaseModel, ConfigDict, Field

from server.schemas.fields import Time


class Thresholds(BaseModel):
    bias_mu: float = Field(description="|bias| from this (μ) flags a wheel")
    gain: float = Field(description="|gain - 1| from this flags a wheel")
    min_pairs: int = Field(description="pairs a wheel needs before it is judged")
    bucket_s: float = Field(description="passes within one bucket read the same surface")


class Correction(BaseModel):
    """What turns the wheel's μ into the fleet's: ``gain * mu + offset_mu``."""

    gain: float
    offset_mu: float


class WheelEstimate(BaseModel):
    """One truck's wheel under one calibration id, against the fleet."""

    truck_id: int
    truck_name: str
    calibration_id: str | None = Field(description="the calibration id on the data")
    current: bool = Field(description="the truck's latest data in the window carry this id")
    passes: int = Field(description="this wheel's passes in cells shared with other wheels")
    cells: int = Field(description="pieces × time buckets it shared with another wheel")
    pairs: int = Field(description="pairs of its passes with another wheel's in the same cell")
    bias_mu: float = Field(description="its reading minus the fleet's at the fleet's mean μ")
    bias_ci_mu: tuple[float, float] = Field(description="95 % bootstrap interval of the bias")
    gain: float = Field(description="its gain against the fleet (1: the same slope)")
    gain_ci: tuple[float, float] | None = Field(
        description="95 % bootstrap interval of the gain; null when the cells it read span "
        "too little μ to tell a gain from a bias (the gain is then 1)"
    )
    flagged: bool = Field(description="the wheel drifts: see reasons")
    reasons: list[str] = Field(description="why it is flagged (or why it is not judged)")
    correction: Correction = Field(description="the correction that would undo its drift")


class FleetCalibration(BaseModel):
    since: datetime
    until: datetime
    mu_ref: float | None = Field(description="the fleet's mean μ over the cells (the pivot)")
    scale_mu: float | None = Field(description="robust std dev of a pass's residual (μ)")
    cells: int
    passes: int
    thresholds: Thresholds
    wheels: list[WheelEstimate]


class FlaggedWheel(BaseModel):
    """A flagged wheel, for alerts and the supervisor map."""

    truck_id: int
    truck_name: str
    calibration_id: str | None
    bias_mu: float
    gain: float
    pairs: int
    reasons: list[str]


class CorrectionAccept(BaseModel):
    """Accept the fleet's estimate of a truck's wheel over a window as its correction."""

    model_config = ConfigDict(extra="forbid")

    since: Time
    until: Time


class WheelCorrectionOut(BaseModel):
    id: int
    truck_id: int
    calibration_id: str
    base_calibration_id: str | None
    estimated_calibration_id: str | None
    gain: float
    offset_mu: float
    bias_mu: float
    wheel_gain: float
    pairs: int
    since: datetime
    until: datetime
    accepted_by: str
    accepted_at: datetime
    revoked_at: datetime | None
    revoked_by: str | None
