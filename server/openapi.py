"""The OpenAPI document: FastAPI's, plus the bodies routes read themselves, and problems
answered as ``application/problem+json``.

``frictionmap openapi > docs/openapi.json`` regenerates the committed copy; a test fails
when it differs from what ``create_app`` generates.
"""

from __future__ import annotations

import json
from typing import Any

from fastapi import FastAPI
from fastapi.openapi.utils import get_openapi
from pydantic import BaseModel
from pydantic.json_schema import models_json_schema

from domain.upload import UploadBatch, UploadBatchV2
from server.errors import PROBLEM_DESCRIPTIONS, PROBLEM_MEDIA_TYPE
from server.schemas.users import LoginRequest

EXTRA_SCHEMAS: tuple[type[BaseModel], ...] = (UploadBatch, UploadBatchV2, LoginRequest)
"""Request bodies that routes read and validate themselves (gzip, form-or-JSON)."""

_PROBLEM_REF = "#/components/schemas/Problem"


def _problems_as_problem_json(doc: dict[str, Any]) -> None:
    for operations in doc.get("paths", {}).values():
        for operation in operations.values():
            for response in operation.get("responses", {}).values():
                content = response.get("content", {})
                schema = content.get("application/json", {}).get("schema", {})
                if schema.get("$ref") == _PROBLEM_REF:
                    content[PROBLEM_MEDIA_TYPE] = content.pop("application/json")


GEOJSON = "application/geo+json"


def _geojson_bodies(doc: dict[str, Any]) -> None:
    """A route that answers GeoJSON documents its model under ``application/geo+json``
    only (FastAPI also lists it under ``application/json``, which it never sends)."""
    for operations in doc.get("paths", {}).values():
        for operation in operations.values():
            content = operation.get("responses", {}).get("200", {}).get("content", {})
            if GEOJSON in content and "application/json" in content:
                schema = content.pop("application/json").get("schema")
                if schema and not content[GEOJSON].get("schema"):
                    content[GEOJSON]["schema"] = schema


def _problem(status: int) -> dict[str, Any]:
    return {
        "description": PROBLEM_DESCRIPTIONS[status],
        "content": {PROBLEM_MEDIA_TYPE: {"schema": {"$ref": _PROBLEM_REF}}},
    }


def _common_problems(doc: dict[str, Any]) -> None:
    """What every operation can answer, whatever the route declares: 503 (database
    unavailable); with a body, 400 (unparseable) and 413 (over the body limit); with
    parameters or a body, 422."""
    for operations in doc.get("paths", {}).values():
        for operation in operations.values():
            responses = operation.setdefault("responses", {})
            statuses = [503]
            if "requestBody" in operation:
                statuses += [400, 413, 422]
            if operation.get("parameters"):
                statuses.append(422)
            for status in statuses:
                responses.setdefault(str(status), _problem(status))
            operation["responses"] = dict(sorted(responses.items()))


def build_openapi(app: FastAPI) -> dict[str, Any]:
    doc = get_openapi(
        title=app.title,
        version=app.version,
        description=app.description,
        routes=app.routes,
    )
    _, extra = models_json_schema(
        [(m, "validation") for m in EXTRA_SCHEMAS], ref_template="#/components/schemas/{model}"
    )
    schemas = doc.setdefault("components", {}).setdefault("schemas", {})
    for name, schema in extra.get("$defs", {}).items():
        schemas.setdefault(name, schema)
    _problems_as_problem_json(doc)
    _geojson_bodies(doc)
    _common_problems(doc)
    return doc


def install_openapi(app: FastAPI) -> None:
    """Serve ``build_openapi`` at /openapi.json (and so in /docs)."""

    def openapi() -> dict[str, Any]:
        if app.openapi_schema is None:
            app.openapi_schema = build_openapi(app)
        return app.openapi_schema

    app.openapi = openapi  # type: ignore[method-assign]


def render(app: FastAPI) -> str:
    """The document as committed in docs/openapi.json (stable key order, trailing newline)."""
    return json.dumps(app.openapi(), indent=2, ensure_ascii=False, sort_keys=False) + "\n"
