"""Alerts: what happened (one row per event, deduplicated), who is told, and each delivery.

Webhooks are set by an admin; e-mail subscriptions are per user and route. Deliveries
are made when an alert is raised (one per webhook and per subscriber) and sent by the
delivery worker (``server/services/alerts/worker.py``), with retries and back-off.
"""

from __future__ import annotations

from datetime import datetime
from enum import StrEnum
from typing import Any

from sqlalchemy import (
    BigInteger,
    Boolean,
    DateTime,
    ForeignKey,
    Identity,
    Index,
    Integer,
    String,
    Text,
    true,
)
from sqlalchemy.dialects.postgresql import JSONB
from sqlalchemy.orm import Mapped, mapped_column

from server.models._columns import one_of, utc_now_column
from server.models.base import Base


class AlertKind(StrEnum):
    """What an alert is about."""

    UNTREATED_SPOT = "untreated_spot"
    """a new slippery spot on a route that the truck's material did not (fully) cover"""
    TRUCK_OFFLINE = "truck_offline"
    """a truck stopped reporting during its shift"""
    WHEEL_FLAGGED = "wheel_flagged"
    """cross-calibration says a truck's friction wheel drifts from the fleet's"""


class Channel(StrEnum):
    WEBHOOK = "webhook"
    EMAIL = "email"


class DeliveryStatus(StrEnum):
    PENDING = "pending"
    """waiting for its first attempt or a retry"""
    DELIVERED = "delivered"
    FAILED = "failed"
    """gave up: out of attempts, or a target that may not be reached"""


class Webhook(Base):
    """A URL that gets every alert as a signed JSON POST (admin-level)."""

    __tablename__ = "alert_webhooks"

    id: Mapped[int] = mapped_column(Integer, Identity(), primary_key=True)
    url: Mapped[str] = mapped_column(String(2048))
    secret: Mapped[str] = mapped_column(
        String(128), doc="HMAC-SHA256 key of the signature header; shown once, at creation"
    )
    description: Mapped[str] = mapped_column(String(200), server_default="")
    is_active: Mapped[bool] = mapped_column(Boolean, server_default=true())
    created_by: Mapped[str] = mapped_column(String(64))
    created_at: Mapped[datetime] = utc_now_column()


class AlertSubscription(Base):
    """A user wants e-mail about alerts on a route."""

    __tablename__ = "alert_subscriptions"

    user_id: Mapped[int] = mapped_column(
        ForeignKey("users.id", ondelete="CASCADE"), primary_key=True
    )
    route_id: Mapped[int] = mapped_column(
        ForeignKey("routes.id", ondelete="CASCADE"), primary_key=True, index=True
    )
    email: Mapped[str] = mapped_column(String(254))
    created_at: Mapped[datetime] = utc_now_column()


class Alert(Base):
    """One event worth telling. ``dedupe_key`` is unique: raising the same event again
    (a run's spots judged again, the worker looking again) adds nothing."""

    __tablename__ = "alerts"
    __table_args__ = (
        one_of("kind", AlertKind, "kind"),
        Index("ix_alerts_created_at", "created_at"),
    )

    id: Mapped[int] = mapped_column(BigInteger, Identity(), primary_key=True)
    kind: Mapped[str] = mapped_column(String(16))
    dedupe_key: Mapped[str] = mapped_column(String(200), unique=True)
    route_id: Mapped[int | None] = mapped_column(ForeignKey("routes.id", ondelete="SET NULL"))
    truck_id: Mapped[int | None] = mapped_column(ForeignKey("trucks.id", ondelete="SET NULL"))
    occurred_at: Mapped[datetime] = mapped_column(
        DateTime(timezone=True), doc="when it happened, in the data's time"
    )
    details: Mapped[dict[str, Any]] = mapped_column(
        JSONB, doc="the facts, in SI units; the summary is written from them when shown"
    )
    created_at: Mapped[datetime] = utc_now_column()


class AlertDelivery(Base):
    """One alert to one target (a webhook or an e-mail address), with its attempts."""

    __tablename__ = "alert_deliveries"
    __table_args__ = (
        one_of("channel", Channel, "channel"),
        one_of("status", DeliveryStatus, "status"),
        Index("ix_alert_deliveries_due", "status", "next_attempt_at"),
    )

    id: Mapped[int] = mapped_column(BigInteger, Identity(), primary_key=True)
    alert_id: Mapped[int] = mapped_column(ForeignKey("alerts.id", ondelete="CASCADE"), index=True)
    channel: Mapped[str] = mapped_column(String(8))
    webhook_id: Mapped[int | None] = mapped_column(
        ForeignKey("alert_webhooks.id", ondelete="SET NULL"),
        index=True,
        doc="kept as NULL when the webhook is deleted, so the log keeps its history",
    )
    target: Mapped[str] = mapped_column(String(2048), doc="the URL or the e-mail address")
    status: Mapped[str] = mapped_column(String(10))
    attempts: Mapped[int] = mapped_column(Integer, server_default="0")
    next_attempt_at: Mapped[datetime | None] = mapped_column(
        DateTime(timezone=True), doc="when the next try is due; NULL = at once (never tried)"
    )
    last_attempt_at: Mapped[datetime | None] = mapped_column(DateTime(timezone=True))
    last_status_code: Mapped[int | None] = mapped_column(Integer)
    last_error: Mapped[str] = mapped_column(Text, server_default="")
    delivered_at: Mapped[datetime | None] = mapped_column(DateTime(timezone=True))
    created_at: Mapped[datetime] = utc_now_column()
