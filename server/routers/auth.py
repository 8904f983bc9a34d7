"""Log-in for browsers (session cookie), bearer tokens for API clients, and who am I."""

from __future__ import annotations

import json
from typing import Annotated
from urllib.parse import parse_qs

from fastapi import APIRouter, Depends, Request, Response, status
from fastapi.security import OAuth2PasswordRequestForm
from pydantic import ValidationError
from sqlalchemy.orm import Session

from server.auth import ANONYMOUS_ALLOWED, CurrentPrincipal, MaybePrincipal
from server.deps import SessionDep, SettingsDep
from server.errors import (
    UnsupportedMediaTypeError,
    invalid_from_validation,
    problem_responses,
)
from server.models import User
from server.schemas.users import LoginRequest, Me, TokenOut, UserOut
from server.security import API_TOKEN_MAX_AGE_S, SESSION_COOKIE, SESSION_MAX_AGE_S, UserTokens
from server.services import users as user_service
from server.services.login_guard import LoginGuard

router = APIRouter(prefix="/api/v1/auth", tags=["auth"])

_LOGIN_BODY = {
    "required": True,
    "content": {
        "application/json": {"schema": {"$ref": "#/components/schemas/LoginRequest"}},
        "application/x-www-form-urlencoded": {
            "schema": {"$ref": "#/components/schemas/LoginRequest"}
        },
    },
}


async def login_request(request: Request) -> LoginRequest:
    """Credentials from a JSON body or an HTML form."""
    content_type = request.headers.get("content-type", "").split(";")[0].strip().lower()
    raw = await request.body()
    try:
        if content_type == "application/json":
            return LoginRequest.model_validate_json(raw)
        if content_type == "application/x-www-form-urlencoded":
            form = {k: v[0] for k, v in parse_qs(raw.decode("utf-8", "replace")).items()}
            return LoginRequest.model_validate(form)
    except ValidationError as exc:
        raise invalid_from_validation(exc) from None
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:  # pragma: no cover - defensive
        raise UnsupportedMediaTypeError(f"unreadable body: {exc}") from None
    raise UnsupportedMediaTypeError(
        f"Content-Type {content_type!r}: send application/json or a form"
    )


async def _authenticate(request: Request, session: Session, username: str, password: str) -> User:
    guard: LoginGuard = request.app.state.login_guard
    address = request.client.host if request.client else "unknown"
    return await guard.authenticate(session, username, password, address)


@router.post(
    "/login",
    response_model=UserOut,
    summary="Log in (browser): sets the session cookie",
    description=f"JSON or form body. Sets `{SESSION_COOKIE}` (HttpOnly, SameSite=Lax, Secure "
    f"when `cookie_secure`), valid for {SESSION_MAX_AGE_S // 3600} h or until log-out. "
    "Throttled: a limited number of attempts per user name and per client address in a "
    "sliding window; over it, or while the server already checks too many passwords at "
    "once, 429 with `Retry-After`. A browser request from another origin is refused (403).",
    responses=problem_responses(401, 403, 415, 422, 429),
    openapi_extra={"requestBody": _LOGIN_BODY},
)
async def login(
    credentials: Annotated[LoginRequest, Depends(login_request)],
    request: Request,
    response: Response,
    session: SessionDep,
    settings: SettingsDep,
) -> UserOut:
    user = await _authenticate(request, session, credentials.username, credentials.password)
    response.set_cookie(
        SESSION_COOKIE,
        UserTokens(settings.secret_key).issue(user.id, "session", version=user.token_version),
        max_age=SESSION_MAX_AGE_S,
        httponly=True,
        samesite="lax",
        secure=settings.cookie_secure,
        path="/",
    )
    return UserOut.model_validate(user)


@router.post(
    "/logout",
    status_code=status.HTTP_204_NO_CONTENT,
    summary="Log out: ends every session and API token of the user, clears the cookie",
    description="Works with the session cookie or a user bearer token; without valid "
    "credentials it only clears the cookie.",
    responses=problem_responses(403),
    openapi_extra=ANONYMOUS_ALLOWED,
)
def logout(
    principal: MaybePrincipal, session: SessionDep, response: Response, settings: SettingsDep
) -> Response:
    if principal is not None and principal.user_id is not None:
        user_service.end_sessions(session, principal.user_id)
    response.status_code = status.HTTP_204_NO_CONTENT
    response.delete_cookie(
        SESSION_COOKIE, path="/", httponly=True, samesite="lax", secure=settings.cookie_secure
    )
    return response


@router.post(
    "/token",
    response_model=TokenOut,
    summary="A bearer token for API clients (OAuth2 password form)",
    description=f"The token (`fmu_…`) is valid for {API_TOKEN_MAX_AGE_S // 86400} days, until "
    "the user logs out or their password, role or activity changes; send it as "
    "`Authorization: Bearer <token>`. Throttled like log-in (429 with `Retry-After`).",
    responses=problem_responses(401, 403, 422, 429),
)
async def issue_token(
    form: Annotated[OAuth2PasswordRequestForm, Depends()],
    request: Request,
    session: SessionDep,
    settings: SettingsDep,
) -> TokenOut:
    try:  # the same rules as the log-in body (no NUL, bounded lengths), by field
        creds = LoginRequest.model_validate({"username": form.username, "password": form.password})
    except ValidationError as exc:
        raise invalid_from_validation(exc) from None
    user = await _authenticate(request, session, creds.username, creds.password)
    token = UserTokens(settings.secret_key).issue(user.id, "api", version=user.token_version)
    return TokenOut(access_token=token, expires_in=API_TOKEN_MAX_AGE_S)


@router.get(
    "/me",
    response_model=Me,
    summary="Who is calling (a user or a truck)",
    responses=problem_responses(401),
)
def me(principal: CurrentPrincipal) -> Me:
    return Me(
        role=principal.role,
        name=principal.name,
        user_id=principal.user_id,
        truck_id=principal.truck_id,
    )
