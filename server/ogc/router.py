"""Endpoints of the feed under /ogc, the road-conditions tile and the public map page.

Each endpoint: access and rate limit, the parameters it takes (400 for others), the data
version → ETag (304 when the client has it), then the document as JSON or HTML.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from typing import Any

from fastapi import APIRouter, Request, Response
from fastapi.responses import HTMLResponse, JSONResponse, RedirectResponse
from sqlalchemy.orm import Session

from domain.units import display_units
from server.deps import SessionDep, SettingsDep
from server.errors import BadRequestError, FieldProblem, NotFoundError
from server.ogc import documents as docs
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
from server.routers.maps import Fresh
from server.services.pages import page_user
from server.settings import Settings
from server.web_assets import STATIC_PREFIX, WEB_DIR

router = APIRouter(include_in_schema=False)

PREFIX = openapi.PREFIX
FEATURE_ID_MAX_DIGITS = 18
MAX_ZOOM = 22
GET_HEAD = ["GET", "HEAD"]
"""HEAD answers the headers of GET (uvicorn leaves the body out)"""
Crumbs = list[tuple[str, str]]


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
    """304 when the client's ETag is current, else ``build()``, with the caching headers."""
    etag = etag_for(service.data_version(session, query), request, html)
    headers = cache_headers(settings, etag)
    if not_modified(request, etag):
        return Response(status_code=304, headers=headers)
    response = build()
    response.headers.update(headers)
    return response


def _json(doc: dict[str, Any], media_type: str = docs.JSON) -> Response:
    return JSONResponse(doc, media_type=media_type)


def _page(
    template: str,
    request: Request,
    settings: Settings,
    title: str,
    doc: dict[str, Any],
    crumbs: Crumbs,
    **kw: Any,
) -> Response:
    json_href = docs.url(request, request.url.path, {**docs.own_params(request), "f": "json"})
    body = html_views.render(
        template,
        title=title,
        doc=doc,
        crumbs=[(PREFIX, "Feed"), *crumbs],
        json_href=json_href,
        delay_s=settings.public_feed_delay_s,
        **kw,
    )
    return HTMLResponse(body)


def _collection(name: str) -> FeedCollection:
    coll = COLLECTIONS.get(name)
    if coll is None:
        raise NotFoundError(f"no collection {name!r}; the feed has {', '.join(COLLECTIONS)}")
    return coll


def _html(request: Request, allowed: tuple[str, ...]) -> bool:
    check_known(request.query_params, allowed)
    return wants_html(request.query_params, request.headers.get("accept"))


_COLLECTIONS_CRUMB = (f"{PREFIX}/collections", "Collections")


def _crumbs(coll: FeedCollection) -> Crumbs:
    return [_COLLECTIONS_CRUMB, (f"{PREFIX}/collections/{coll.id}", coll.title)]


@router.api_route(PREFIX, methods=GET_HEAD)
@router.api_route(PREFIX + "/", methods=GET_HEAD)
def landing(request: Request, _: Access, session: SessionDep, settings: SettingsDep) -> Response:
    html = _html(request, PLAIN_PARAMS)
    doc = docs.dump(docs.landing(request, html))
    return _answer(
        request,
        session,
        settings,
        _query(request, settings),
        html,
        lambda: (
            _page("landing.html", request, settings, doc["title"], doc, []) if html else _json(doc)
        ),
    )


@router.api_route(PREFIX + "/conformance", methods=GET_HEAD)
def conformance(
    request: Request, _: Access, session: SessionDep, settings: SettingsDep
) -> Response:
    html = _html(request, PLAIN_PARAMS)
    doc = docs.dump(docs.conformance(request, html))
    crumbs = [(f"{PREFIX}/conformance", "Conformance")]
    return _answer(
        request,
        session,
        settings,
        _query(request, settings),
        html,
        lambda: (
            _page("conformance.html", request, settings, "Conformance classes", doc, crumbs)
            if html
            else _json(doc)
        ),
    )


@router.api_route(PREFIX + "/api", methods=GET_HEAD)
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


@router.api_route(PREFIX + "/collections", methods=GET_HEAD)
def collections(
    request: Request, _: Access, __: Fresh, session: SessionDep, settings: SettingsDep
) -> Response:
    html = _html(request, PLAIN_PARAMS)
    query = _query(request, settings)

    def build() -> Response:
        doc = docs.dump(docs.collections(request, session, query, html))
        if not html:
            return _json(doc)
        return _page(
            "collections.html", request, settings, "Collections", doc, [_COLLECTIONS_CRUMB]
        )

    return _answer(request, session, settings, query, html, build)


@router.api_route(PREFIX + "/collections/{collection_id}", methods=GET_HEAD)
def collection(
    request: Request,
    collection_id: str,
    _: Access,
    __: Fresh,
    session: SessionDep,
    settings: SettingsDep,
) -> Response:
    coll = _collection(collection_id)
    html = _html(request, PLAIN_PARAMS)
    query = _query(request, settings)

    def build() -> Response:
        doc = docs.dump(docs.collection(request, session, coll, query, html))
        if not html:
            return _json(doc)
        classes = legend(settings.mu_threshold) if coll.id != "treatment_segments" else None
        return _page(
            "collection.html",
            request,
            settings,
            coll.title,
            doc,
            _crumbs(coll),
            temporal=coll.temporal,
            legend=classes,
        )

    return _answer(request, session, settings, query, html, build)


@router.api_route(PREFIX + "/collections/{collection_id}/items", methods=GET_HEAD)
def items(
    request: Request,
    collection_id: str,
    _: Access,
    __: Fresh,
    session: SessionDep,
    settings: SettingsDep,
) -> Response:
    coll = _collection(collection_id)
    html = _html(request, ITEMS_PARAMS)
    q = request.query_params
    page = (
        parse_int(q, "offset", 0, 0, MAX_OFFSET),
        parse_int(q, "limit", DEFAULT_LIMIT, 1, MAX_LIMIT),
    )
    query = _query(
        request,
        settings,
        boxes=parse_bbox(q.get("bbox")),
        interval=parse_datetime(q.get("datetime")),
        default_window=coll.default_window,
    )

    def build() -> Response:
        now = feed_state(request).clock()
        doc = docs.dump(docs.feature_collection(request, session, coll, query, html, page, now))
        if not html:
            return _json(doc, openapi.GEOJSON)
        columns = list(doc["features"][0]["properties"]) if doc["features"] else []
        window = ""
        if coll.default_window and query.interval is None:
            hours = DEFAULT_WINDOW.total_seconds() / 3600
            window = f"measured in the {hours:g} h before {query.cutoff:%Y-%m-%d %H:%M} UTC"
        crumbs = [*_crumbs(coll), (f"{PREFIX}/collections/{coll.id}/items?f=html", "Items")]
        return _page(
            "items.html",
            request,
            settings,
            f"{coll.title}: items",
            doc,
            crumbs,
            columns=columns,
            collection_id=coll.id,
            window_text=window,
        )

    return _answer(request, session, settings, query, html, build)


def _feature_id(raw: str) -> int | None:
    if not (raw.isascii() and raw.isdigit()) or len(raw) > FEATURE_ID_MAX_DIGITS:
        return None
    return int(raw)


@router.api_route(PREFIX + "/collections/{collection_id}/items/{feature_id}", methods=GET_HEAD)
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
    html = _html(request, PLAIN_PARAMS)
    fid = _feature_id(feature_id)
    missing = NotFoundError(f"{coll.id} has no feature {feature_id!r} (as of the feed's delay)")
    if fid is None:
        raise missing
    query = _query(request, settings)

    def build() -> Response:
        found = docs.feature(request, session, coll, query, html, fid)
        if found is None:
            raise missing
        doc = docs.dump(found)
        if not html:
            return _json(doc, openapi.GEOJSON)
        crumbs = [
            *_crumbs(coll),
            (f"{PREFIX}/collections/{coll.id}/items?f=html", "Items"),
            (f"{PREFIX}/collections/{coll.id}/items/{fid}?f=html", str(fid)),
        ]
        return _page("item.html", request, settings, f"{coll.title}: {fid}", doc, crumbs)

    return _answer(request, session, settings, query, html, build)


def _tile_index(name: str, raw: str, high: int) -> int:
    value = int(raw) if raw.isascii() and raw.isdigit() and len(raw) <= 8 else -1
    if not 0 <= value <= high:
        raise BadRequestError(
            f"tile {name} {raw!r} is not an integer in 0..{high}",
            [FieldProblem(field=name, message=f"must be in 0..{high}", type="out_of_range")],
        )
    return value


@router.api_route(PREFIX + "/tiles/road_conditions/{z}/{x}/{y}.mvt", methods=GET_HEAD)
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
    zi = _tile_index("z", z, MAX_ZOOM)
    xi, yi = _tile_index("x", x, (1 << zi) - 1), _tile_index("y", y, (1 << zi) - 1)
    check_known(request.query_params, TILE_PARAMS)
    interval = parse_datetime(request.query_params.get("datetime"))
    query = _query(request, settings, interval=interval, default_window=True)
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
        "units": display_units(settings.units),
        "delay_s": settings.public_feed_delay_s,
        "delay_text": html_views.delay_text(settings.public_feed_delay_s),
        "window_h": DEFAULT_WINDOW.total_seconds() / 3600,
    }
    page = (WEB_DIR / "public.html").read_text(encoding="utf-8")
    payload = json.dumps(config).replace("<", "\\u003c")
    return HTMLResponse(
        page.replace("__FM_CONFIG__", payload), headers={"Cache-Control": "no-store"}
    )
