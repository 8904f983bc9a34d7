"""The embedded cluster trusts nobody: a generated password (scram-sha-256, file 0600) for
every TCP and socket connection, and an old ``trust`` cluster is secured on its next start."""

from __future__ import annotations

import os
import shutil
import socket
import stat
import tempfile
from collections.abc import Iterator
from pathlib import Path

import psycopg
import pytest

from server.db import libpq_conninfo
from server.localdb import LocalCluster


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@pytest.fixture()
def cluster() -> Iterator[LocalCluster]:
    base = Path(tempfile.mkdtemp(prefix="fm-localdb-"))  # pytest's tmp is 0700: postgres can't
    os.chmod(base, 0o755)
    c = LocalCluster(base / "postgres", port=_free_port(), fast_unsafe=True)
    try:
        yield c
    finally:
        c.stop(mode="immediate")
        shutil.rmtree(base, ignore_errors=True)


def _refused_without_password(c: LocalCluster) -> None:
    assert c.port is not None
    for conninfo in (
        f"host=127.0.0.1 port={c.port} user=postgres dbname=postgres",
        f"host={c.socket_dir.resolve()} port={c.port} user=postgres dbname=postgres",
    ):
        with pytest.raises(psycopg.OperationalError, match="password"):
            psycopg.connect(conninfo, connect_timeout=5).close()
    wrong = f"host=127.0.0.1 port={c.port} user=postgres password=guess dbname=postgres"
    with pytest.raises(psycopg.OperationalError, match="password authentication failed"):
        psycopg.connect(wrong, connect_timeout=5).close()


def _only_passwords_in_hba(c: LocalCluster) -> None:
    hba = (c.pgdata / "pg_hba.conf").read_text()
    rules = [line for line in hba.splitlines() if line.strip() and not line.startswith("#")]
    assert rules and all(line.split()[-1] == "scram-sha-256" for line in rules), rules


def _works_with_its_url(c: LocalCluster) -> None:
    with psycopg.connect(libpq_conninfo(c.url("postgres")), connect_timeout=5) as conn:
        assert conn.execute("SELECT 1").fetchone() == (1,)


def test_a_new_cluster_needs_its_generated_password(cluster: LocalCluster) -> None:
    cluster.start()
    assert stat.S_IMODE(cluster.password_file.stat().st_mode) == 0o600
    assert len(cluster.password()) >= 40
    _only_passwords_in_hba(cluster)
    _refused_without_password(cluster)
    _works_with_its_url(cluster)


def test_an_old_trust_cluster_is_secured_on_its_next_start(cluster: LocalCluster) -> None:
    cluster.start()
    cluster.stop()
    # as an older frictionmap left it: trust everywhere, no password file
    (cluster.pgdata / "pg_hba.conf").write_text(
        "local all all trust\nhost all all 127.0.0.1/32 trust\n"
    )
    old_password = cluster.password()
    cluster.password_file.unlink()
    cluster.start()
    assert cluster.password() != old_password
    _only_passwords_in_hba(cluster)
    _refused_without_password(cluster)
    _works_with_its_url(cluster)
