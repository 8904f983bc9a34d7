"""All routers, gathered in one place."""

from fastapi import APIRouter

from server.routers import health

api_router = APIRouter()
api_router.include_router(health.router)
