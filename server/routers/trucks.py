"""The fleet: trucks with their last known state; creating trucks and their tokens."""

from __future__ import annotations

from fastapi import APIRouter, status

from server.auth import Admin, Reader
from server.deps import SessionDep
from server.errors import problem_responses
from server.schemas.fields import Id
from server.schemas.trucks import TruckCreate, TruckCreated, TruckOut, TruckUpdate
from server.services import trucks as truck_service

router = APIRouter(prefix="/api/v1/trucks", tags=["trucks"])


@router.get(
    "",
    response_model=list[TruckOut],
    summary="List trucks with last position, applicator state and age of last report",
    responses=problem_responses(401, 403),
)
def list_trucks(_: Reader, session: SessionDep) -> list[TruckOut]:
    return truck_service.list_trucks(session)


@router.post(
    "",
    response_model=TruckCreated,
    status_code=status.HTTP_201_CREATED,
    summary="Create a truck; answers its upload token this once",
    responses=problem_responses(401, 403, 409, 422),
)
def create_truck(data: TruckCreate, _: Admin, session: SessionDep) -> TruckCreated:
    return truck_service.create_truck(session, data)


@router.get(
    "/{truck_id}",
    response_model=TruckOut,
    summary="One truck with its last known state",
    responses=problem_responses(401, 403, 404, 422),
)
def get_truck(truck_id: Id, _: Reader, session: SessionDep) -> TruckOut:
    return truck_service.get_truck(session, truck_id)


@router.patch(
    "/{truck_id}",
    response_model=TruckOut,
    summary="Change a truck's name, applicator (kind, distance, delay, drop), route, activity",
    responses=problem_responses(401, 403, 404, 409, 422),
)
def update_truck(truck_id: Id, data: TruckUpdate, _: Admin, session: SessionDep) -> TruckOut:
    return truck_service.update_truck(session, truck_id, data)


@router.post(
    "/{truck_id}/token",
    response_model=TruckCreated,
    summary="Replace the truck's upload token (the old one stops working); shown once",
    responses=problem_responses(401, 403, 404, 422),
)
def rotate_token(truck_id: Id, _: Admin, session: SessionDep) -> TruckCreated:
    return truck_service.rotate_token(session, truck_id)
