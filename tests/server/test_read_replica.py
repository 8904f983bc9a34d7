"""Read replicas against a real PostgreSQL hot standby (``pg_basebackup -R``).

This module starts its own primary (the shared test cluster runs with
``synchronous_commit=off``, which would make replication waits impossible) and a
streaming standby of it. The primary commits with ``synchronous_commit=remote_apply``
and the standby as synchronous standby, so a commit on the primary returns only once the
standby has replayed it: the tests need no sleeping to see a write arrive.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import tempfile
import uuid
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import psycopg
import pytest
from fastapi import FastAPI
from fastapi.testclient import TestClient
from sqlalchemy import text

from server.app import create_app
from server.db import create_database, drop_database, libpq_conninfo, make_engine, make_read_engine
from server.deps import ReadSessionDep, SessionDep
from server.localdb import LocalCluster, _as_server_user, find_postgres_bindir
from server.migrate import upgrade
from server.models import Role
from server.services.read_routing import ReadRouting
from server.settings import Settings
from tests.server.fleet import Accounts, body, make_batch

TEMPLATE = "fm_replica_template"
RUNS = "/api/v1/runs"


@dataclass
class Replicated:
    primary: LocalCluster
    standby: LocalCluster

    def primary_sql(self, sql: str, dbname: str = "postgres") -> None:
        with psycopg.connect(libpq_conninfo(self.primary.url(dbname)), autocommit=True) as c:
            c.execute(sql)  # type: ignore[arg-type]

    def standby_sql(self, sql: str, dbname: str = "postgres") -> None:
        with psycopg.connect(libpq_conninfo(self.standby.url(dbname)), autocommit=True) as c:
            c.execute(sql)  # type: ignore[arg-type]

    def synchronous(self, on: bool) -> None:
        """Make commits on the primary wait for the standby's replay (or not)."""
        names = "'*'" if on else "''"
        self.primary_sql(f"ALTER SYSTEM SET synchronous_standby_names = {names}")
        self.primary_sql("SELECT pg_reload_conf()")


@pytest.fixture(scope="module")
def replicated() -> Iterator[Replicated]:
    base = Path(tempfile.mkdtemp(prefix="fm-pgrepl-"))
    os.chmod(base, 0o755)
    primary = LocalCluster(base / "primary", port=None)
    standby = LocalCluster(base / "standby", port=None)
    pair = Replicated(primary, standby)
    try:
        primary.init()
        with (primary.pgdata / "postgresql.conf").open("a") as conf:
            conf.write(
                "\n# test primary of tests/server/test_read_replica.py\n"
                "fsync = off\nfull_page_writes = off\nwal_level = replica\n"
                "max_wal_senders = 4\nhot_standby = on\nsynchronous_commit = remote_apply\n"
            )
        primary.start()
        primary.create_database(TEMPLATE)
        upgrade(primary.url(TEMPLATE))
        standby.data_dir.mkdir()
        if os.geteuid() == 0:
            shutil.chown(standby.data_dir, "postgres", "postgres")
        subprocess.run(
            _as_server_user(
                [
                    str(find_postgres_bindir() / "pg_basebackup"),
                    *("-D", str(standby.pgdata), "-R", "-X", "stream", "-c", "fast"),
                    *("-h", str(primary.socket_dir.resolve()), "-U", "postgres"),
                ]
            ),
            check=True,
            capture_output=True,
            text=True,
        )
        standby.start()
        pair.synchronous(True)
        yield pair
    finally:
        if primary.is_running():
            pair.synchronous(False)
        standby.stop(mode="immediate")
        primary.stop(mode="immediate")
        shutil.rmtree(base, ignore_errors=True)


@pytest.fixture()
def dbname(replicated: Replicated) -> Iterator[str]:
    """A fresh migrated database on the primary (and, by replication, on the standby)."""
    name = f"fm_repl_{uuid.uuid4().hex[:10]}"
    create_database(replicated.primary.url("postgres"), name, template=TEMPLATE)
    try:
        yield name
    finally:
        drop_database(replicated.primary.url("postgres"), name)


@pytest.fixture()
def settings(
    replicated: Replicated, dbname: str, tmp_path_factory: pytest.TempPathFactory
) -> Settings:
    """Overrides the shared ``settings``: the app on the replicated pair, checking the
    standby on every read."""
    return Settings(
        database_url=replicated.primary.url(dbname),
        database_read_url=replicated.standby.url(dbname),
        read_max_lag_s=3600.0,
        read_check_interval_s=0,
        data_dir=tmp_path_factory.mktemp("data"),
        secret_key="test-secret",
        tile_url="",
        map_refresh_interval_s=0,
    )


def _probe(app: FastAPI) -> None:
    """A route that says which server each session dependency handed out."""

    def probe(read: ReadSessionDep, primary: SessionDep) -> dict[str, bool]:
        in_recovery = text("SELECT pg_is_in_recovery()")
        return {
            "read_on_standby": bool(read.execute(in_recovery).scalar_one()),
            "primary_on_standby": bool(primary.execute(in_recovery).scalar_one()),
        }

    app.add_api_route("/probe", probe)


def _run_names(client: TestClient, accounts: Accounts) -> list[str]:
    r = client.get(RUNS, headers=accounts.headers(Role.SUPERVISOR))
    assert r.status_code == 200, r.text
    return sorted(run["client_run_id"] for run in r.json()["items"])


def _upload(client: TestClient, accounts: Accounts, run_id: str) -> None:
    r = client.post(
        "/api/v1/uploads",
        content=body(make_batch(5, run_id=run_id)),
        headers={**accounts.headers(Role.TRUCK), "Content-Type": "application/json"},
    )
    assert r.status_code in (200, 201), r.text


def _insert_run_unreplicated(replicated: Replicated, dbname: str, run_id: str) -> None:
    """A run written on the primary without waiting for the standby (its replay is paused)."""
    with psycopg.connect(libpq_conninfo(replicated.primary.url(dbname))) as conn:
        conn.execute("SET synchronous_commit = local")
        conn.execute(
            "INSERT INTO runs (truck_id, client_run_id) SELECT id, %s FROM trucks LIMIT 1",
            (run_id,),
        )


def test_the_read_dependency_hands_out_the_standby_and_writes_stay_on_the_primary(
    app: FastAPI, client: TestClient, accounts: Accounts
) -> None:
    _probe(app)
    assert client.get("/probe").json() == {"read_on_standby": True, "primary_on_standby": False}
    _upload(client, accounts, "run-a")  # a write: would fail on the read-only standby
    assert _run_names(client, accounts) == ["run-a"]  # replayed, then read on the standby


def test_reads_within_the_lag_bound_come_from_the_standby_beyond_it_from_the_primary(
    replicated: Replicated, dbname: str, settings: Settings, accounts: Accounts
) -> None:
    with TestClient(create_app(settings)) as client:
        _upload(client, accounts, "run-a")
    accounts.headers(Role.SUPERVISOR)  # made now: a commit on the primary would wait for replay
    replicated.standby_sql("SELECT pg_wal_replay_pause()")
    try:
        _insert_run_unreplicated(replicated, dbname, "run-b")
        # the standby is behind; its last replayed commit is seconds old: within 1 h ...
        with TestClient(create_app(settings)) as client:
            assert _run_names(client, accounts) == ["run-a"]  # stale: the standby answered
        # ... but beyond a bound of 0 s, so reads go to the primary and see run-b
        strict = settings.model_copy(update={"read_max_lag_s": 0.0})
        with TestClient(create_app(strict)) as client:
            assert _run_names(client, accounts) == ["run-a", "run-b"]
    finally:
        replicated.standby_sql("SELECT pg_wal_replay_resume()")


def test_a_stopped_standby_sends_reads_to_the_primary(
    replicated: Replicated, app: FastAPI, client: TestClient, accounts: Accounts
) -> None:
    _probe(app)
    _upload(client, accounts, "run-a")
    replicated.synchronous(False)  # the primary must not wait for a standby that is gone
    replicated.standby.stop(mode="immediate")
    try:
        assert client.get("/probe").json()["read_on_standby"] is False
        assert _run_names(client, accounts) == ["run-a"]  # 200 from the primary, not a 500
        r = client.get("/api/v1/maps/pieces", headers=accounts.headers(Role.SUPERVISOR))
        assert r.status_code == 200, r.text
    finally:
        replicated.standby.start()
        replicated.synchronous(True)


def test_a_verdict_is_reused_for_the_check_interval_then_checked_again(
    replicated: Replicated, settings: Settings
) -> None:
    now = [0.0]
    primary = make_engine(settings.resolved_database_url(), pool_size=1)
    standby = make_read_engine(settings.resolved_read_url() or "", pool_size=1)
    routing = ReadRouting(
        primary, standby, max_lag_s=3600.0, check_interval_s=10.0, clock=lambda: now[0]
    )
    try:
        assert routing.state().use_standby
        replicated.synchronous(False)
        replicated.standby.stop(mode="immediate")
        now[0] = 9.9
        assert routing.state().use_standby  # the verdict of t=0 still holds
        now[0] = 10.0
        state = routing.state()
        assert not state.use_standby and "unreachable" in state.reason
    finally:
        routing.dispose()
        primary.dispose()
        replicated.standby.start()
        replicated.synchronous(True)
