"""The container's parts that run without a Docker engine: the entrypoint script, the
settings docker-compose passes, and the compose file itself."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import yaml
from sqlalchemy import create_engine, inspect

from server.settings import Settings

ROOT = Path(__file__).resolve().parents[2]
ENTRYPOINT = ROOT / "docker" / "entrypoint.sh"


def _run_entrypoint(env: dict[str, str], *args: str) -> subprocess.CompletedProcess[str]:
    bindir = str(Path(sys.executable).parent)  # frictionmap's console script, as in the image
    full_env = {k: v for k, v in os.environ.items() if k != "DATABASE_URL"}
    full_env |= {"PATH": bindir + os.pathsep + os.environ["PATH"], **env}
    return subprocess.run(
        ["sh", str(ENTRYPOINT), *args], env=full_env, capture_output=True, text=True, timeout=120
    )


def test_entrypoint_migrates_then_runs_the_command(empty_database_url: str) -> None:
    result = _run_entrypoint(
        {"DATABASE_URL": empty_database_url}, "python", "-c", "print('serving')"
    )
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip().endswith("serving")
    eng = create_engine(empty_database_url)
    try:
        assert "observations" in inspect(eng).get_table_names()
    finally:
        eng.dispose()


def test_entrypoint_refuses_to_start_without_a_database_url() -> None:
    result = _run_entrypoint({}, "true")
    assert result.returncode != 0
    assert "DATABASE_URL" in result.stderr


def test_entrypoint_gives_up_on_an_unreachable_database() -> None:
    result = _run_entrypoint(
        {"DATABASE_URL": "postgresql://nobody@127.0.0.1:9/none", "DB_WAIT_TRIES": "1"}, "true"
    )
    assert result.returncode != 0
    assert "not reachable" in result.stderr


def test_compose_settings_are_settings_the_server_reads() -> None:
    compose = yaml.safe_load((ROOT / "docker-compose.yml").read_text())
    fields = set(Settings.model_fields)
    for name, service in compose["services"].items():
        for key in service.get("environment", {}):
            if key.startswith("FRICTIONMAP_"):
                assert key.removeprefix("FRICTIONMAP_").lower() in fields, (name, key)
    server_env = compose["services"]["server"]["environment"]
    settings = Settings(**{"DATABASE_URL": server_env["DATABASE_URL"]})  # type: ignore[arg-type]
    assert settings.resolved_database_url().startswith("postgresql+psycopg://frictionmap:")
    assert compose["services"]["server"]["build"] == "."
    assert "healthcheck" in compose["services"]["server"]
    assert compose["services"]["db"]["image"].startswith("postgis/postgis:")


def test_compose_file_is_valid_against_the_compose_spec() -> None:
    checker = Path(sys.executable).with_name("check-jsonschema")
    result = subprocess.run(
        [str(checker), "--builtin-schema", "vendor.compose-spec", str(ROOT / "docker-compose.yml")],
        capture_output=True,
        text=True,
    )
    assert result.returncode == 0, result.stdout + result.stderr


def test_compose_ships_no_fixed_secret() -> None:
    """No known signing key or database password: unset means generated, or refused by name."""
    text = (ROOT / "docker-compose.yml").read_text()
    assert "change-me" not in text
    assert re.search(r"POSTGRES_PASSWORD:-", text) is None, "no fallback database password"
    server_env = yaml.safe_load(text)["services"]["server"]["environment"]
    assert (
        server_env["FRICTIONMAP_SECRET_KEY"] == "${FRICTIONMAP_SECRET_KEY:-}"
    )  # empty → generated
    # the generated key is kept in a volume, so sessions survive a container restart
    data_dir = server_env["FRICTIONMAP_DATA_DIR"]
    server = yaml.safe_load(text)["services"]["server"]
    assert any(v.endswith(":" + data_dir) for v in server["volumes"])
    dockerfile = (ROOT / "Dockerfile").read_text()
    assert f"FRICTIONMAP_DATA_DIR={data_dir}" in dockerfile
    assert f"-o frictionmap -g frictionmap -m 0700 {data_dir}" in dockerfile
