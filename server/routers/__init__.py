"""All routers, gathered in one place."""

from fastapi import APIRouter

from server.routers import health

api_router = APIRouter()
api_router.include_router(health.router)
from server.routers import pages  # noqa: E402  (web pages, issue 7)

api_router.include_router(pages.router)
