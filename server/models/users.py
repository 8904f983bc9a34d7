"""People who log in: administrators, operators and supervisors."""

from __future__ import annotations

from datetime import datetime
from enum import StrEnum

from sqlalchemy import Boolean, Identity, Integer, String, true
from sqlalchemy.orm import Mapped, mapped_column

from server.models._columns import one_of, utc_now_column
from server.models.base import Base


class Role(StrEnum):
    """What a principal may do (the matrix is in docs/server.md)."""

    ADMIN = "admin"
    """Manages users, trucks and truck tokens; reads everything."""
    OPERATOR = "operator"
    """Edits routes and treatment segments; reads everything."""
    SUPERVISOR = "supervisor"
    """Reads everything."""
    TRUCK = "truck"
    """Uploads its own data and reads its own route package (token only, never a user)."""


USER_ROLES = (Role.ADMIN, Role.OPERATOR, Role.SUPERVISOR)
"""Roles a user account can hold (``truck`` belongs to truck tokens only)."""


class User(Base):
    __tablename__ = "users"
    __table_args__ = (one_of("role", USER_ROLES, "role"),)

    id: Mapped[int] = mapped_column(Integer, Identity(), primary_key=True)
    username: Mapped[str] = mapped_column(String(64), unique=True)
    password_hash: Mapped[str] = mapped_column(String(255))
    role: Mapped[str] = mapped_column(String(16))
    is_active: Mapped[bool] = mapped_column(Boolean, server_default=true())
    token_version: Mapped[int] = mapped_column(Integer, server_default="0")
    """Signed into every session cookie and API token; bumping it ends them all."""
    created_at: Mapped[datetime] = utc_now_column()
