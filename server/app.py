"""Application factory: builds the FastAPI app from a ``Settings`` object."""

from __future__ import annotations

import logging
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager

from fastapi import FastAPI
from fastapi.staticfiles import StaticFiles

from server.db import make_engine, make_session_factory
from server.errors import install_error_handlers
from server.middleware.body_limit import BodyLimitMiddleware
from server.middleware.security import BrowserSecurityMiddleware
from server.ogc import install_ogc
from server.openapi import install_openapi
from server.routers import api_router, material, shift_report
from server.security import resolve_secret_key
from server.services.alerts.worker import AlertWorker
from server.services.login_guard import LoginGuard
from server.services.map_worker import MapRefreshWorker
from server.services.read_routing import ReadRouting
from server.settings import Settings, get_settings
from server.web_assets import STATIC_PREFIX, WEB_DIR

log = logging.getLogger(__name__)

LARGE_BODY_PATHS = ("/api/v1/uploads", "/api/v1/routes/drafts", "/api/v1/routes/import")
"""What trucks send (observation batches, recorded routes) and imported route files may be
up to max_upload_bytes."""


def create_app(settings: Settings | None = None) -> FastAPI:
    """The server app; nothing heavy is created before this is called."""
    settings = settings or get_settings()
    settings = settings.model_copy(update={"secret_key": resolve_secret_key(settings)})
    engine = make_engine(settings.resolved_database_url())
    read_routing = ReadRouting.from_settings(settings, engine)

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        worker = None
        if settings.map_refresh_interval_s > 0:
            worker = MapRefreshWorker(
                app.state.session_factory, settings.mu_threshold, settings.map_refresh_interval_s
            )
            worker.start()
        alert_worker = None
        if settings.alert_interval_s > 0:  # alerts: offline trucks, deliveries (issue 18)
            alert_worker = AlertWorker(app.state.session_factory, settings)
            alert_worker.start()
        yield
        if worker is not None:
            worker.stop()
        if alert_worker is not None:
            alert_worker.stop()
        read_routing.dispose()
        engine.dispose()

    app = FastAPI(
        title="frictionmap fleet server",
        version="0.1.0",
        description="Road friction maps, treatment segments and truck uploads "
        "for winter road maintenance (after MN/RC 2010-07).",
        lifespan=lifespan,
        docs_url=None,  # served from vendored Swagger UI by server.routers.pages
        redoc_url=None,
    )
    app.state.settings = settings
    app.state.engine = engine
    app.state.session_factory = make_session_factory(engine)
    app.state.read_routing = read_routing
    app.state.login_guard = LoginGuard(settings)
    app.add_middleware(BrowserSecurityMiddleware, tile_url=settings.tile_url)
    app.include_router(api_router)
    app.include_router(material.router)  # issue 18: spread rates, material accounting
    app.include_router(shift_report.router)  # issue 18: proof of treatment
    install_ogc(app)  # the public road-condition feed (OGC API - Features)
    install_error_handlers(app)
    app.add_middleware(
        BodyLimitMiddleware,
        default_limit=settings.max_body_bytes,
        limits=[(p, settings.max_upload_bytes) for p in LARGE_BODY_PATHS],
    )
    install_openapi(app)
    app.mount(STATIC_PREFIX, StaticFiles(directory=WEB_DIR), name="static")
    return app
