"""A real PostGIS server for the test run, and fresh migrated databases from it.

With ``TEST_DATABASE_URL`` set (an admin URL to an existing PostGIS server) the
tests use that server; otherwise a throwaway cluster is created under /tmp
(pytest's own temp dirs are 0700, which the postgres user cannot enter).
Nothing here skips: when the database cannot start, the tests that need it error.
"""

from __future__ import annotations

import os
import shutil
import tempfile
import uuid
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

from sqlalchemy.engine import make_url

from server.db import create_database, drop_database
from server.localdb import LocalCluster
from server.migrate import upgrade


@dataclass
class PostgisServer:
    admin_url: str

    def url(self, dbname: str) -> str:
        return make_url(self.admin_url).set(database=dbname).render_as_string(hide_password=False)

    def create(self, dbname: str, template: str | None = None) -> str:
        create_database(self.admin_url, dbname, template=template)
        return self.url(dbname)

    def drop(self, dbname: str) -> None:
        drop_database(self.admin_url, dbname)


def start_postgis_server() -> Iterator[PostgisServer]:
    external = os.environ.get("TEST_DATABASE_URL")
    if external:
        yield PostgisServer(external)
        return
    base = Path(tempfile.mkdtemp(prefix="fm-pgtest-"))
    os.chmod(base, 0o755)
    cluster = LocalCluster(base, port=None, fast_unsafe=True)
    try:
        cluster.start()
        yield PostgisServer(cluster.url("postgres"))
    finally:
        cluster.stop(mode="immediate")
        shutil.rmtree(base, ignore_errors=True)


def migrated_template(server: PostgisServer) -> str:
    """A database migrated to head with Alembic, used as the template of each test's db."""
    name = f"fm_template_{os.getpid()}"
    server.drop(name)
    upgrade(server.create(name))
    return name


def fresh_database(server: PostgisServer, template: str | None) -> Iterator[str]:
    name = f"fm_test_{uuid.uuid4().hex[:10]}"
    url = server.create(name, template=template)
    try:
        yield url
    finally:
        server.drop(name)
