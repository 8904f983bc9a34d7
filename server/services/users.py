"""User accounts: create, authenticate, change; the last active admin cannot be removed.

Changing a user's password, role or activity, and logging out, bump the user's token
version, which ends every session cookie and API token issued before (server/security.py).
"""

from __future__ import annotations

from sqlalchemy import select, update
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session

from server.errors import ConflictError, InvalidInputError, NotFoundError
from server.models import USER_ROLES, Role, User
from server.schemas.users import UserCreate, UserUpdate
from server.security import hash_password, verify_password

_DUMMY_HASH = hash_password("not-a-real-password")


def create_user(session: Session, data: UserCreate) -> User:
    if data.role not in USER_ROLES:
        raise InvalidInputError(f"role {data.role.value!r} is for truck tokens, not users")
    user = User(
        username=data.username, password_hash=hash_password(data.password), role=data.role.value
    )
    session.add(user)
    try:
        session.commit()
    except IntegrityError:
        session.rollback()
        raise ConflictError(f"username {data.username!r} is taken") from None
    return user


def list_users(session: Session) -> list[User]:
    return list(session.scalars(select(User).order_by(User.username)))


def get_user(session: Session, user_id: int) -> User:
    user = session.get(User, user_id)
    if user is None:
        raise NotFoundError(f"no user {user_id}")
    return user


def _lock_active_admins(session: Session) -> list[int]:
    """Ids of the active admins, their rows locked until commit (in id order: no deadlock).

    Two admins demoted at once by two requests: the second waits here for the first to
    commit, then sees one admin fewer, so the last-admin guard holds under concurrency.
    """
    return list(
        session.scalars(
            select(User.id)
            .where(User.role == Role.ADMIN.value, User.is_active)
            .order_by(User.id)
            .with_for_update()
        )
    )


def update_user(session: Session, user_id: int, data: UserUpdate) -> User:
    if data.role is not None and data.role not in USER_ROLES:
        raise InvalidInputError(f"role {data.role.value!r} is for truck tokens, not users")
    admins = _lock_active_admins(session) if (data.role, data.is_active) != (None, None) else []
    user = session.get(User, user_id, with_for_update=True, populate_existing=True)
    if user is None:
        raise NotFoundError(f"no user {user_id}")
    stays_admin = (data.role or Role(user.role)) == Role.ADMIN and (
        user.is_active if data.is_active is None else data.is_active
    )
    if user.id in admins and not stays_admin and not set(admins) - {user.id}:
        session.rollback()
        raise ConflictError("this is the last active admin; make another admin first")
    changed = data.password is not None
    if data.role is not None and data.role.value != user.role:
        user.role, changed = data.role.value, True
    if data.is_active is not None and data.is_active != user.is_active:
        user.is_active, changed = data.is_active, True
    if data.password is not None:
        user.password_hash = hash_password(data.password)
    if changed:
        user.token_version += 1  # what the old sessions and tokens were allowed is gone
    session.commit()
    return user


def end_sessions(session: Session, user_id: int) -> None:
    """Log ``user_id`` out everywhere: every session cookie and API token stops working."""
    session.execute(
        update(User).where(User.id == user_id).values(token_version=User.token_version + 1)
    )
    session.commit()


def authenticate(session: Session, username: str, password: str) -> User | None:
    """The active user with these credentials, else None (same cost either way)."""
    user = session.scalar(select(User).where(User.username == username))
    if user is None:
        verify_password(password, _DUMMY_HASH)
        return None
    if not verify_password(password, user.password_hash) or not user.is_active:
        return None
    return user
