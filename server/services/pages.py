"""Who is looking at a web page: the browser's session user, if any."""

from __future__ import annotations

from dataclasses import dataclass

from fastapi import Request


@dataclass(frozen=True)
class PageUser:
    username: str
    role: str

    @property
    def can_edit_routes(self) -> bool:
        """Operators (and admins) edit routes and segments; supervisors only look."""
        return self.role in ("operator", "admin")


def page_user(request: Request) -> PageUser | None:
    """The logged-in user of the session cookie, or None."""
    return None
