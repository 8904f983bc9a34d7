"""SQLAlchemy models (tables). API schemas live in ``server.schemas``, apart from these."""

from server.models import (  # noqa: F401  (tables for the metadata)
    alerts,
    material,
    observation_cells,
    road_pieces,
    route_packages,
    route_publications,
    slippery_spots,
    wheel_corrections,
)
from server.models.base import Base
from server.models.events import ApplicatorEvent, ApplicatorEventKind
from server.models.observations import Observation
from server.models.routes import Route, SegmentSource, TreatmentSegment
from server.models.runs import ReceivedBatch, Run
from server.models.trucks import Truck
from server.models.users import USER_ROLES, Role, User

__all__ = [
    "USER_ROLES",
    "ApplicatorEvent",
    "ApplicatorEventKind",
    "Base",
    "Observation",
    "ReceivedBatch",
    "Role",
    "Route",
    "Run",
    "SegmentSource",
    "TreatmentSegment",
    "Truck",
    "User",
]
