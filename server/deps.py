"""Dependencies shared by routers, as ``Annotated`` aliases."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Annotated

from fastapi import Depends, Request
from sqlalchemy.exc import DBAPIError
from sqlalchemy.orm import Session

from server.db import session_scope
from server.services import http_cache
from server.services.read_routing import ReadRouting
from server.settings import Settings


def get_session(request: Request) -> Iterator[Session]:
    yield from session_scope(request.app.state.session_factory)


SessionDep = Annotated[Session, Depends(get_session)]
"""A session on the primary: for writes and for reads that must see their own writes."""


def get_read_session(request: Request, primary: SessionDep) -> Iterator[Session]:
    """A session for a read that may be a little behind the primary: on the streaming
    standby while it is up and within the lag bound, else the request's primary session
    (rules: ``server/services/read_routing.py``)."""
    routing: ReadRouting = request.app.state.read_routing
    factory = routing.standby_factory()
    if factory is None:
        yield primary
        return
    try:
        yield from session_scope(factory)
    except DBAPIError:
        routing.invalidate()  # the standby failed mid-read: check it again on the next read
        raise


def get_app_settings(request: Request) -> Settings:
    settings: Settings = request.app.state.settings
    return settings


ReadSessionDep = Annotated[Session, Depends(get_read_session)]
"""A session on the standby when it is fit to read, else on the primary (maps, tiles,
exports, runs)."""
SettingsDep = Annotated[Settings, Depends(get_app_settings)]


def get_map_conditional(
    request: Request, session: ReadSessionDep, settings: SettingsDep
) -> http_cache.Conditional:
    """The ETag of a map answer and whether the caller's copy is current (take it after
    ``Fresh``, so the version is read after the refresh and before the answer)."""
    return http_cache.conditional(
        session,
        request.url.path,
        request.query_params.multi_items(),
        request.headers.get("if-none-match"),
        extra=f"mu_threshold={settings.mu_threshold}",
    )


MapConditional = Annotated[http_cache.Conditional, Depends(get_map_conditional)]
"""ETag / 304 for map reads: ``if cache.current: return cache.not_modified()``."""
