"""The feed's API definition, OpenAPI 3.0 (conformance class ``oas30``), served at /ogc/api.

Built from the same parameter definitions the endpoints check (server/ogc/params.py) and
the response models (server/ogc/schemas.py), turned from pydantic's JSON Schema 2020-12
into OpenAPI 3.0's dialect (``nullable`` instead of a null type).
"""

from __future__ import annotations

from typing import Any

from pydantic import BaseModel
from pydantic.json_schema import models_json_schema

from server.errors import PROBLEM_MEDIA_TYPE, Problem
from server.ogc import schemas
from server.ogc.collections import COLLECTIONS
from server.ogc.params import ITEMS_PARAMS, PARAMETERS, PLAIN_PARAMS, TILE_PARAMS

OPENAPI_MEDIA_TYPE = "application/vnd.oai.openapi+json;version=3.0"
GEOJSON = "application/geo+json"
MVT = "application/vnd.mapbox-vector-tile"
PREFIX = "/ogc"

_MODELS: tuple[type[BaseModel], ...] = (
    schemas.LandingPage,
    schemas.Conformance,
    schemas.Collections,
    schemas.Collection,
    schemas.FeatureCollection,
    schemas.Feature,
    Problem,
)


def to_oas30(node: Any) -> Any:
    """JSON Schema 2020-12 (as pydantic writes it) → the OpenAPI 3.0 schema dialect."""
    if isinstance(node, list):
        return [to_oas30(n) for n in node]
    if not isinstance(node, dict):
        return node
    out = {k: to_oas30(v) for k, v in node.items() if k not in ("examples", "const")}
    if "const" in node:
        out["enum"] = [node["const"]]
    any_of = out.get("anyOf")
    if isinstance(any_of, list) and {"type": "null"} in any_of:
        rest = [s for s in any_of if s != {"type": "null"}]
        del out["anyOf"]
        if len(rest) == 1:
            out.update(rest[0] if "$ref" not in rest[0] else {"allOf": rest})
        else:
            out["anyOf"] = rest
        out["nullable"] = True
    return out


def _components() -> dict[str, Any]:
    _, defs = models_json_schema(
        [(m, "serialization") for m in _MODELS], ref_template="#/components/schemas/{model}"
    )
    return {name: to_oas30(s) for name, s in defs.get("$defs", {}).items()}


def _param(name: str) -> dict[str, Any]:
    return {"name": name, "in": "query", "required": False, **PARAMETERS[name]}


def _path_param(name: str, schema: dict[str, Any], description: str) -> dict[str, Any]:
    return {
        "name": name,
        "in": "path",
        "required": True,
        "schema": schema,
        "description": description,
    }


def _problem(description: str) -> dict[str, Any]:
    ref = {"$ref": "#/components/schemas/Problem"}
    return {"description": description, "content": {PROBLEM_MEDIA_TYPE: {"schema": ref}}}


_ERRORS = {
    "400": _problem("A bad or unknown query parameter, named in `errors`"),
    "401": _problem("The feed is not public and the request is not signed in"),
    "429": _problem("Too many requests from this address; see Retry-After"),
    "500": _problem("Something went wrong on the server"),
}


def _get(
    summary: str,
    model: str | None,
    media: str,
    params: tuple[str, ...],
    path_params: list[dict[str, Any]] | None = None,
    html: bool = True,
    not_found: bool = False,
) -> dict[str, Any]:
    content: dict[str, Any] = {
        media: {"schema": {"$ref": f"#/components/schemas/{model}"}} if model else {}
    }
    if media == MVT:
        content = {MVT: {"schema": {"type": "string", "format": "binary"}}}
    if html:
        content["text/html"] = {"schema": {"type": "string"}}
    responses: dict[str, Any] = {
        "200": {"description": summary, "content": content},
        "304": {"description": "Not modified (If-None-Match)"},
    }
    responses.update(_ERRORS)
    if not_found:
        responses["404"] = _problem("No such collection or feature")
    parameters = [*(path_params or []), *(_param(p) for p in params)]
    head = {
        "200": {"description": "The headers GET would answer, no body"},
        "304": responses["304"],
    }
    return {
        "get": {"summary": summary, "parameters": parameters, "responses": responses},
        "head": {
            "summary": f"{summary}: headers only",
            "parameters": parameters,
            "responses": head,
        },
    }


def build(base_url: str) -> dict[str, Any]:
    """The document, with ``base_url`` (scheme and host) as its server."""
    cid = _path_param(
        "collectionId", {"type": "string", "enum": list(COLLECTIONS)}, "a collection id"
    )
    fid = _path_param("featureId", {"type": "string"}, "a feature id (an integer)")
    tile = [
        _path_param(n, {"type": "integer", "minimum": 0}, d)
        for n, d in (("z", "zoom 0..22"), ("x", "column"), ("y", "row (from the north)"))
    ]
    paths = {
        PREFIX: _get("Landing page", "LandingPage", "application/json", PLAIN_PARAMS),
        f"{PREFIX}/conformance": _get(
            "Conformance classes", "Conformance", "application/json", PLAIN_PARAMS
        ),
        f"{PREFIX}/api": _get("This API definition", None, OPENAPI_MEDIA_TYPE, (), html=False),
        f"{PREFIX}/collections": _get(
            "The feature collections", "Collections", "application/json", PLAIN_PARAMS
        ),
        f"{PREFIX}/collections/{{collectionId}}": _get(
            "A collection",
            "Collection",
            "application/json",
            PLAIN_PARAMS,
            [cid],
            not_found=True,
        ),
        f"{PREFIX}/collections/{{collectionId}}/items": _get(
            "A page of the collection's features",
            "FeatureCollection",
            GEOJSON,
            ITEMS_PARAMS,
            [cid],
            not_found=True,
        ),
        f"{PREFIX}/collections/{{collectionId}}/items/{{featureId}}": _get(
            "One feature", "Feature", GEOJSON, PLAIN_PARAMS, [cid, fid], not_found=True
        ),
        f"{PREFIX}/tiles/road_conditions/{{z}}/{{x}}/{{y}}.mvt": _get(
            "A Mapbox vector tile (web Mercator) of road conditions, layer road_conditions",
            None,
            MVT,
            TILE_PARAMS,
            tile,
            html=False,
        ),
    }
    return {
        "openapi": "3.0.3",
        "info": {
            "title": "frictionmap public road-condition feed",
            "version": "1.0.0",
            "description": "OGC API - Features (Part 1 Core, GeoJSON, HTML, OpenAPI 3.0) "
            "over the fleet's road friction measurements, delayed, without truck data.",
        },
        "servers": [{"url": base_url.rstrip("/")}],
        "paths": paths,
        "components": {"schemas": _components()},
    }
