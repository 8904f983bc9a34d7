"""Who may read the feed, how often, and the caching headers of its answers.

With ``FRICTIONMAP_PUBLIC_FEED=on`` anyone may read it; otherwise only signed-in users with
a reading role (a session cookie or a user API token; 401 without, 403 for a truck).
Either way each client address gets at most ``RATE_LIMIT`` requests per ``RATE_WINDOW_S``
(one :class:`~server.services.rate_limit.RateLimiter`, 429 with Retry-After beyond).
"""

from __future__ import annotations

import hashlib
from collections.abc import Callable
from dataclasses import dataclass, field
from datetime import UTC, datetime
from typing import Annotated

from fastapi import Depends, Request

from server.auth import READ_ROLES, Principal, current_principal, optional_principal
from server.deps import SettingsDep
from server.errors import ForbiddenError, TooManyRequestsError
from server.services.rate_limit import RateLimiter
from server.settings import Settings

RATE_LIMIT = 600
RATE_WINDOW_S = 60.0
"""600 requests a minute per address: a public map panning at 1920 px loads a few dozen
features pages and tiles per view; a scraper looping gets 429s."""


def _utc_now() -> datetime:
    return datetime.now(UTC)


@dataclass
class FeedState:
    """Per-app state of the feed: its rate limiter and its clock (tests set both)."""

    limiter: RateLimiter = field(default_factory=lambda: RateLimiter(RATE_LIMIT, RATE_WINDOW_S))
    clock: Callable[[], datetime] = _utc_now


def feed_state(request: Request) -> FeedState:
    state: FeedState = request.app.state.ogc
    return state


def client_key(request: Request) -> str:
    return request.client.host if request.client else "unknown"


def feed_access(
    request: Request,
    settings: SettingsDep,
    principal: Annotated[Principal | None, Depends(optional_principal)],
) -> None:
    """Rate limit per address, then (feed not public) a signed-in reader: 429, 401, 403."""
    wait_s = feed_state(request).limiter.hit(client_key(request))
    if wait_s is not None:
        raise TooManyRequestsError(
            f"more than {RATE_LIMIT} requests in {RATE_WINDOW_S:.0f} s from this address; "
            f"retry after {wait_s} s",
            wait_s,
        )
    if settings.public_feed:
        return
    principal = current_principal(principal)
    if principal.role not in READ_ROLES:
        raise ForbiddenError(f"role {principal.role.value} may not read the feed")


Access = Annotated[None, Depends(feed_access)]


def etag_for(version: str, request: Request, html: bool) -> str:
    """A weak ETag (pages carry their generation time) of the data version, the resource
    and its query, and the format."""
    query = "&".join(sorted(f"{k}={v}" for k, v in request.query_params.multi_items()))
    key = f"{version}|{request.url.path}|{query}|{'html' if html else 'json'}"
    return 'W/"' + hashlib.sha256(key.encode()).hexdigest()[:32] + '"'


def not_modified(request: Request, etag: str) -> bool:
    header = request.headers.get("if-none-match")
    if not header:
        return False
    tags = [t.strip().removeprefix("W/") for t in header.split(",")]
    return "*" in tags or etag.removeprefix("W/") in tags


def cache_headers(settings: Settings, etag: str) -> dict[str, str]:
    if settings.public_feed:
        return {
            "ETag": etag,
            "Cache-Control": "public, max-age=60",
            "Vary": "Accept",
            "Access-Control-Allow-Origin": "*",  # other sites' web maps may read it
            "Access-Control-Expose-Headers": "ETag",
        }
    return {
        "ETag": etag,
        "Cache-Control": "private, no-cache",
        "Vary": "Accept, Authorization, Cookie",
    }
