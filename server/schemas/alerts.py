"""Alerts: webhooks (admin), e-mail subscriptions by route (each user), the delivery log."""

from __future__ import annotations

from datetime import datetime
from typing import Any

from pydantic import BaseModel, ConfigDict, Field

from domain.fields import Text
from server.models.alerts import AlertKind, Channel, DeliveryStatus
from server.services.alerts.targets import MAX_URL_LENGTH

EMAIL_PATTERN = r"^[^@\s<>,;\"]+@[^@\s<>,;\"]+\.[^@\s<>,;\"]+$"
"""one plain address (no display name, no list): what goes into the To header"""


class WebhookCreate(BaseModel):
    model_config = ConfigDict(extra="forbid")

    url: Text = Field(
        min_length=1,
        max_length=MAX_URL_LENGTH,
        description="http(s) URL that gets every alert as a signed JSON POST; by default "
        "its host must resolve to public addresses only",
    )
    description: Text = Field(default="", max_length=200)


class WebhookOut(BaseModel):
    model_config = ConfigDict(from_attributes=True)

    id: int
    url: str
    description: str
    created_by: str
    created_at: datetime


class WebhookCreated(WebhookOut):
    secret: str = Field(
        description="HMAC-SHA256 key of the Frictionmap-Signature header; shown only now"
    )


class SubscriptionIn(BaseModel):
    model_config = ConfigDict(extra="forbid")

    email: str = Field(
        min_length=3,
        max_length=254,
        pattern=EMAIL_PATTERN,
        description="where the alerts of the route go (one address: name@host.domain)",
    )


class SubscriptionOut(BaseModel):
    model_config = ConfigDict(from_attributes=True)

    route_id: int
    route: str
    email: str
    created_at: datetime


SUMMARY_DOC = "one line for people, in the server's units (FRICTIONMAP_UNITS), from details"


class AlertOut(BaseModel):
    id: int
    kind: AlertKind
    summary: str = Field(description=SUMMARY_DOC)
    occurred_at: datetime
    created_at: datetime
    route_id: int | None
    truck_id: int | None
    details: dict[str, Any]


class DeliveryOut(BaseModel):
    id: int
    alert_id: int
    kind: AlertKind
    summary: str = Field(description=SUMMARY_DOC)
    channel: Channel
    webhook_id: int | None
    target: str
    status: DeliveryStatus
    attempts: int
    last_attempt_at: datetime | None
    next_attempt_at: datetime | None
    last_status_code: int | None
    last_error: str
    delivered_at: datetime | None
    created_at: datetime
