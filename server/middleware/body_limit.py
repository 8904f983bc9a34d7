"""A request-body limit enforced while reading, before authentication and parsing.

A declared ``Content-Length`` above the route's limit is answered 413 at once, without
reading a byte of the body or calling the app. A body without one (chunked) is counted
as it arrives; the read that passes the limit raises :class:`BodyTooLargeError` (an HTTP
exception, so FastAPI's body parsing lets it through as a 413 instead of a 400), and the
rest is never read. Limits are per path prefix (uploads may be larger), else a default.
"""

from __future__ import annotations

from collections.abc import Sequence

from starlette.exceptions import HTTPException
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from server.errors import problem_response


class BodyTooLargeError(HTTPException):
    """The body passed its limit while being read."""

    def __init__(self, limit: int) -> None:
        super().__init__(413, f"request body exceeds {limit} bytes (the limit of this endpoint)")


class BodyLimitMiddleware:
    """Bound every request body: ``limits`` are (path prefix, bytes), first match wins."""

    def __init__(
        self, app: ASGIApp, default_limit: int, limits: Sequence[tuple[str, int]] = ()
    ) -> None:
        self.app = app
        self.default_limit = default_limit
        self.limits = tuple(limits)

    def limit_for(self, path: str) -> int:
        return next((n for prefix, n in self.limits if path.startswith(prefix)), self.default_limit)

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        limit = self.limit_for(scope["path"])
        declared = _content_length(scope)
        if declared == -1:
            await _answer(scope, send, 400, "Content-Length is not a non-negative integer")
            return
        if declared is not None and declared > limit:
            detail = (
                f"request body of {declared} bytes exceeds {limit} bytes (this endpoint's limit)"
            )
            await _answer(scope, send, 413, detail)
            return
        received = 0

        async def counting_receive() -> Message:
            nonlocal received
            message = await receive()
            if message["type"] == "http.request":
                received += len(message.get("body", b""))
                if received > limit:
                    raise BodyTooLargeError(limit)
            return message

        started = False

        async def tracking_send(message: Message) -> None:
            nonlocal started
            started = started or message["type"] == "http.response.start"
            await send(message)

        try:
            await self.app(scope, counting_receive, tracking_send)
        except BodyTooLargeError as exc:  # read outside a route (nobody turned it into a 413)
            if started:
                raise
            await _answer(scope, send, 413, str(exc.detail))


def _content_length(scope: Scope) -> int | None:
    """The declared length; None when absent, -1 when not a number."""
    for name, value in scope.get("headers", ()):
        if name == b"content-length":
            text = value.decode("latin-1").strip()
            return int(text) if text.isdigit() else -1
    return None


async def _answer(scope: Scope, send: Send, status: int, detail: str) -> None:
    title, slug = {
        400: ("Bad request", "bad-request"),
        413: ("Payload too large", "payload-too-large"),
    }[status]
    response = problem_response(status, title, slug, detail)
    response.headers["Connection"] = "close"

    async def no_body() -> Message:
        return {"type": "http.disconnect"}

    await response(scope, no_body, send)
