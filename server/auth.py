"""Who is calling: truck tokens, user bearer tokens and session cookies, and role checks.

Use the ``Annotated`` aliases in route signatures::

    def list_trucks(principal: Readers, session: SessionDep) -> ...
    def upload(truck: CurrentTruck, ...) -> ...
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Annotated

from fastapi import Depends
from fastapi.security import APIKeyCookie, HTTPAuthorizationCredentials, HTTPBearer
from sqlalchemy import select

from server.deps import SessionDep, SettingsDep
from server.errors import ForbiddenError, NotAuthenticatedError
from server.models import Role, Truck, User
from server.security import SESSION_COOKIE, TRUCK_TOKEN_PREFIX, UserTokens, token_digest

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


@dataclass(frozen=True)
class Principal:
    """An authenticated caller: a user (admin, operator, supervisor) or a truck."""

    role: Role
    name: str
    user_id: int | None = None
    truck_id: int | None = None


def _truck_principal(session: SessionDep, token: str) -> Principal | None:
    row = session.execute(
        select(Truck.id, Truck.name).where(
            Truck.token_sha256 == token_digest(token), Truck.is_active
        )
    ).first()
    return Principal(Role.TRUCK, row.name, truck_id=row.id) if row else None


def _user_principal(session: SessionDep, user_id: int | None) -> Principal | None:
    if user_id is None:
        return None
    user = session.get(User, user_id)
    if user is None or not user.is_active:
        return None
    return Principal(Role(user.role), user.username, user_id=user.id)


def current_principal(
    session: SessionDep,
    settings: SettingsDep,
    bearer: Annotated[HTTPAuthorizationCredentials | None, Depends(_bearer)],
    cookie: Annotated[str | None, Depends(_cookie)],
) -> Principal:
    """The caller, from the bearer token if given, else the session cookie; else 401."""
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
            raise NotAuthenticatedError("the session has expired; log in again")
        return principal
    raise NotAuthenticatedError("log in, or send an Authorization: Bearer token")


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


def _truck_only(principal: Annotated[Principal, Depends(require_role(Role.TRUCK))]) -> int:
    assert principal.truck_id is not None
    return principal.truck_id


CurrentTruckId = Annotated[int, Depends(_truck_only)]
"""The calling truck's id (only truck tokens pass)."""
