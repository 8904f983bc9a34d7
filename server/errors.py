"""Domain errors, mapped to HTTP status codes in one place, answered as RFC 7807 problems.

A 4xx answer says exactly what was wrong (``errors`` names each field and, for a
record of a batch, its index); a 500 says only that something went wrong and logs
the details.
"""

from __future__ import annotations

import logging
from collections.abc import Iterable, Sequence
from typing import Any

import psycopg
from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from pydantic import BaseModel, Field, ValidationError
from sqlalchemy import exc as sa_exc
from starlette.exceptions import HTTPException as StarletteHTTPException
from starlette.routing import Match

log = logging.getLogger(__name__)

PROBLEM_MEDIA_TYPE = "application/problem+json"


class FieldProblem(BaseModel):
    """One thing wrong with the request."""

    field: str = Field(description="where: a dotted path with indexes, e.g. observations[3].lat")
    index: int | None = Field(
        default=None, description="index of the bad record within its list, when there is one"
    )
    message: str
    type: str = Field(description="machine-readable error type, e.g. less_than_equal")


class Problem(BaseModel):
    """RFC 7807 problem details."""

    type: str = Field(default="about:blank", description="a URI naming the problem type")
    title: str
    status: int
    detail: str | None = None
    errors: list[FieldProblem] = Field(default_factory=list)


class DomainError(Exception):
    """Base of the errors services raise; ``status`` is the HTTP status it maps to."""

    status = 400
    title = "Bad request"
    slug = "bad-request"

    def __init__(self, detail: str, errors: Sequence[FieldProblem] = ()) -> None:
        super().__init__(detail)
        self.detail = detail
        self.errors = list(errors)

    def headers(self) -> dict[str, str] | None:
        return None


class BadRequestError(DomainError):
    pass


class NotAuthenticatedError(DomainError):
    status, title, slug = 401, "Not authenticated", "not-authenticated"

    def headers(self) -> dict[str, str]:
        return {"WWW-Authenticate": "Bearer"}


class ForbiddenError(DomainError):
    status, title, slug = 403, "Forbidden", "forbidden"


class NotFoundError(DomainError):
    status, title, slug = 404, "Not found", "not-found"


class ConflictError(DomainError):
    status, title, slug = 409, "Conflict", "conflict"


class PayloadTooLargeError(DomainError):
    status, title, slug = 413, "Payload too large", "payload-too-large"


class UnsupportedMediaTypeError(DomainError):
    status, title, slug = 415, "Unsupported media type", "unsupported-media-type"

    def __init__(self, detail: str, accept_post: str | None = None) -> None:
        super().__init__(detail)
        self.accept_post = accept_post

    def headers(self) -> dict[str, str] | None:
        """``Accept-Post`` (RFC 9110): the media types the endpoint takes, when known."""
        return {"Accept-Post": self.accept_post} if self.accept_post else None


class InvalidInputError(DomainError):
    status, title, slug = 422, "Invalid input", "invalid-input"


class TooManyRequestsError(DomainError):
    """Throttled (log-in attempts, busy password hashing); says when to come back."""

    status, title, slug = 429, "Too many requests", "too-many-requests"

    def __init__(self, detail: str, retry_after_s: int) -> None:
        super().__init__(detail)
        self.retry_after_s = retry_after_s

    def headers(self) -> dict[str, str]:
        return {"Retry-After": str(self.retry_after_s)}


def field_path(loc: Iterable[int | str]) -> str:
    """``("observations", 3, "lat")`` → ``observations[3].lat``."""
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += f".{part}" if out else str(part)
    return out


REQUEST_PARTS = ("body", "query", "path", "header", "cookie")
"""Where FastAPI found a bad value: the first part of its ``loc``, left out of ``field``."""


def field_problems(errors: Iterable[Any], strip: tuple[str, ...] = ()) -> list[FieldProblem]:
    """Pydantic error dicts as field problems (``strip`` drops leading loc parts like body)."""
    out = []
    for err in errors:
        loc = tuple(err.get("loc", ()))
        if loc and loc[0] in strip:  # only the first part: a body field may be named "path"
            loc = loc[1:]
        ctx = err.get("ctx") or {}
        index = next((p for p in loc if isinstance(p, int)), None)
        if not loc and "field" in ctx:  # a check across records names the record in ctx
            index = ctx.get("index")
            loc = (
                (ctx["field"], index, ctx.get("attr", "")) if index is not None else (ctx["field"],)
            )
            loc = tuple(p for p in loc if p != "")
        out.append(
            FieldProblem(
                field=field_path(loc) or "(body)", index=index, message=err["msg"], type=err["type"]
            )
        )
    return out


def invalid_from_validation(exc: ValidationError) -> InvalidInputError:
    problems = field_problems(exc.errors(include_url=False, include_input=False))
    return InvalidInputError(f"{len(problems)} invalid field(s): {problems[0].field}", problems)


def problem_response(
    status: int, title: str, slug: str, detail: str | None, errors: Sequence[FieldProblem] = ()
) -> JSONResponse:
    body = Problem(
        type=f"/problems/{slug}", title=title, status=status, detail=detail, errors=list(errors)
    )
    return JSONResponse(
        body.model_dump(mode="json"), status_code=status, media_type=PROBLEM_MEDIA_TYPE
    )


async def _domain_error(request: Request, exc: Exception) -> JSONResponse:
    assert isinstance(exc, DomainError)
    resp = problem_response(exc.status, exc.title, exc.slug, exc.detail, exc.errors)
    resp.headers.update(exc.headers() or {})
    return resp


async def _request_validation(request: Request, exc: Exception) -> JSONResponse:
    assert isinstance(exc, RequestValidationError)
    problems = field_problems(exc.errors(), strip=REQUEST_PARTS)
    detail = f"{len(problems)} invalid field(s)" + (f": {problems[0].field}" if problems else "")
    return problem_response(422, InvalidInputError.title, InvalidInputError.slug, detail, problems)


_HTTP_SLUGS = {
    400: "bad-request",
    404: "not-found",
    405: "method-not-allowed",
    413: "payload-too-large",
}


HTTP_METHODS = ("DELETE", "GET", "HEAD", "OPTIONS", "PATCH", "POST", "PUT")


def allowed_methods(request: Request) -> list[str]:
    """Every method some route answers at this path (Starlette's own ``Allow`` names only
    the first route that matches the path, e.g. GET but not POST of /routes)."""
    routes = request.app.router.routes
    return [
        method
        for method in HTTP_METHODS
        if any(r.matches({**request.scope, "method": method})[0] is Match.FULL for r in routes)
    ]


async def _http_error(request: Request, exc: Exception) -> JSONResponse:
    assert isinstance(exc, StarletteHTTPException)
    code = exc.status_code
    slug = _HTTP_SLUGS.get(code, "http-error")
    title = "Method not allowed" if code == 405 else str(exc.detail)
    detail = str(exc.detail)
    headers = dict(exc.headers or {})
    if code == 405:
        allow = allowed_methods(request)
        headers["Allow"] = ", ".join(allow)
        detail = f"{request.method} is not allowed here; allowed: {', '.join(allow)}"
    resp = problem_response(code, title, slug, detail)
    resp.headers.update(headers)
    return resp


DATABASE_RETRY_AFTER_S = 5
"""What a 503 for an unreachable database asks the client to wait, seconds."""

DATABASE_UNAVAILABLE = (
    sa_exc.OperationalError,
    sa_exc.InterfaceError,
    sa_exc.TimeoutError,
    sa_exc.DisconnectionError,
    psycopg.OperationalError,
    psycopg.InterfaceError,
)
"""Errors of a database that cannot be reached or went away (not of the request)."""


async def _database_unavailable(request: Request, exc: Exception) -> JSONResponse:
    log.error("database unavailable on %s %s: %s", request.method, request.url.path, exc)
    resp = problem_response(
        503,
        "Service unavailable",
        "database-unavailable",
        f"The database is unavailable; retry in {DATABASE_RETRY_AFTER_S} s.",
    )
    resp.headers["Retry-After"] = str(DATABASE_RETRY_AFTER_S)
    return resp


async def _unexpected(request: Request, exc: Exception) -> JSONResponse:
    log.exception("unhandled error on %s %s", request.method, request.url.path, exc_info=exc)
    return problem_response(500, "Internal server error", "internal", "Something went wrong.")


async def _data_error(request: Request, exc: Exception) -> JSONResponse:
    """A NUL that reached the database driver (psycopg refuses it before sending) is the
    client's: 422. The request schemas refuse NUL by field (``domain.fields.Text``); this
    is the net under forms that bypass them. Any other data error is a bug: a 500."""
    orig = getattr(exc, "orig", None)
    if not (isinstance(orig, psycopg.DataError) and "NUL" in str(orig)):
        return await _unexpected(request, exc)
    log.warning("NUL in text on %s %s", request.method, request.url.path)
    return problem_response(
        422,
        InvalidInputError.title,
        InvalidInputError.slug,
        "text must not contain the NUL character (\\x00)",
        [FieldProblem(field="(text)", message="contains NUL", type="string_nul")],
    )


def install_error_handlers(app: FastAPI) -> None:
    """Answer every error as problem details (call once from the app factory)."""
    app.add_exception_handler(DomainError, _domain_error)
    app.add_exception_handler(RequestValidationError, _request_validation)
    app.add_exception_handler(StarletteHTTPException, _http_error)
    for error in DATABASE_UNAVAILABLE:
        app.add_exception_handler(error, _database_unavailable)
    app.add_exception_handler(sa_exc.DataError, _data_error)
    app.add_exception_handler(Exception, _unexpected)


PROBLEM_DESCRIPTIONS = {
    400: "Malformed request: a body that cannot be parsed (not JSON, not gzip although "
    "it says so) or a Content-Length that is not a number",
    401: "No credentials, or credentials that are not valid",
    403: "Authenticated, but this role may not do this",
    404: "No such resource",
    409: "Conflicts with what is stored",
    413: "Body larger than this endpoint accepts (compressed or decompressed)",
    415: "Unsupported content type or encoding",
    422: "Invalid input; `errors` names each field and record index",
    429: "Too many attempts; `Retry-After` says how many seconds to wait",
    503: "The database is unavailable; retry after `Retry-After` seconds",
}


def problem_responses(*statuses: int) -> dict[int | str, dict[str, Any]]:
    """OpenAPI ``responses`` entries for these statuses, each a ``Problem``."""
    return {s: {"model": Problem, "description": PROBLEM_DESCRIPTIONS[s]} for s in statuses}
