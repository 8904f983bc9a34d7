"""Browser security: cross-origin refusal of state changes (CSRF) and security headers.

CSRF rule (after Go's ``http.CrossOriginProtection``): a POST, PUT, PATCH or DELETE
without an ``Authorization: Bearer`` header (so one a browser's cookie would
authenticate, and every log-in) is refused with 403 when the browser says it comes from elsewhere:
``Sec-Fetch-Site`` other than ``same-origin``/``none``, or an ``Origin`` (else
``Referer``) whose host and port differ from the ``Host`` the request was sent to.
A page on another port of the same host is another origin. A request with none of these
headers is not from a browser (every current browser sends ``Origin`` on these
methods), so no cookie was sent on the user's behalf and it passes. Bearer-token
requests (trucks, API clients) are exempt: a browser never attaches those by itself.

Headers: every answer gets ``nosniff``, framing denied (``X-Frame-Options`` and CSP
``frame-ancestors``) and ``Referrer-Policy: same-origin``; every answer a
Content-Security-Policy without inline script. The folium pages under ``/pages/`` are
self-contained exports whose Leaflet set-up folium writes inline, so they get a CSP that
allows inline script but still only our own origin for everything else.
"""

from __future__ import annotations

import re
from urllib.parse import urlsplit

from starlette.datastructures import Headers, MutableHeaders
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from server.errors import ForbiddenError, problem_response

UNSAFE_METHODS = frozenset({"POST", "PUT", "PATCH", "DELETE"})
DEFAULT_PORTS = {"http": 80, "https": 443, "ws": 80, "wss": 443}
FOLIUM_PAGES_PREFIX = "/pages/"


def _host_key(scheme: str, netloc: str) -> tuple[str, int | None] | None:
    """(host, port) with a scheme's default port left out, or None if unreadable.

    The scheme itself is not compared: behind a TLS proxy the page is ``https://`` while
    the request reaches us as plain HTTP with the same ``Host``.
    """
    try:
        parts = urlsplit(f"{scheme}://{netloc}")
        port = parts.port
    except ValueError:
        return None
    if not parts.hostname:
        return None
    return parts.hostname.lower(), None if port == DEFAULT_PORTS.get(scheme) else port


def _is_bearer(authorization: str) -> bool:
    """A bearer token authenticates the request (another scheme would leave the cookie)."""
    scheme, _, token = authorization.partition(" ")
    return scheme.lower() == "bearer" and bool(token.strip())


def cross_origin_problem(method: str, headers: Headers, scheme: str) -> str | None:
    """Why this request must be refused as cross-origin, or None when it may pass."""
    if method not in UNSAFE_METHODS or _is_bearer(headers.get("authorization", "")):
        return None
    fetch_site = headers.get("sec-fetch-site")
    if fetch_site is not None and fetch_site not in ("same-origin", "none"):
        return f"cross-origin request refused (Sec-Fetch-Site: {fetch_site})"
    origin = headers.get("origin")
    source = "Origin"
    if origin is None:
        origin, source = headers.get("referer"), "Referer"
    if origin is None:
        return None  # not sent by a browser: no cookie rides along on a user's behalf
    own = _host_key(scheme, headers.get("host", ""))
    theirs = None
    if origin != "null":
        try:
            parts = urlsplit(origin)
        except ValueError:
            parts = None
        if parts is not None and parts.scheme:
            theirs = _host_key(parts.scheme, parts.netloc)
    if own is None or theirs is None or theirs != own:
        return (
            f"cross-origin request refused: {source} {origin!r} is not this server's origin "
            "(state changes from a browser must come from this server's own pages)"
        )
    return None


def content_security_policy(path: str, tile_url: str) -> str:
    """The CSP of an answer: our own origin only; inline script only on folium pages."""
    tile_origin = ""
    if tile_url:
        parts = urlsplit(tile_url)
        if parts.scheme and parts.netloc:  # {s}.tile.example.org → *.tile.example.org
            tile_origin = f" {parts.scheme}://{re.sub(r'[{][^}]*[}]', '*', parts.netloc)}"
    script = "'self' 'unsafe-inline'" if path.startswith(FOLIUM_PAGES_PREFIX) else "'self'"
    return "; ".join(
        (
            "default-src 'self'",
            f"script-src {script}",
            # Leaflet and our markers position and colour elements with style attributes
            "style-src 'self' 'unsafe-inline'",
            f"img-src 'self' data: blob:{tile_origin}",
            "font-src 'self' data:",
            "connect-src 'self'",
            "object-src 'none'",
            "base-uri 'self'",
            "form-action 'self'",
            "frame-ancestors 'none'",
        )
    )


class BrowserSecurityMiddleware:
    """Refuses cross-origin state changes (403) and adds the security headers to answers."""

    def __init__(self, app: ASGIApp, *, tile_url: str = "") -> None:
        self.app = app
        self.tile_url = tile_url

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        path: str = scope.get("path", "")
        csp = content_security_policy(path, self.tile_url)

        async def send_with_headers(message: Message) -> None:
            if message["type"] == "http.response.start":
                headers = MutableHeaders(scope=message)
                headers.setdefault("X-Content-Type-Options", "nosniff")
                headers.setdefault("X-Frame-Options", "DENY")
                headers.setdefault("Referrer-Policy", "same-origin")
                headers.setdefault("Content-Security-Policy", csp)
            await send(message)

        problem = cross_origin_problem(
            scope["method"], Headers(scope=scope), scope.get("scheme", "http")
        )
        if problem is not None:
            response = problem_response(
                ForbiddenError.status, ForbiddenError.title, "cross-origin", problem
            )
            await response(scope, receive, send_with_headers)
            return
        await self.app(scope, receive, send_with_headers)
