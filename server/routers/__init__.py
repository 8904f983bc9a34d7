"""All routers, gathered in one place."""

from fastapi import APIRouter

from server.routers import auth, health, pages, runs, trucks, uploads, users

api_router = APIRouter()
api_router.include_router(health.router)
api_router.include_router(auth.router)
api_router.include_router(users.router)
api_router.include_router(trucks.router)
api_router.include_router(uploads.router)
api_router.include_router(runs.router)
api_router.include_router(pages.router)  # web pages (issue 7)
