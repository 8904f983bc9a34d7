"""User accounts (admin only)."""

from __future__ import annotations

from fastapi import APIRouter, status

from server.auth import Admin
from server.deps import SessionDep
from server.errors import problem_responses
from server.schemas.fields import Id
from server.schemas.users import UserCreate, UserOut, UserUpdate
from server.services import users as user_service

router = APIRouter(prefix="/api/v1/users", tags=["users"])


@router.get(
    "", response_model=list[UserOut], summary="List users", responses=problem_responses(401, 403)
)
def list_users(_: Admin, session: SessionDep) -> list[UserOut]:
    return [UserOut.model_validate(u) for u in user_service.list_users(session)]


@router.post(
    "",
    response_model=UserOut,
    status_code=status.HTTP_201_CREATED,
    summary="Create a user",
    responses=problem_responses(401, 403, 409, 422),
)
def create_user(data: UserCreate, _: Admin, session: SessionDep) -> UserOut:
    return UserOut.model_validate(user_service.create_user(session, data))


@router.patch(
    "/{user_id}",
    response_model=UserOut,
    summary="Change a user's role, activity or password",
    description="409 when the change would leave no active admin.",
    responses=problem_responses(401, 403, 404, 409, 422),
)
def update_user(user_id: Id, data: UserUpdate, _: Admin, session: SessionDep) -> UserOut:
    return UserOut.model_validate(user_service.update_user(session, user_id, data))
