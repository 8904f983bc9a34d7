"""SQLAlchemy models (tables). API schemas live in ``server.schemas``, apart from these."""

from server.models.base import Base

__all__ = ["Base"]
