"""Alerts: webhooks and the delivery log (admin), e-mail subscriptions (each user)."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Query, Response, status

from server.auth import Admin, Reader
from server.deps import SessionDep, SettingsDep
from server.errors import problem_responses
from server.models.alerts import DeliveryStatus
from server.schemas.alerts import (
    AlertOut,
    DeliveryOut,
    SubscriptionIn,
    SubscriptionOut,
    WebhookCreate,
    WebhookCreated,
    WebhookOut,
)
from server.schemas.fields import Id
from server.services.alerts import admin

router = APIRouter(prefix="/api/v1/alerts", tags=["alerts"])

Limit = Annotated[int, Query(ge=1, le=500, description="at most this many, newest first")]


@router.get(
    "",
    response_model=list[AlertOut],
    summary="Recent alerts",
    responses=problem_responses(401, 403, 422),
)
def list_alerts(
    _: Reader, session: SessionDep, settings: SettingsDep, limit: Limit = 100
) -> list[AlertOut]:
    return admin.recent_alerts(session, limit, settings.units)


@router.get(
    "/webhooks",
    response_model=list[WebhookOut],
    summary="List webhooks",
    responses=problem_responses(401, 403),
)
def list_webhooks(_: Admin, session: SessionDep) -> list[WebhookOut]:
    return admin.list_webhooks(session)


@router.post(
    "/webhooks",
    response_model=WebhookCreated,
    status_code=status.HTTP_201_CREATED,
    summary="Add a webhook",
    description="Every alert is POSTed to the URL as JSON, signed in the "
    "`Frictionmap-Signature: t=<unix s>,v1=<hex HMAC-SHA256 of '<t>.<body>'>` header with "
    "the secret answered here (only here). 422 when the URL is not http(s), carries "
    "credentials, or (by default) resolves to a non-public address.",
    responses=problem_responses(401, 403, 422),
)
def create_webhook(
    data: WebhookCreate, principal: Admin, session: SessionDep, settings: SettingsDep
) -> WebhookCreated:
    return admin.create_webhook(session, data, principal.name, settings.webhook_allow_private)


@router.delete(
    "/webhooks/{webhook_id}",
    status_code=status.HTTP_204_NO_CONTENT,
    summary="Delete a webhook (its pending deliveries fail; the log keeps them)",
    responses=problem_responses(401, 403, 404, 422),
)
def delete_webhook(webhook_id: Id, _: Admin, session: SessionDep) -> Response:
    admin.delete_webhook(session, webhook_id)
    return Response(status_code=status.HTTP_204_NO_CONTENT)


@router.get(
    "/deliveries",
    response_model=list[DeliveryOut],
    summary="The delivery log: each alert to each target, its attempts and last error",
    responses=problem_responses(401, 403, 422),
)
def list_deliveries(
    _: Admin,
    session: SessionDep,
    settings: SettingsDep,
    limit: Limit = 100,
    status_in: Annotated[
        list[DeliveryStatus] | None,
        Query(alias="status", max_length=3, description="only these statuses"),
    ] = None,
) -> list[DeliveryOut]:
    return admin.deliveries(session, limit, settings.units, status_in or ())


@router.get(
    "/subscriptions",
    response_model=list[SubscriptionOut],
    summary="Your e-mail subscriptions by route",
    responses=problem_responses(401, 403),
)
def my_subscriptions(principal: Reader, session: SessionDep) -> list[SubscriptionOut]:
    assert principal.user_id is not None
    return admin.subscriptions(session, principal.user_id)


@router.put(
    "/subscriptions/{route_id}",
    response_model=SubscriptionOut,
    summary="Get the route's alerts by e-mail (or change the address)",
    responses=problem_responses(401, 403, 404, 422),
)
def subscribe(
    route_id: Id, data: SubscriptionIn, principal: Reader, session: SessionDep
) -> SubscriptionOut:
    assert principal.user_id is not None
    return admin.subscribe(session, principal.user_id, route_id, data.email)


@router.delete(
    "/subscriptions/{route_id}",
    status_code=status.HTTP_204_NO_CONTENT,
    summary="Stop the route's alerts",
    responses=problem_responses(401, 403, 404, 422),
)
def unsubscribe(route_id: Id, principal: Reader, session: SessionDep) -> Response:
    assert principal.user_id is not None
    admin.unsubscribe(session, principal.user_id, route_id)
    return Response(status_code=status.HTTP_204_NO_CONTENT)
