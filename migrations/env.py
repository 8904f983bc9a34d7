"""Alembic environment wired to the server's models and settings.

GeoAlchemy2's helpers keep autogenerate from dropping PostGIS's own tables,
from creating spatial indexes twice, and add the geoalchemy2 import.
"""

from __future__ import annotations

import re

from alembic import context
from geoalchemy2 import alembic_helpers
from sqlalchemy import create_engine, pool

import server.models  # noqa: F401  (registers every table on Base.metadata)
from server.models.base import Base
from server.models.observations import PARTITION_PREFIX
from server.settings import get_settings

config = context.config
target_metadata = Base.metadata


def _url() -> str:
    return config.get_main_option("sqlalchemy.url") or get_settings().resolved_database_url()


_PARTITION = re.compile(rf"^{PARTITION_PREFIX}\d{{4}}_\d{{2}}$")


def include_object(
    obj: object, name: str | None, type_: str, reflected: bool, compare_to: object
) -> bool:
    """GeoAlchemy2's filter, plus: monthly partitions of ``observations`` (and their
    indexes) are made at run time, not by the models, so autogenerate ignores them."""
    if reflected and compare_to is None and type_ == "table" and name and _PARTITION.match(name):
        return False
    return bool(alembic_helpers.include_object(obj, name, type_, reflected, compare_to))


def _configure(**kwargs: object) -> None:
    context.configure(
        target_metadata=target_metadata,
        include_object=include_object,
        process_revision_directives=alembic_helpers.writer,
        render_item=alembic_helpers.render_item,
        compare_type=True,
        **kwargs,  # type: ignore[arg-type]
    )


def run_migrations_offline() -> None:
    _configure(url=_url(), literal_binds=True)
    with context.begin_transaction():
        context.run_migrations()


def run_migrations_online() -> None:
    engine = create_engine(_url(), poolclass=pool.NullPool)
    with engine.connect() as connection:
        _configure(connection=connection)
        with context.begin_transaction():
            context.run_migrations()
    engine.dispose()


if context.is_offline_mode():
    run_migrations_offline()
else:
    run_migrations_online()
