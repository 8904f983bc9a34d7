"""Log-in for browsers (session cookie), bearer tokens for API clients, and who am I."""

from __future__ import annotations

import json
from typing import Annotated
from urllib.parse import parse_qs

from fastapi import APIRouter, Depends, Request, Response, status
from fastapi.security import OAuth2PasswordRequestForm
from pydantic import ValidationError

from server.auth import CurrentPrincipal
from server.deps import SessionDep, SettingsDep
from server.errors import (
    NotAuthenticatedError,
    UnsupportedMediaTypeError,
    invalid_from_validation,
    problem_responses,
)
from server.schemas.users import LoginRequest, Me, TokenOut, UserOut
from server.security import API_TOKEN_MAX_AGE_S, SESSION_COOKIE, SESSION_MAX_AGE_S, UserTokens
from server.services import users as user_service

router = APIRouter(prefix="/api/v1/auth", tags=["auth"])

_WRONG = "wrong username or password"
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


@router.post(
    "/login",
    response_model=UserOut,
    summary="Log in (browser): sets the session cookie",
    description=f"JSON or form body. Sets `{SESSION_COOKIE}` (HttpOnly, SameSite=Lax, Secure "
    f"when `cookie_secure`), valid for {SESSION_MAX_AGE_S // 3600} h.",
    responses=problem_responses(401, 415, 422),
    openapi_extra={"requestBody": _LOGIN_BODY},
)
def login(
    credentials: Annotated[LoginRequest, Depends(login_request)],
    response: Response,
    session: SessionDep,
    settings: SettingsDep,
) -> UserOut:
    user = user_service.authenticate(session, credentials.username, credentials.password)
    if user is None:
        raise NotAuthenticatedError(_WRONG)
    response.set_cookie(
        SESSION_COOKIE,
        UserTokens(settings.secret_key).issue(user.id, "session"),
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
    summary="Log out (browser): clears the session cookie",
)
def logout(response: Response, settings: SettingsDep) -> Response:
    response.status_code = status.HTTP_204_NO_CONTENT
    response.delete_cookie(
        SESSION_COOKIE, path="/", httponly=True, samesite="lax", secure=settings.cookie_secure
    )
    return response


@router.post(
    "/token",
    response_model=TokenOut,
    summary="A bearer token for API clients (OAuth2 password form)",
    description=f"The token (`fmu_…`) is valid for {API_TOKEN_MAX_AGE_S // 86400} days; "
    "send it as `Authorization: Bearer <token>`.",
    responses=problem_responses(401, 422),
)
def issue_token(
    form: Annotated[OAuth2PasswordRequestForm, Depends()],
    session: SessionDep,
    settings: SettingsDep,
) -> TokenOut:
    user = user_service.authenticate(session, form.username, form.password)
    if user is None:
        raise NotAuthenticatedError(_WRONG)
    token = UserTokens(settings.secret_key).issue(user.id, "api")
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
