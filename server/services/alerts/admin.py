"""Webhooks (admin), e-mail subscriptions (each user for themself), alerts and the log."""

from __future__ import annotations

from collections.abc import Sequence

from sqlalchemy import select, update
from sqlalchemy.dialects.postgresql import insert
from sqlalchemy.orm import Session

from domain.units import UnitSystem
from server.errors import NotFoundError
from server.models.alerts import (
    Alert,
    AlertDelivery,
    AlertSubscription,
    DeliveryStatus,
    Webhook,
)
from server.models.routes import Route
from server.schemas.alerts import (
    AlertOut,
    DeliveryOut,
    SubscriptionOut,
    WebhookCreate,
    WebhookCreated,
    WebhookOut,
)
from server.services.alerts import signing, summaries, targets


def create_webhook(
    session: Session, data: WebhookCreate, created_by: str, allow_private: bool
) -> WebhookCreated:
    url = targets.validated_url(data.url, allow_private)
    hook = Webhook(
        url=url, secret=signing.new_secret(), description=data.description, created_by=created_by
    )
    session.add(hook)
    session.commit()
    session.refresh(hook)
    return WebhookCreated(**WebhookOut.model_validate(hook).model_dump(), secret=hook.secret)


def list_webhooks(session: Session) -> list[WebhookOut]:
    hooks = session.scalars(select(Webhook).order_by(Webhook.id)).all()
    return [WebhookOut.model_validate(h) for h in hooks]


def delete_webhook(session: Session, webhook_id: int) -> None:
    """Delete it; its pending deliveries are failed (the log keeps every row)."""
    hook = session.get(Webhook, webhook_id)
    if hook is None:
        raise NotFoundError(f"webhook {webhook_id} does not exist")
    session.execute(
        update(AlertDelivery)
        .where(
            AlertDelivery.webhook_id == webhook_id,
            AlertDelivery.status == DeliveryStatus.PENDING.value,
        )
        .values(
            status=DeliveryStatus.FAILED.value,
            last_error="the webhook was deleted",
            next_attempt_at=None,
        )
    )
    session.delete(hook)
    session.commit()


def _route_name(session: Session, route_id: int) -> str:
    name = session.scalar(select(Route.name).where(Route.id == route_id))
    if name is None:
        raise NotFoundError(f"route {route_id} does not exist")
    return name


def subscriptions(session: Session, user_id: int) -> list[SubscriptionOut]:
    rows = session.execute(
        select(AlertSubscription, Route.name)
        .join(Route, Route.id == AlertSubscription.route_id)
        .where(AlertSubscription.user_id == user_id)
        .order_by(Route.name, Route.id)
    ).all()
    return [
        SubscriptionOut(route_id=s.route_id, route=name, email=s.email, created_at=s.created_at)
        for s, name in rows
    ]


def subscribe(session: Session, user_id: int, route_id: int, email: str) -> SubscriptionOut:
    """Subscribe (or change the address of) the user to the route's alerts by e-mail."""
    name = _route_name(session, route_id)
    sub = session.execute(
        insert(AlertSubscription)
        .values(user_id=user_id, route_id=route_id, email=email)
        .on_conflict_do_update(index_elements=["user_id", "route_id"], set_={"email": email})
        .returning(AlertSubscription)
    ).scalar_one()
    session.commit()
    return SubscriptionOut(
        route_id=route_id, route=name, email=sub.email, created_at=sub.created_at
    )


def unsubscribe(session: Session, user_id: int, route_id: int) -> None:
    sub = session.get(AlertSubscription, (user_id, route_id))
    if sub is None:
        raise NotFoundError(f"you are not subscribed to route {route_id}")
    session.delete(sub)
    session.commit()


def recent_alerts(session: Session, limit: int, units: UnitSystem) -> list[AlertOut]:
    """The newest alerts, their summaries in ``units``."""
    alerts = session.scalars(select(Alert).order_by(Alert.id.desc()).limit(limit)).all()
    return [
        AlertOut(
            id=a.id,
            kind=a.kind,
            summary=summaries.summary(a.kind, a.details, units),
            occurred_at=a.occurred_at,
            created_at=a.created_at,
            route_id=a.route_id,
            truck_id=a.truck_id,
            details=a.details,
        )
        for a in alerts
    ]


def deliveries(
    session: Session, limit: int, units: UnitSystem, status: Sequence[DeliveryStatus] = ()
) -> list[DeliveryOut]:
    """The delivery log, newest first (the alerts' summaries in ``units``)."""
    query = (
        select(AlertDelivery, Alert.kind, Alert.details)
        .join(Alert, Alert.id == AlertDelivery.alert_id)
        .order_by(AlertDelivery.id.desc())
        .limit(limit)
    )
    if status:
        query = query.where(AlertDelivery.status.in_([s.value for s in status]))
    return [
        DeliveryOut(
            id=d.id,
            alert_id=d.alert_id,
            kind=kind,
            summary=summaries.summary(kind, details, units),
            channel=d.channel,
            webhook_id=d.webhook_id,
            target=d.target,
            status=d.status,
            attempts=d.attempts,
            last_attempt_at=d.last_attempt_at,
            next_attempt_at=d.next_attempt_at,
            last_status_code=d.last_status_code,
            last_error=d.last_error,
            delivered_at=d.delivered_at,
            created_at=d.created_at,
        )
        for d, kind, details in session.execute(query).all()
    ]
