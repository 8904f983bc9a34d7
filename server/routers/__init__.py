"""All routers, gathered in one place."""

from fastapi import APIRouter

from server.routers import (  # issue 6
    alerts,
    auth,
    exports,
    fleet_calibration,
    health,
    maps,
    pages,
    route_drafts,
    route_packages,
    routes,
    runs,
    tiles,
    trucks,
    uploads,
    users,
)

api_router = APIRouter()
api_router.include_router(health.router)
api_router.include_router(auth.router)
api_router.include_router(users.router)
api_router.include_router(trucks.router)
api_router.include_router(uploads.router)
api_router.include_router(runs.router)
api_router.include_router(pages.router)  # web pages (issue 7)
api_router.include_router(maps.router)  # issue 6: friction maps
api_router.include_router(tiles.router)  # issue 6
api_router.include_router(route_drafts.router)  # truck map-creation drafts
api_router.include_router(routes.router)  # issue 6: routes and treatment segments
api_router.include_router(route_packages.router)  # issue 6
api_router.include_router(exports.router)  # issue 6
api_router.include_router(fleet_calibration.router)  # issue 18: wheel cross-calibration
api_router.include_router(alerts.router)  # issue 18: alerts
