"""The embedded PostGIS cluster: a project-local PostgreSQL server nobody sets up by hand.

PostgreSQL refuses to run as root, so when we are root the server runs as the
``postgres`` system user; otherwise as the current user. The cluster listens on
loopback only, on its own port, with its Unix socket inside its data folder.

Nothing is trusted: every connection, over TCP or the socket, needs the password of the
``postgres`` role (scram-sha-256), generated at ``initdb`` and kept in
``<data dir>/db-password`` (mode 0600, readable only by the user running the server).
A cluster made by an older version with ``trust`` is given a password and the same
``pg_hba.conf`` on its next start. Socket-only clusters (``port=None``, the tests'
throwaway ones) stay on ``trust``: they have no TCP listener at all.
"""

from __future__ import annotations

import os
import re
import secrets
import shutil
import subprocess
from dataclasses import dataclass
from pathlib import Path

PASSWORD_FILE = "db-password"
"""The generated password of the ``postgres`` role, beside the cluster (mode 0600)."""

PG_HBA = """\
# written by frictionmap (server/localdb.py): a password for every connection, no trust
local   all             all                                     scram-sha-256
host    all             all             127.0.0.1/32            scram-sha-256
host    all             all             ::1/128                 scram-sha-256
local   replication     all                                     scram-sha-256
host    replication     all             127.0.0.1/32            scram-sha-256
host    replication     all             ::1/128                 scram-sha-256
"""


class LocalDatabaseError(RuntimeError):
    """The embedded cluster could not be found, created or started."""


def find_postgres_bindir() -> Path:
    """The newest PostgreSQL server bin dir that has PostGIS installed beside it."""
    candidates: list[tuple[int, Path]] = []
    for initdb in Path("/usr/lib/postgresql").glob("*/bin/initdb"):
        version = initdb.parent.parent.name
        if not re.fullmatch(r"\d+", version):
            continue
        control = Path(f"/usr/share/postgresql/{version}/extension/postgis.control")
        if control.exists():
            candidates.append((int(version), initdb.parent))
    if candidates:
        return max(candidates)[1]
    pg_config = shutil.which("pg_config")
    if pg_config:
        bindir = Path(
            subprocess.run(
                [pg_config, "--bindir"], capture_output=True, text=True, check=True
            ).stdout.strip()
        )
        if (bindir / "initdb").exists():
            return bindir
    raise LocalDatabaseError(
        "no PostgreSQL server with PostGIS found; install the Debian packages "
        "'postgresql' and 'postgresql-<version>-postgis-3' (make bootstrap does this as root)"
    )


def _as_server_user(cmd: list[str]) -> list[str]:
    if os.geteuid() == 0:
        return ["runuser", "-u", "postgres", "--", *cmd]
    return cmd


@dataclass
class LocalCluster:
    """A PostgreSQL cluster in ``data_dir`` listening on 127.0.0.1:``port`` (or socket only).

    ``port=None`` gives a socket-only server (used by tests: no port can clash).
    ``fast_unsafe`` turns off fsync: for throwaway test clusters only.
    """

    data_dir: Path
    port: int | None = 54329
    fast_unsafe: bool = False

    @property
    def pgdata(self) -> Path:
        return self.data_dir / "pgdata"

    @property
    def socket_dir(self) -> Path:
        return self.data_dir

    @property
    def password_file(self) -> Path:
        return self.data_dir / PASSWORD_FILE

    @property
    def uses_password(self) -> bool:
        """Clusters with a TCP port require a password; socket-only test clusters trust."""
        return self.port is not None

    def password(self) -> str:
        try:
            return self.password_file.read_text().strip()
        except FileNotFoundError:
            raise LocalDatabaseError(
                f"{self.password_file} is missing: start the embedded cluster once "
                "(frictionmap serve or frictionmap db upgrade) to create it"
            ) from None

    def url(self, dbname: str) -> str:
        """SQLAlchemy URL of database ``dbname`` on this cluster (with its password)."""
        if self.port is None:
            return f"postgresql+psycopg://postgres@/{dbname}?host={self.socket_dir.resolve()}"
        return f"postgresql+psycopg://postgres:{self.password()}@127.0.0.1:{self.port}/{dbname}"

    def _write_password_file(self) -> str:
        password = secrets.token_urlsafe(32)  # URL-safe: goes into the database URL as is
        tmp = self.data_dir / f".{PASSWORD_FILE}.tmp"
        tmp.unlink(missing_ok=True)
        fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
        with os.fdopen(fd, "w") as f:
            f.write(password + "\n")
        tmp.replace(self.password_file)
        return password

    def _server_readable_copy(self, text: str) -> Path:
        """A 0600 file with ``text`` that the server user may read (for initdb --pwfile)."""
        path = self.data_dir / f".pwfile.{secrets.token_hex(4)}"
        fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
        with os.fdopen(fd, "w") as f:
            f.write(text + "\n")
        if os.geteuid() == 0:
            shutil.chown(path, "postgres", "postgres")
        return path

    def _bin(self, name: str) -> str:
        return str(find_postgres_bindir() / name)

    def is_running(self) -> bool:
        if not (self.pgdata / "postmaster.pid").exists():
            return False
        result = subprocess.run(
            _as_server_user([self._bin("pg_ctl"), "-D", str(self.pgdata), "status"]),
            capture_output=True,
            text=True,
        )
        return result.returncode == 0

    def _prepare_dirs(self) -> None:
        self.data_dir.mkdir(parents=True, exist_ok=True)
        if os.geteuid() == 0:
            shutil.chown(self.data_dir, "postgres", "postgres")
            # the server user must be able to reach the folder through its parents
            for parent in self.data_dir.resolve().parents:
                mode = parent.stat().st_mode
                if not mode & 0o001:
                    raise LocalDatabaseError(
                        f"{parent} is not searchable by the postgres user; "
                        "set FRICTIONMAP_DATA_DIR to a folder it can reach"
                    )

    def init(self) -> None:
        """Create the cluster if it does not exist yet."""
        if (self.pgdata / "PG_VERSION").exists():
            return
        self._prepare_dirs()
        cmd = [self._bin("initdb"), "-D", str(self.pgdata), "-U", "postgres", "-E", "UTF8"]
        cmd.append("--locale=C.UTF-8")
        if self.fast_unsafe:
            cmd.append("--no-sync")
        pwfile = None
        if self.uses_password:
            pwfile = self._server_readable_copy(self._write_password_file())
            cmd += ["-A", "scram-sha-256", f"--pwfile={pwfile}"]
        else:
            cmd += ["-A", "trust"]
        try:
            result = subprocess.run(_as_server_user(cmd), capture_output=True, text=True)
        finally:
            if pwfile is not None:
                pwfile.unlink(missing_ok=True)
        if result.returncode != 0:
            self.password_file.unlink(missing_ok=True)
            raise LocalDatabaseError(f"initdb failed: {result.stderr.strip()}")

    def _secure_old_cluster(self) -> None:
        """An older version's ``trust`` cluster: set a password and the password-only hba.

        Done with the server stopped, in single-user mode (no connection needs trust).
        """
        if self.is_running():
            self.stop()
        password = self._write_password_file()
        single = [self._bin("postgres"), "--single", "-D", str(self.pgdata), "postgres"]
        result = subprocess.run(
            _as_server_user(single),
            input=f"ALTER ROLE postgres PASSWORD '{password}';\n",
            capture_output=True,
            text=True,
        )
        if result.returncode != 0:
            self.password_file.unlink(missing_ok=True)
            raise LocalDatabaseError(f"could not set the database password: {result.stderr}")
        (self.pgdata / "pg_hba.conf").write_text(PG_HBA)  # keeps the server user's ownership

    def start(self) -> None:
        """Create (if needed) and start the cluster; a running cluster is reused."""
        self.init()
        if self.uses_password and not self.password_file.exists():
            self._secure_old_cluster()
        if self.is_running():
            return
        listen = "''" if self.port is None else "127.0.0.1"
        opts = f"-k {self.socket_dir.resolve()} -c listen_addresses={listen}"
        if self.port is not None:
            opts += f" -p {self.port}"
        if self.fast_unsafe:
            opts += " -c fsync=off -c synchronous_commit=off -c full_page_writes=off"
        log = self.data_dir / "postgres.log"
        result = subprocess.run(
            _as_server_user(
                [
                    self._bin("pg_ctl"),
                    "-D",
                    str(self.pgdata),
                    "-l",
                    str(log),
                    "-w",
                    "-t",
                    "60",
                    "-o",
                    opts,
                    "start",
                ]
            ),
            capture_output=True,
            text=True,
        )
        if result.returncode != 0:
            tail = log.read_text(errors="replace")[-2000:] if log.exists() else ""
            raise LocalDatabaseError(f"PostgreSQL did not start: {result.stderr.strip()}\n{tail}")

    def stop(self, mode: str = "fast") -> None:
        if not self.is_running():
            return
        subprocess.run(
            _as_server_user(
                [self._bin("pg_ctl"), "-D", str(self.pgdata), "-m", mode, "-w", "stop"]
            ),
            capture_output=True,
            text=True,
            check=False,
        )

    def create_database(self, dbname: str, template: str | None = None) -> None:
        """Create ``dbname`` (from ``template`` when given) unless it exists."""
        from server.db import create_database

        create_database(self.url("postgres"), dbname, template=template)
