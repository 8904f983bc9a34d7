"""User accounts: create, authenticate, change; the last active admin cannot be removed."""

from __future__ import annotations

from sqlalchemy import func, select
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


def _other_active_admins(session: Session, user_id: int) -> int:
    return (
        session.scalar(
            select(func.count())
            .select_from(User)
            .where(User.role == Role.ADMIN.value, User.is_active, User.id != user_id)
        )
        or 0
    )


def update_user(session: Session, user_id: int, data: UserUpdate) -> User:
    user = get_user(session, user_id)
    if data.role is not None and data.role not in USER_ROLES:
        raise InvalidInputError(f"role {data.role.value!r} is for truck tokens, not users")
    stays_admin = (data.role or Role(user.role)) == Role.ADMIN and (
        user.is_active if data.is_active is None else data.is_active
    )
    if (
        user.role == Role.ADMIN.value
        and not stays_admin
        and not _other_active_admins(session, user.id)
    ):
        raise ConflictError("this is the last active admin; make another admin first")
    if data.role is not None:
        user.role = data.role.value
    if data.is_active is not None:
        user.is_active = data.is_active
    if data.password is not None:
        user.password_hash = hash_password(data.password)
    session.commit()
    return user


def authenticate(session: Session, username: str, password: str) -> User | None:
    """The active user with these credentials, else None (same cost either way)."""
    user = session.scalar(select(User).where(User.username == username))
    if user is None:
        verify_password(password, _DUMMY_HASH)
        return None
    if not verify_password(password, user.password_hash) or not user.is_active:
        return None
    return user
