"""Who is looking at a web page: the user of the browser's session cookie, if any."""

from __future__ import annotations

from dataclasses import dataclass

from fastapi import Request
from sqlalchemy.orm import Session, sessionmaker

from server.auth import EDIT_ROLES, session_cookie_user
from server.security import SESSION_COOKIE
from server.settings import Settings


@dataclass(frozen=True)
class PageUser:
    username: str
    role: str

    @property
    def can_edit_routes(self) -> bool:
        """Operators (and admins) edit routes and segments; supervisors only look."""
        return self.role in {r.value for r in EDIT_ROLES}


def page_user(request: Request) -> PageUser | None:
    """The active user of the session cookie, or None (no cookie, expired, ended)."""
    cookie = request.cookies.get(SESSION_COOKIE)
    if not cookie:
        return None
    settings: Settings = request.app.state.settings
    factory: sessionmaker[Session] = request.app.state.session_factory
    with factory() as session:
        user = session_cookie_user(session, settings, cookie)
        return None if user is None else PageUser(user.username, user.role)
