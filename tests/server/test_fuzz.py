"""Schemathesis against the real app on the test PostGIS, from the committed OpenAPI.

Every operation of docs/openapi.json gets generated requests (valid and invalid by the
schema), each sent as one of the five roles (drawn per example): no answer may be a 5xx,
and every answer must be one the document declares (status, content type, headers, body
schema). ``FRICTIONMAP_FUZZ_EXAMPLES`` sets the examples per
operation (``CI_EXAMPLES`` by default; ``make fuzz`` runs many more, with a random seed).
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from pathlib import Path

import pytest
import schemathesis
from fastapi import FastAPI
from hypothesis import HealthCheck, settings
from hypothesis import strategies as st
from schemathesis.checks import not_a_server_error
from schemathesis.specs.openapi.checks import (
    content_type_conformance,
    negative_data_rejection,
    response_headers_conformance,
    response_schema_conformance,
    status_code_conformance,
)

from server.app import create_app
from server.models import Role
from server.settings import Settings
from tests.postgis import PostgisServer, fresh_database
from tests.server.fleet import Accounts

OPENAPI = Path(__file__).resolve().parents[2] / "docs" / "openapi.json"
CI_EXAMPLES = 25
EXAMPLES = int(os.environ.get("FRICTIONMAP_FUZZ_EXAMPLES", str(CI_EXAMPLES)))
"""Generated examples per operation (on top of schemathesis's boundary-value cases)."""
ROLES = ("anonymous", Role.TRUCK, Role.OPERATOR, Role.SUPERVISOR, Role.ADMIN)
ROLE_DRAW = ["anonymous", "truck", "truck", "operator", "supervisor", "admin", "admin", "admin"]
"""Roles an example is sent as, weighted toward those that get past authentication to
more code (admin reads and edits everything, a truck alone uploads)."""
CHECKS = [
    not_a_server_error,
    status_code_conformance,
    content_type_conformance,
    response_headers_conformance,
    response_schema_conformance,
    negative_data_rejection,
]


@pytest.fixture(scope="module")
def fuzz_database(postgis_server: PostgisServer, template_db: str) -> Iterator[str]:
    """One database for the whole run: what one example creates, the next may read."""
    yield from fresh_database(postgis_server, template_db)


@pytest.fixture(scope="module")
def fuzz_app(fuzz_database: str, tmp_path_factory: pytest.TempPathFactory) -> FastAPI:
    return create_app(
        Settings(
            database_url=fuzz_database,
            data_dir=tmp_path_factory.mktemp("fuzz-data"),
            secret_key="fuzz-secret",
            tile_url="",
            map_refresh_interval_s=0,
        )
    )


@pytest.fixture(scope="module")
def role_headers(fuzz_app: FastAPI) -> dict[str, dict[str, str]]:
    session = fuzz_app.state.session_factory()
    accounts = Accounts(session, "fuzz-secret")
    headers = {str(r): accounts.headers(None if r == "anonymous" else r) for r in ROLES}
    session.close()
    return headers


schema = schemathesis.openapi.from_path(OPENAPI)


@schema.parametrize()
@schema.given(role=st.sampled_from(ROLE_DRAW))
@settings(
    max_examples=EXAMPLES,
    deadline=None,
    database=None,  # no example database left behind
    derandomize=EXAMPLES <= CI_EXAMPLES,  # the same cases on every CI run; `make fuzz` explores
    suppress_health_check=list(HealthCheck),
)
def test_api_answers_as_documented_and_never_5xx(
    case: schemathesis.Case,
    role: str,
    role_headers: dict[str, dict[str, str]],
    fuzz_app: FastAPI,
) -> None:
    """In process (ASGI): the real app and database, no network in between."""
    case.call_and_validate(app=fuzz_app, headers=dict(role_headers[role]), checks=CHECKS)
