"""docs/openapi.json is what the app generates, and every endpoint documents its errors.

Regenerate after changing an endpoint: ``.venv/bin/frictionmap openapi > docs/openapi.json``.
"""

from __future__ import annotations

import json
from pathlib import Path

from fastapi import FastAPI

from domain.upload import UploadBatch
from server.openapi import render

COMMITTED = Path(__file__).resolve().parents[2] / "docs" / "openapi.json"
PROBLEM = "application/problem+json"
ANY_ROLE = {"GET /api/v1/auth/me"}
"""Secured operations every authenticated role may call (so no 403)."""


def test_committed_openapi_matches_the_app(app: FastAPI) -> None:
    generated = render(app)
    assert COMMITTED.read_text() == generated, (
        "docs/openapi.json is stale: run `.venv/bin/frictionmap openapi > docs/openapi.json`"
    )


def test_every_operation_documents_its_problems(app: FastAPI) -> None:
    doc = json.loads(render(app))
    secured_count = 0
    for path, operations in doc["paths"].items():
        for method, op in operations.items():
            where = f"{method.upper()} {path}"
            assert op.get("summary"), f"{where}: no summary"
            security = op.get("security", [])
            secured = {} not in security and any(
                "HTTPBearer" in req or "APIKeyCookie" in req for req in security
            )
            if secured:
                secured_count += 1
                assert "401" in op["responses"], f"{where}: no 401"
                assert where in ANY_ROLE or "403" in op["responses"], f"{where}: no 403"
            has_input = op.get("parameters") or op.get("requestBody")
            if has_input and path.startswith("/api/"):
                assert PROBLEM in op["responses"]["422"]["content"], f"{where}: 422 not a Problem"
    assert secured_count >= 12


def test_upload_operation_describes_body_and_errors(app: FastAPI) -> None:
    doc = json.loads(render(app))
    op = doc["paths"]["/api/v1/uploads"]["post"]
    ref = op["requestBody"]["content"]["application/json"]["schema"]["$ref"]
    assert ref == "#/components/schemas/UploadBatch"
    assert set(op["responses"]) >= {"200", "201", "400", "401", "403", "409", "413", "415", "422"}
    schema = doc["components"]["schemas"]["UploadBatch"]
    assert set(schema["properties"]) == set(UploadBatch.model_fields)
    assert "ObservationIn" in doc["components"]["schemas"]
    assert any(p["name"] == "Content-Encoding" for p in op["parameters"])
