"""The feed's documents (OGC API - Features Part 1): landing page, conformance, collections,
feature pages and features, as pydantic models with their links.

Links are absolute (the request's scheme and host) and come in pairs: ``self`` in the
format answered and ``alternate`` in the other; pages add ``next`` and ``prev``.
"""

from __future__ import annotations

from datetime import UTC, datetime
from typing import Any
from urllib.parse import urlencode

from fastapi import Request
from sqlalchemy.orm import Session

from server.ogc import service
from server.ogc.collections import COLLECTIONS, FeedCollection
from server.ogc.openapi import GEOJSON, OPENAPI_MEDIA_TYPE, PREFIX
from server.ogc.schemas import (
    Collection,
    Collections,
    Conformance,
    Extent,
    Feature,
    FeatureCollection,
    LandingPage,
    Link,
    SpatialExtent,
    TemporalExtent,
)

JSON = "application/json"
HTML = "text/html"
CONFORMANCE = [
    "http://www.opengis.net/spec/ogcapi-features-1/1.0/conf/core",
    "http://www.opengis.net/spec/ogcapi-features-1/1.0/conf/geojson",
    "http://www.opengis.net/spec/ogcapi-features-1/1.0/conf/html",
    "http://www.opengis.net/spec/ogcapi-features-1/1.0/conf/oas30",
]


def url(request: Request, path: str, params: dict[str, Any] | None = None) -> str:
    base = str(request.base_url).rstrip("/") + path
    return base + ("?" + urlencode(params) if params else "")


def own_params(request: Request, *drop: str) -> dict[str, str]:
    """The request's query without ``f`` (and ``drop``), to build links from."""
    return {k: v for k, v in request.query_params.items() if k not in ("f", *drop)}


def self_links(request: Request, path: str, html: bool, json_type: str = JSON) -> list[Link]:
    own = own_params(request)
    json_rel, html_rel = ("alternate", "self") if html else ("self", "alternate")
    as_json = Link(
        href=url(request, path, {**own, "f": "json"}), rel=json_rel, type=json_type, title="JSON"
    )
    as_html = Link(
        href=url(request, path, {**own, "f": "html"}), rel=html_rel, type=HTML, title="HTML"
    )
    return [as_html, as_json] if html else [as_json, as_html]


def dump(
    model: LandingPage | Conformance | Collections | Collection | FeatureCollection | Feature,
) -> dict[str, Any]:
    out: dict[str, Any] = model.model_dump(mode="json", exclude_none=True)
    return out


def landing(request: Request, html: bool) -> LandingPage:
    conformance, data = f"{PREFIX}/conformance", f"{PREFIX}/collections"
    ogc_rel = "http://www.opengis.net/def/rel/ogc/1.0/"
    return LandingPage(
        title="frictionmap road-condition feed",
        description="Road friction measured by the plow fleet: road conditions by road "
        "piece, slippery spots and their treatment, and the stretches treated by default. "
        "Delayed, and without anything about trucks, operators or runs.",
        links=[
            *self_links(request, PREFIX, html),
            Link(
                href=url(request, f"{PREFIX}/api"),
                rel="service-desc",
                type=OPENAPI_MEDIA_TYPE,
                title="The API definition (OpenAPI 3.0)",
            ),
            Link(
                href=url(request, conformance),
                rel="conformance",
                type=JSON,
                title="Conformance classes",
            ),
            Link(href=url(request, conformance), rel=ogc_rel + "conformance", type=JSON),
            Link(href=url(request, data), rel="data", type=JSON, title="The collections"),
            Link(href=url(request, data), rel=ogc_rel + "data", type=JSON),
            Link(href=url(request, "/public"), rel="related", type=HTML, title="The public map"),
        ],
    )


def conformance(request: Request, html: bool) -> Conformance:
    return Conformance(
        conformsTo=CONFORMANCE, links=self_links(request, f"{PREFIX}/conformance", html)
    )


def collection(
    request: Request, session: Session, coll: FeedCollection, query: service.Query, html: bool
) -> Collection:
    bbox, interval = service.extent(session, coll, query)
    path = f"{PREFIX}/collections/{coll.id}"
    items = f"{path}/items"
    return Collection(
        id=coll.id,
        title=coll.title,
        description=coll.description,
        links=[
            *self_links(request, path, html),
            Link(
                href=url(request, items, {"f": "json"}), rel="items", type=GEOJSON, title="GeoJSON"
            ),
            Link(href=url(request, items, {"f": "html"}), rel="items", type=HTML, title="HTML"),
        ],
        extent=Extent(
            spatial=SpatialExtent(bbox=[bbox]) if bbox else None,
            temporal=TemporalExtent(interval=[interval]) if interval else None,
        ),
    )


def collections(
    request: Request, session: Session, query: service.Query, html: bool
) -> Collections:
    return Collections(
        links=self_links(request, f"{PREFIX}/collections", html),
        collections=[collection(request, session, c, query, False) for c in COLLECTIONS.values()],
    )


def _page_links(
    request: Request, path: str, html: bool, page: tuple[int, int], counts: tuple[int, int]
) -> list[Link]:
    (offset, limit), (returned, matched) = page, counts
    media, fmt = (HTML, "html") if html else (GEOJSON, "json")
    own = own_params(request, "offset", "limit")
    links = self_links(request, path, html, GEOJSON)
    if offset + returned < matched:
        nxt = {**own, "limit": limit, "offset": offset + limit, "f": fmt}
        links.append(Link(href=url(request, path, nxt), rel="next", type=media, title="next"))
    if offset > 0:
        prev = {**own, "limit": limit, "offset": max(0, offset - limit), "f": fmt}
        links.append(Link(href=url(request, path, prev), rel="prev", type=media, title="previous"))
    links.append(Link(href=url(request, path.rsplit("/", 1)[0]), rel="collection", type=JSON))
    return links


def feature_collection(
    request: Request,
    session: Session,
    coll: FeedCollection,
    query: service.Query,
    html: bool,
    page: tuple[int, int],
    now: datetime,
) -> FeatureCollection:
    """One page (``page`` is offset, limit) of the collection's features, made at ``now``."""
    offset, limit = page
    matched, features = service.features_page(session, coll, query, limit, offset)
    path = f"{PREFIX}/collections/{coll.id}/items"
    return FeatureCollection(
        features=[Feature.model_validate(f) for f in features],
        links=_page_links(request, path, html, page, (len(features), matched)),
        timeStamp=now.astimezone(UTC).isoformat(timespec="seconds"),
        numberMatched=matched,
        numberReturned=len(features),
    )


def feature(
    request: Request,
    session: Session,
    coll: FeedCollection,
    query: service.Query,
    html: bool,
    fid: int,
) -> Feature | None:
    found = service.feature(session, coll, query, fid)
    if found is None:
        return None
    path = f"{PREFIX}/collections/{coll.id}/items/{fid}"
    links = [
        *self_links(request, path, html, GEOJSON),
        Link(href=url(request, f"{PREFIX}/collections/{coll.id}"), rel="collection", type=JSON),
    ]
    return Feature.model_validate({**found, "links": links})
