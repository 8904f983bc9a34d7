"""Liveness and database health: ok/not ok for anyone, versions for signed-in users."""

from __future__ import annotations

from fastapi import APIRouter
from fastapi.responses import JSONResponse
from pydantic import BaseModel, Field

from server.auth import ANONYMOUS_ALLOWED, BearerCredentials, SessionCookie, lenient_principal
from server.deps import SessionDep, SettingsDep
from server.services import health as health_service

router = APIRouter(tags=["health"])


class Health(BaseModel):
    status: str = Field(description="ok, or not ok when the database does not answer")
    database: str | None = Field(default=None, description="PostgreSQL version (signed in)")
    postgis: str | None = Field(default=None, description="PostGIS version (signed in)")
    migration: str | None = Field(default=None, description="applied Alembic revision (signed in)")


@router.get(
    "/health",
    response_model=Health,
    response_model_exclude_none=True,
    summary="Whether the server and its database work (versions for signed-in users)",
    description="Anonymous callers get only `status`; callers with a user session or token "
    "also get the database, PostGIS and migration versions. 503 when the database is down.",
    responses={503: {"model": Health, "description": "The database does not answer"}},
    openapi_extra=ANONYMOUS_ALLOWED,
)
def get_health(
    session: SessionDep, settings: SettingsDep, bearer: BearerCredentials, cookie: SessionCookie
) -> Health | JSONResponse:
    if not health_service.database_ok(session):  # before reading who calls: that needs it
        return JSONResponse({"status": "not ok"}, status_code=503)
    principal = lenient_principal(session, settings, bearer, cookie)
    if principal is None or principal.user_id is None:
        return Health(status="ok")
    return Health(status="ok", **health_service.database_versions(session))
