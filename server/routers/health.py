"""Liveness and database health."""

from __future__ import annotations

from fastapi import APIRouter
from pydantic import BaseModel

from server.deps import SessionDep
from server.services import health as health_service

router = APIRouter(tags=["health"])


class Health(BaseModel):
    status: str
    database: str
    postgis: str
    migration: str | None


@router.get("/health", response_model=Health, summary="Server, database and PostGIS versions")
def get_health(session: SessionDep) -> Health:
    return Health(status="ok", **health_service.database_versions(session))
