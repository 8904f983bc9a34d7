"""``frictionmap user create-admin``, ``truck create`` and ``openapi`` on a real database."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest
from sqlalchemy import Engine, text
from typer.testing import CliRunner

from server.cli import app
from server.security import token_digest, verify_password
from server.settings import get_settings

runner = CliRunner()


@pytest.fixture()
def env(database_url: str, monkeypatch: pytest.MonkeyPatch) -> Iterator[dict[str, str]]:
    monkeypatch.setenv("DATABASE_URL", database_url)
    get_settings.cache_clear()
    yield {"DATABASE_URL": database_url}
    get_settings.cache_clear()


def test_create_admin_then_duplicate_is_a_clear_error(env: dict, engine: Engine) -> None:
    r = runner.invoke(
        app, ["user", "create-admin", "--username", "root"], input="s3cret-pass\ns3cret-pass\n"
    )
    assert r.exit_code == 0, r.output
    with engine.connect() as conn:
        role, hashed = conn.execute(text("SELECT role, password_hash FROM users")).one()
    assert role == "admin" and verify_password("s3cret-pass", hashed)
    again = runner.invoke(
        app, ["user", "create-admin", "--username", "root", "--password", "another-pass"]
    )
    assert again.exit_code == 1 and "taken" in again.output and "Traceback" not in again.output
    short = runner.invoke(app, ["user", "create-admin", "--username", "x", "--password", "short"])
    assert short.exit_code == 2 and "password" in short.output


def test_truck_create_prints_the_token_once_and_stores_its_hash(env: dict, engine: Engine) -> None:
    r = runner.invoke(app, ["truck", "create", "plow-7", "--wheel-to-applicator-m", "3.1"])
    assert r.exit_code == 0, r.output
    token = r.stdout.strip().splitlines()[-1]
    assert token.startswith("fmt_")
    with engine.connect() as conn:
        stored = conn.execute(
            text("SELECT token_sha256 FROM trucks WHERE name = 'plow-7'")
        ).scalar()
    assert stored == token_digest(token) and token not in stored
    bad = runner.invoke(
        app,
        [
            "truck",
            "create",
            "plow-8",
            "--wheel-to-applicator-m",
            "2",
            "--applicator-kind",
            "bucket",
        ],
    )
    assert bad.exit_code == 2 and "applicator_kind" in bad.output


def test_openapi_command_prints_the_committed_document() -> None:
    r = runner.invoke(app, ["openapi"])
    assert r.exit_code == 0
    committed = Path(__file__).resolve().parents[2] / "docs" / "openapi.json"
    assert r.stdout == committed.read_text()
