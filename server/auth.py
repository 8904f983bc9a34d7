"""Who is calling: truck tokens, user bearer tokens and session cookies, and role checks.

Use the ``Annotated`` aliases in route signatures::

    def list_trucks(principal: Readers, session: SessionDep) -> ...
    def upload(truck: CurrentTruck, ...) -> ...
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Annotated, Any

from fastapi import Depends
from fastapi.security import APIKeyCookie, HTTPAuthorizationCredentials, HTTPBearer
from sqlalchemy.orm import Session

from server.db import driver_connection
from server.deps import SessionDep, SettingsDep
from server.errors import ForbiddenError, NotAuthenticatedError
from server.models import Role, Truck, User
from server.security import (
    SESSION_COOKIE,
    TRUCK_TOKEN_PREFIX,
    TokenClaims,
    UserTokens,
    token_digest,
)
from server.settings import Settings

_bearer = HTTPBearer(
    auto_error=False,
    description="A truck token (`fmt_…`, from `frictionmap truck create`) or a user API "
    "token (`fmu_…`, from POST /api/v1/auth/token).",
)
_cookie = APIKeyCookie(
    name=SESSION_COOKIE,
    auto_error=False,
    description="Browser session, set by POST /api/v1/auth/login.",
)


BearerCredentials = Annotated[HTTPAuthorizationCredentials | None, Depends(_bearer)]
"""The ``Authorization: Bearer`` credentials as sent (not checked yet)."""
SessionCookie = Annotated[str | None, Depends(_cookie)]
"""The session cookie as sent (not checked yet)."""


@dataclass(frozen=True)
class Principal:
    """An authenticated caller: a user (admin, operator, supervisor) or a truck."""

    role: Role
    name: str
    user_id: int | None = None
    truck_id: int | None = None


_TRUCK_BY_TOKEN = (
    f"SELECT id, name FROM {Truck.__tablename__} WHERE token_sha256 = %s AND is_active"
)


def _truck_principal(session: Session, token: str) -> Principal | None:
    # on the session's psycopg connection: every upload runs this, and building and
    # running it through SQLAlchemy cost about 1 ms of CPU more than the query itself
    row = driver_connection(session).execute(_TRUCK_BY_TOKEN, (token_digest(token),)).fetchone()
    return Principal(Role.TRUCK, row[1], truck_id=row[0]) if row else None


def token_user(session: Session, claims: TokenClaims | None) -> User | None:
    """The active user a token names, if the token's version is the user's current one."""
    if claims is None:
        return None
    user = session.get(User, claims.user_id)
    if user is None or not user.is_active or user.token_version != claims.version:
        return None
    return user


def session_cookie_user(session: Session, settings: Settings, cookie: str | None) -> User | None:
    """The user of a browser session cookie (None: absent, forged, expired or ended)."""
    if not cookie:
        return None
    return token_user(session, UserTokens(settings.secret_key).read(cookie, "session"))


def _user_principal(session: Session, claims: TokenClaims | None) -> Principal | None:
    user = token_user(session, claims)
    if user is None:
        return None
    return Principal(Role(user.role), user.username, user_id=user.id)


def optional_principal(
    session: SessionDep,
    settings: SettingsDep,
    bearer: BearerCredentials,
    cookie: SessionCookie,
) -> Principal | None:
    """The caller, from the bearer token if given, else the session cookie; None if neither.

    Credentials that are given but not valid are a 401, not anonymous.
    """
    tokens = UserTokens(settings.secret_key)
    if bearer is not None:
        token = bearer.credentials
        if token.startswith(TRUCK_TOKEN_PREFIX):
            principal = _truck_principal(session, token)
        else:
            principal = _user_principal(session, tokens.read(token, "api"))
        if principal is None:
            raise NotAuthenticatedError(
                "the bearer token is not valid (unknown, revoked or expired)"
            )
        return principal
    if cookie is not None:
        principal = _user_principal(session, tokens.read(cookie, "session"))
        if principal is None:
            raise NotAuthenticatedError("the session has expired or ended; log in again")
        return principal
    return None


def lenient_principal(
    session: SessionDep,
    settings: SettingsDep,
    bearer: BearerCredentials,
    cookie: SessionCookie,
) -> Principal | None:
    """The caller, or None when anonymous or the credentials are not valid (never a 401)."""
    try:
        return optional_principal(session, settings, bearer, cookie)
    except NotAuthenticatedError:
        return None


MaybePrincipal = Annotated[Principal | None, Depends(lenient_principal)]
"""The caller if signed in, else None (for answers that only say more to signed-in users)."""

ANONYMOUS_ALLOWED: dict[str, Any] = {"security": [{}]}
"""``openapi_extra`` of routes taking ``MaybePrincipal``: credentials optional."""


def current_principal(
    principal: Annotated[Principal | None, Depends(optional_principal)],
) -> Principal:
    """The caller; 401 for an anonymous request."""
    if principal is None:
        raise NotAuthenticatedError("log in, or send an Authorization: Bearer token")
    return principal


CurrentPrincipal = Annotated[Principal, Depends(current_principal)]


def require_role(*roles: Role) -> Callable[[Principal], Principal]:
    """A dependency that lets through only principals holding one of ``roles`` (else 403)."""
    allowed = frozenset(roles)

    def check(principal: CurrentPrincipal) -> Principal:
        if principal.role not in allowed:
            names = ", ".join(sorted(r.value for r in allowed))
            raise ForbiddenError(f"role {principal.role.value} may not do this (needs: {names})")
        return principal

    return check


READ_ROLES = (Role.ADMIN, Role.OPERATOR, Role.SUPERVISOR)
"""Roles that read fleet data (trucks, runs, tracks, maps)."""
EDIT_ROLES = (Role.ADMIN, Role.OPERATOR)
"""Roles that edit routes and treatment segments."""

Reader = Annotated[Principal, Depends(require_role(*READ_ROLES))]
Editor = Annotated[Principal, Depends(require_role(*EDIT_ROLES))]
Admin = Annotated[Principal, Depends(require_role(Role.ADMIN))]


_truck_role = require_role(Role.TRUCK)


def _truck_only(principal: Annotated[Principal, Depends(_truck_role)]) -> int:
    assert principal.truck_id is not None
    return principal.truck_id


CurrentTruckId = Annotated[int, Depends(_truck_only)]
"""The calling truck's id (only truck tokens pass)."""


def authenticate_truck(
    session: Session,
    settings: Settings,
    bearer: HTTPAuthorizationCredentials | None,
    cookie: str | None,
) -> int:
    """What ``CurrentTruckId`` resolves to (same 401 and 403), as one plain call: for a
    route that does all its blocking work in one worker-thread call instead of FastAPI's
    chain of sync dependencies, a thread-pool hop each (the upload, docs/server.md)."""
    principal = current_principal(optional_principal(session, settings, bearer, cookie))
    return _truck_only(_truck_role(principal))
