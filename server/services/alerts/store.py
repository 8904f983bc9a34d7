"""Raising an alert: store it once (by its dedupe key) and queue one delivery per target.

Targets: every active webhook (admin-level, all alerts) and, for an alert on a route,
every user subscribed to that route by e-mail. Runs in the caller's transaction, so an
alert and its deliveries commit with the judgement that raised them, or not at all.
"""

from __future__ import annotations

from datetime import datetime
from typing import Any

from sqlalchemy import select, text
from sqlalchemy.dialects.postgresql import insert
from sqlalchemy.orm import Session

from server.models.alerts import (
    Alert,
    AlertDelivery,
    AlertKind,
    AlertSubscription,
    Channel,
    DeliveryStatus,
    Webhook,
)
from server.models.users import User


def raise_alert(
    session: Session,
    kind: AlertKind,
    dedupe_key: str,
    *,
    occurred_at: datetime,
    details: dict[str, Any],
    route_id: int | None = None,
    truck_id: int | None = None,
) -> int | None:
    """Store the alert and its deliveries; the new alert's id, or None if the key was
    already raised (nothing is added then). ``details`` are the facts, in SI units: the
    summary people read is written from them when shown (``summaries.summary``)."""
    key = dedupe_key[:200]
    if session.scalar(select(Alert.id).where(Alert.dedupe_key == key)) is not None:
        return None  # the usual repeat, looked up first: ON CONFLICT would use up an id
    alert_id = session.execute(
        insert(Alert)
        .values(
            kind=kind.value,
            dedupe_key=key,
            route_id=route_id,
            truck_id=truck_id,
            occurred_at=occurred_at,
            details=details,
        )
        .on_conflict_do_nothing(index_elements=["dedupe_key"])
        .returning(Alert.id)
    ).scalar_one_or_none()
    if alert_id is None:
        return None
    rows: list[dict[str, Any]] = [
        {"channel": Channel.WEBHOOK.value, "webhook_id": wid, "target": url}
        for wid, url in session.execute(
            select(Webhook.id, Webhook.url).where(Webhook.is_active).order_by(Webhook.id)
        ).all()
    ]
    if route_id is not None:
        rows += [
            {"channel": Channel.EMAIL.value, "webhook_id": None, "target": email}
            for (email,) in session.execute(
                select(AlertSubscription.email)
                .join(User, User.id == AlertSubscription.user_id)
                .where(AlertSubscription.route_id == route_id, User.is_active)
                .distinct()
                .order_by(AlertSubscription.email)
            ).all()
        ]
    if rows:
        session.execute(
            insert(AlertDelivery).values(
                [
                    {
                        **r,
                        "alert_id": alert_id,
                        "status": DeliveryStatus.PENDING.value,
                    }
                    for r in rows
                ]
            )
        )
    return int(alert_id)


def truck_route(session: Session, truck_id: int) -> tuple[str, int | None] | None:
    """The truck's name and assigned route, or None for an unknown truck."""
    row = session.execute(
        text("SELECT name, route_id FROM trucks WHERE id = :t"), {"t": truck_id}
    ).one_or_none()
    return None if row is None else (str(row[0]), row[1])
