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

from domain.upload import UploadBatch
from server.errors import PROBLEM_MEDIA_TYPE
from server.schemas.users import LoginRequest

EXTRA_SCHEMAS: tuple[type[BaseModel], ...] = (UploadBatch, LoginRequest)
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
