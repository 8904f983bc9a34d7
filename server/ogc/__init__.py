"""The public road-condition feed: OGC API - Features (Part 1 Core, GeoJSON, HTML, OpenAPI
3.0) under /ogc, a road-conditions vector tile and the public map page (issue 19).

The few endpoints the standard needs are written with FastAPI here, over SQL views of our
own tables, rather than mounting tipg or pygeoapi: both bring their own app, settings,
database pools and templates, and neither could apply our delay, access rules and rate
limit or leave out truck identity without as much code again (docs/ogc.md).
"""

from __future__ import annotations

from fastapi import FastAPI

from server.ogc.access import FeedState
from server.ogc.router import router


def install_ogc(app: FastAPI) -> None:
    """Add the feed's routes (outside the main OpenAPI schema) and its per-app state."""
    app.state.ogc = FeedState()
    app.include_router(router)
