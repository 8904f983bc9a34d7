"""Endpoints of the feed under /ogc, the road-conditions tile and the public map page.

Each endpoint: access and rate limit, the parameters it takes (400 for others), the data
version → ETag (304 when the client has it), then the document as JSON or HTML.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from datetime import UTC, datetime
from typing import Any
from urllib.parse import urlencode

from fastapi import APIRouter, Request, Response
from fastapi.responses import HTMLResponse, JSONResponse, RedirectResponse
from sqlalchemy.orm import Session

from server.deps import SessionDep, SettingsDep
from server.errors import BadRequestError, FieldProblem, NotFoundError
from server.ogc import html as html_views
from server.ogc import openapi, service
from server.ogc.access import Access, cache_headers, etag_for, feed_state, not_modified
from server.ogc.collections import COLLECTIONS, DEFAULT_WINDOW, FeedCollection, legend
from server.ogc.params import (
    DEFAULT_LIMIT,
    ITEMS_PARAMS,
    MAX_LIMIT,
    MAX_OFFSET,
    PLAIN_PARAMS,
    TILE_PARAMS,
    check_known,
    parse_bbox,
    parse_datetime,
    parse_int,
    wants_html,
)
from server.ogc.schemas import CRS84, Conformance, LandingPage, Link
from server.routers.maps import Fresh
from server.services.pages import page_user
from server.settings import Settings
from server.web_assets import STATIC_PREFIX, WEB_DIR

router = APIRouter(include_in_schema=False)

PREFIX = openapi.PREFIX
JSON = "application/json"
HTML = "text/html"
CONFORMANCE = [
    "http://www.opengis.net/spec/ogcapi-features-1/1.0/conf/core",
    "http://www.opengis.net/spec/ogcapi-features-1/1.0/conf/geojson",
    "http://www.opengis.net/spec/ogcapi-features-1/1.0/conf/html",
    "http://www.opengis.net/spec/ogcapi-features-1/1.0/conf/oas30",
]
_FEATURE_ID_MAX_DIGITS = 18
MAX_ZOOM = 22


def _url(request: Request, path: str, params: dict[str, Any] | None = None) -> str:
    base = str(request.base_url).rstrip("/") + path
    return base + ("?" + urlencode(params) if params else "")


def _self_links(request: Request, path: str, html: bool, json_type: str = JSON) -> list[Link]:
    own = {k: v for k, v in request.query_params.items() if k != "f"}
    json_rel, html_rel = ("alternate", "self") if html else ("self", "alternate")
    as_json = Link(
        href=_url(request, path, {**own, "f": "json"}), rel=json_rel, type=json_type, title="JSON"
    )
    as_html = Link(
        href=_url(request, path, {**own, "f": "html"}), rel=html_rel, type=HTML, title="HTML"
    )
    return [as_html, as_json] if html else [as_json, as_html]


def _query(request: Request, settings: Settings, **kw: Any) -> service.Query:
    cutoff = service.cutoff_of(feed_state(request).clock(), settings.public_feed_delay_s)
    return service.Query(cutoff=cutoff, threshold=settings.mu_threshold, **kw)


def _answer(
    request: Request,
    session: Session,
    settings: Settings,
    query: service.Query,
    html: bool,
    build: Callable[[], Response],
) -> Response:
    etag = etag_for(service.data_version(session, query), request, html)
    headers = cache_headers(settings, etag)
    if not_modified(request, etag):
        return Response(status_code=304, headers=headers)
    response = build()
    response.headers.update(headers)
    return response


def _json(doc: dict[str, Any], media_type: str = JSON) -> Response:
    return JSONResponse(doc, media_type=media_type)


def _page(template: str, request: Request, settings: Settings, **kw: Any) -> Response:
    own = {k: v for k, v in request.query_params.items() if k != "f"}
    json_href = _url(request, request.url.path, {**own, "f": "json"})
    body = html_views.render(
        template, json_href=json_href, delay_s=settings.public_feed_delay_s, **kw
    )
    return HTMLResponse(body)


def _collection(name: str) -> FeedCollection:
    coll = COLLECTIONS.get(name)
    if coll is None:
        raise NotFoundError(f"no collection {name!r}; the feed has {', '.join(COLLECTIONS)}")
    return coll


# ---- landing page, conformance, API definition ---------------------------------------------


def landing_doc(request: Request, html: bool) -> dict[str, Any]:
    links = [
        *_self_links(request, PREFIX, html),
        Link(
            href=_url(request, f"{PREFIX}/api"),
            rel="service-desc",
            type=openapi.OPENAPI_MEDIA_TYPE,
            title="The API definition (OpenAPI 3.0)",
        ),
        Link(
            href=_url(request, f"{PREFIX}/conformance"),
            rel="conformance",
            type=JSON,
            title="Conformance classes",
        ),
        Link(
            href=_url(request, f"{PREFIX}/conformance"),
            rel="http://www.opengis.net/def/rel/ogc/1.0/conformance",
            type=JSON,
        ),
        Link(
            href=_url(request, f"{PREFIX}/collections"),
            rel="data",
            type=JSON,
            title="The collections",
        ),
        Link(
            href=_url(request, f"{PREFIX}/collections"),
            rel="http://www.opengis.net/def/rel/ogc/1.0/data",
            type=JSON,
        ),
        Link(href=_url(request, "/public"), rel="related", type=HTML, title="The public map"),
    ]
    doc = LandingPage(
        title="frictionmap road-condition feed",
        description="Road friction measured by the plow fleet: road conditions by road "
        "piece, slippery spots and their treatment, and the stretches treated by default. "
        "Delayed, and without anything about trucks, operators or runs.",
        links=links,
    )
    return doc.model_dump(mode="json", exclude_none=True)


@router.get(PREFIX)
@router.get(PREFIX + "/")
def landing(request: Request, _: Access, session: SessionDep, settings: SettingsDep) -> Response:
    check_known(request.query_params, PLAIN_PARAMS)
    html = wants_html(request.query_params, request.headers.get("accept"))
    doc = landing_doc(request, html)
    crumbs = [(PREFIX, "Feed")]
    return _answer(
        request,
        session,
        settings,
        _query(request, settings),
        html,
        lambda: (
            _page("landing.html", request, settings, title=doc["title"], doc=doc, crumbs=crumbs)
            if html
            else _json(doc)
        ),
    )


@router.get(PREFIX + "/conformance")
def conformance(
    request: Request, _: Access, session: SessionDep, settings: SettingsDep
) -> Response:
    check_known(request.query_params, PLAIN_PARAMS)
    html = wants_html(request.query_params, request.headers.get("accept"))
    doc = {
        **Conformance(conformsTo=CONFORMANCE).model_dump(),
        "links": [
            link.model_dump(exclude_none=True)
            for link in _self_links(request, PREFIX + "/conformance", html)
        ],
    }
    crumbs = [(PREFIX, "Feed"), (PREFIX + "/conformance", "Conformance")]
    return _answer(
        request,
        session,
        settings,
        _query(request, settings),
        html,
        lambda: (
            _page(
                "conformance.html",
                request,
                settings,
                title="Conformance classes",
                doc=doc,
                crumbs=crumbs,
            )
            if html
            else _json(doc)
        ),
    )


@router.get(PREFIX + "/api")
def api_definition(
    request: Request, _: Access, session: SessionDep, settings: SettingsDep
) -> Response:
    check_known(request.query_params, ())
    doc = openapi.build(str(request.base_url))
    return _answer(
        request,
        session,
        settings,
        _query(request, settings),
        False,
        lambda: _json(doc, openapi.OPENAPI_MEDIA_TYPE),
    )


# ---- collections ---------------------------------------------------------------------------


def collection_doc(
    request: Request, session: Session, coll: FeedCollection, query: service.Query, html: bool
) -> dict[str, Any]:
    bbox, interval = service.extent(session, coll, query)
    path = f"{PREFIX}/collections/{coll.id}"
    items = f"{path}/items"
    links = [
        *_self_links(request, path, html),
        Link(
            href=_url(request, items, {"f": "json"}),
            rel="items",
            type=openapi.GEOJSON,
            title="GeoJSON",
        ),
        Link(href=_url(request, items, {"f": "html"}), rel="items", type=HTML, title="HTML"),
    ]
    return {
        "id": coll.id,
        "title": coll.title,
        "description": coll.description,
        "links": [link.model_dump(exclude_none=True) for link in links],
        "extent": {
            **({"spatial": {"bbox": [bbox], "crs": CRS84}} if bbox else {}),
            **(
                {
                    "temporal": {
                        "interval": [interval],
                        "trs": "http://www.opengis.net/def/uom/ISO-8601/0/Gregorian",
                    }
                }
                if interval
                else {}
            ),
        },
        "itemType": "feature",
        "crs": [CRS84],
    }


@router.get(PREFIX + "/collections")
def collections(
    request: Request, _: Access, __: Fresh, session: SessionDep, settings: SettingsDep
) -> Response:
    check_known(request.query_params, PLAIN_PARAMS)
    html = wants_html(request.query_params, request.headers.get("accept"))
    query = _query(request, settings)

    def build() -> Response:
        doc = {
            "links": [
                link.model_dump(exclude_none=True)
                for link in _self_links(request, PREFIX + "/collections", html)
            ],
            "collections": [
                collection_doc(request, session, c, query, False) for c in COLLECTIONS.values()
            ],
        }
        if not html:
            return _json(doc)
        crumbs = [(PREFIX, "Feed"), (PREFIX + "/collections", "Collections")]
        return _page(
            "collections.html", request, settings, title="Collections", doc=doc, crumbs=crumbs
        )

    return _answer(request, session, settings, query, html, build)


@router.get(PREFIX + "/collections/{collection_id}")
def collection(
    request: Request,
    collection_id: str,
    _: Access,
    __: Fresh,
    session: SessionDep,
    settings: SettingsDep,
) -> Response:
    coll = _collection(collection_id)
    check_known(request.query_params, PLAIN_PARAMS)
    html = wants_html(request.query_params, request.headers.get("accept"))
    query = _query(request, settings)

    def build() -> Response:
        doc = collection_doc(request, session, coll, query, html)
        if not html:
            return _json(doc)
        crumbs = [
            (PREFIX, "Feed"),
            (PREFIX + "/collections", "Collections"),
            (f"{PREFIX}/collections/{coll.id}", coll.title),
        ]
        return _page(
            "collection.html",
            request,
            settings,
            title=coll.title,
            doc=doc,
            crumbs=crumbs,
            temporal=coll.temporal,
            legend=legend(settings.mu_threshold) if coll.id != "treatment_segments" else None,
        )

    return _answer(request, session, settings, query, html, build)


# ---- items ---------------------------------------------------------------------------------


def _page_links(
    request: Request,
    path: str,
    html: bool,
    offset: int,
    limit: int,
    returned: int,
    matched: int,
) -> list[Link]:
    media = HTML if html else openapi.GEOJSON
    fmt = "html" if html else "json"
    own = {k: v for k, v in request.query_params.items() if k not in ("f", "offset", "limit")}
    links = _self_links(request, path, html, openapi.GEOJSON)
    if offset + returned < matched:
        nxt = {**own, "limit": limit, "offset": offset + limit, "f": fmt}
        links.append(Link(href=_url(request, path, nxt), rel="next", type=media, title="next"))
    if offset > 0:
        prev = {**own, "limit": limit, "offset": max(0, offset - limit), "f": fmt}
        links.append(Link(href=_url(request, path, prev), rel="prev", type=media, title="previous"))
    links.append(Link(href=_url(request, path.rsplit("/", 1)[0]), rel="collection", type=JSON))
    return links


@router.get(PREFIX + "/collections/{collection_id}/items")
def items(
    request: Request,
    collection_id: str,
    _: Access,
    __: Fresh,
    session: SessionDep,
    settings: SettingsDep,
) -> Response:
    coll = _collection(collection_id)
    q = request.query_params
    check_known(q, ITEMS_PARAMS)
    html = wants_html(q, request.headers.get("accept"))
    limit = parse_int(q, "limit", DEFAULT_LIMIT, 1, MAX_LIMIT)
    offset = parse_int(q, "offset", 0, 0, MAX_OFFSET)
    query = _query(
        request,
        settings,
        boxes=parse_bbox(q.get("bbox")),
        interval=parse_datetime(q.get("datetime")),
        default_window=coll.default_window,
    )

    def build() -> Response:
        matched, features = service.features_page(session, coll, query, limit, offset)
        path = f"{PREFIX}/collections/{coll.id}/items"
        doc = {
            "type": "FeatureCollection",
            "features": features,
            "links": [
                link.model_dump(exclude_none=True)
                for link in _page_links(request, path, html, offset, limit, len(features), matched)
            ],
            "timeStamp": datetime.now(UTC).isoformat(timespec="seconds"),
            "numberMatched": matched,
            "numberReturned": len(features),
        }
        if not html:
            return _json(doc, openapi.GEOJSON)
        columns = list(features[0]["properties"]) if features else []
        window = (
            f"measured in the {DEFAULT_WINDOW.total_seconds() / 3600:g} h before "
            f"{query.cutoff:%Y-%m-%d %H:%M} UTC"
            if coll.default_window and query.interval is None
            else ""
        )
        crumbs = [
            (PREFIX, "Feed"),
            (PREFIX + "/collections", "Collections"),
            (f"{PREFIX}/collections/{coll.id}", coll.title),
            (path + "?f=html", "Items"),
        ]
        return _page(
            "items.html",
            request,
            settings,
            title=f"{coll.title}: items",
            doc=doc,
            crumbs=crumbs,
            columns=columns,
            collection_id=coll.id,
            window_text=window,
        )

    return _answer(request, session, settings, query, html, build)


def _feature_id(raw: str) -> int | None:
    if not (raw.isascii() and raw.isdigit()) or len(raw) > _FEATURE_ID_MAX_DIGITS:
        return None
    return int(raw)


@router.get(PREFIX + "/collections/{collection_id}/items/{feature_id}")
def item(
    request: Request,
    collection_id: str,
    feature_id: str,
    _: Access,
    __: Fresh,
    session: SessionDep,
    settings: SettingsDep,
) -> Response:
    coll = _collection(collection_id)
    check_known(request.query_params, PLAIN_PARAMS)
    html = wants_html(request.query_params, request.headers.get("accept"))
    fid = _feature_id(feature_id)
    query = _query(request, settings)
    missing = NotFoundError(f"{coll.id} has no feature {feature_id!r} (as of the feed's delay)")
    if fid is None:
        raise missing

    def build() -> Response:
        found = service.feature(session, coll, query, fid)
        if found is None:
            raise missing
        path = f"{PREFIX}/collections/{coll.id}/items/{fid}"
        found["links"] = [
            *(
                link.model_dump(exclude_none=True)
                for link in _self_links(request, path, html, openapi.GEOJSON)
            ),
            Link(
                href=_url(request, f"{PREFIX}/collections/{coll.id}"), rel="collection", type=JSON
            ).model_dump(exclude_none=True),
        ]
        if not html:
            return _json(found, openapi.GEOJSON)
        crumbs = [
            (PREFIX, "Feed"),
            (PREFIX + "/collections", "Collections"),
            (f"{PREFIX}/collections/{coll.id}", coll.title),
            (f"{PREFIX}/collections/{coll.id}/items?f=html", "Items"),
            (path + "?f=html", str(fid)),
        ]
        return _page(
            "item.html", request, settings, title=f"{coll.title}: {fid}", doc=found, crumbs=crumbs
        )

    return _answer(request, session, settings, query, html, build)


# ---- vector tile ---------------------------------------------------------------------------


def _tile_index(name: str, raw: str) -> int:
    if not (raw.isascii() and raw.isdigit()) or len(raw) > 8:
        raise BadRequestError(
            f"tile {name} {raw!r} is not a non-negative integer",
            [FieldProblem(field=name, message="not a non-negative integer", type="int_parsing")],
        )
    return int(raw)


@router.get(PREFIX + "/tiles/road_conditions/{z}/{x}/{y}.mvt")
def road_conditions_tile(
    request: Request,
    z: str,
    x: str,
    y: str,
    _: Access,
    __: Fresh,
    session: SessionDep,
    settings: SettingsDep,
) -> Response:
    zi, xi, yi = (_tile_index(n, v) for n, v in (("z", z), ("x", x), ("y", y)))
    if zi > MAX_ZOOM:
        raise BadRequestError(
            f"zoom {zi} is above {MAX_ZOOM}",
            [FieldProblem(field="z", message=f"must be <= {MAX_ZOOM}", type="less_than_equal")],
        )
    for name, v in (("x", xi), ("y", yi)):
        if v >= 1 << zi:
            raise BadRequestError(
                f"tile {name}={v} is outside zoom {zi} (0..{(1 << zi) - 1})",
                [FieldProblem(field=name, message="outside the zoom level", type="out_of_range")],
            )
    check_known(request.query_params, TILE_PARAMS)
    query = _query(
        request,
        settings,
        interval=parse_datetime(request.query_params.get("datetime")),
        default_window=True,
    )
    return _answer(
        request,
        session,
        settings,
        query,
        False,
        lambda: Response(
            service.road_conditions_tile(session, zi, xi, yi, query), media_type=openapi.MVT
        ),
    )


# ---- the public map page -------------------------------------------------------------------


@router.get("/public", response_class=HTMLResponse)
def public_page(request: Request, settings: SettingsDep) -> Response:
    """The one-page public map; reads only the feed. Without a public feed, users only."""
    if not settings.public_feed and page_user(request) is None:
        return RedirectResponse("/login?next=%2Fpublic", status_code=303)
    config = {
        "feed": PREFIX,
        "static": STATIC_PREFIX,
        "tile_url": settings.tile_url,
        "mu_classes": legend(settings.mu_threshold),
        "delay_s": settings.public_feed_delay_s,
        "delay_text": html_views.delay_text(settings.public_feed_delay_s),
        "window_h": DEFAULT_WINDOW.total_seconds() / 3600,
    }
    page = (WEB_DIR / "public.html").read_text(encoding="utf-8")
    payload = json.dumps(config).replace("<", "\\u003c")
    return HTMLResponse(
        page.replace("__FM_CONFIG__", payload), headers={"Cache-Control": "no-store"}
    )
