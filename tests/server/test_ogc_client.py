"""A real OGC API - Features client (OWSLib) against the feed served by uvicorn, and each
conformance class the feed declares checked against what it actually serves."""

from __future__ import annotations

import socket
import threading
import time
from collections.abc import Iterator
from typing import Any
from urllib.parse import parse_qsl, urlencode, urljoin, urlsplit, urlunsplit

import httpx
import lxml.html
import pytest
import shapely
import uvicorn
from fastapi.testclient import TestClient
from openapi_spec_validator import validate
from owslib.ogcapi.features import Features

from server.app import create_app
from server.settings import Settings
from tests.server.fleet import Accounts
from tests.server.ogc_seed import Feed, seed_feed

BASE = "http://www.opengis.net/spec/ogcapi-features-1/1.0/conf/"
COLLECTIONS = ["road_conditions", "slippery_spots", "treatment_segments"]


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@pytest.fixture()
def served(settings: Settings) -> Iterator[tuple[str, Feed]]:
    """The seeded app on a local port (uvicorn in a thread); yields its base URL."""
    app = create_app(settings.model_copy(update={"public_feed": True}))
    session = app.state.session_factory()
    feed = seed_feed(app, TestClient(app), Accounts(session, "test-secret"))
    feed.all_visible()
    port = _free_port()
    server = uvicorn.Server(
        uvicorn.Config(app, host="127.0.0.1", port=port, log_level="warning", lifespan="on")
    )
    thread = threading.Thread(target=server.run, name="ogc-uvicorn", daemon=True)
    thread.start()
    deadline = time.monotonic() + 20
    while not server.started:
        assert thread.is_alive() and time.monotonic() < deadline, "uvicorn did not start"
        time.sleep(0.02)
    try:
        yield f"http://127.0.0.1:{port}", feed
    finally:
        server.should_exit = True
        thread.join(timeout=10)
        session.close()


def test_owslib_reads_collections_and_items(served: tuple[str, Feed]) -> None:
    base, _ = served
    api = Features(f"{base}/ogc")
    assert set(api.conformance()["conformsTo"]) >= {BASE + "core", BASE + "geojson"}
    assert api.feature_collections() == COLLECTIONS
    meta = api.collection("road_conditions")
    assert meta["id"] == "road_conditions" and meta["extent"]["spatial"]["bbox"]
    page = api.collection_items("road_conditions", limit=5)
    assert page["numberReturned"] == 5 and page["numberMatched"] == 20
    rest = api.collection_items("road_conditions", limit=100, offset=5)
    ids = [f["id"] for f in page["features"] + rest["features"]]
    assert len(set(ids)) == 20
    w, s, e, n = meta["extent"]["spatial"]["bbox"][0]
    boxed = api.collection_items("road_conditions", bbox=[w, s, e, s + (n - s) / 2], limit=100)
    assert 0 < boxed["numberMatched"] < 20
    dated = api.collection_items("road_conditions", datetime_="../2000-01-01T00:00:00Z")
    assert dated["numberMatched"] == 0
    one = api.collection_item("road_conditions", str(ids[0]))
    assert one["id"] == ids[0] and one["properties"]["mu_class"] in {"good", "ice"}
    spots = api.collection_items("slippery_spots")
    assert [f["properties"]["severity"] for f in spots["features"]] == ["ice"]
    with pytest.raises(RuntimeError):  # OWSLib's answer to a 404
        api.collection_item("road_conditions", "999999")


def _check_geojson_feature(feature: dict[str, Any]) -> None:
    assert feature["type"] == "Feature"
    assert isinstance(feature["id"], int | str)
    assert isinstance(feature["properties"], dict)
    geom = shapely.geometry.shape(feature["geometry"])  # raises on a malformed geometry
    assert geom.is_valid and not geom.is_empty
    w, s, e, n = geom.bounds
    assert -180 <= w <= e <= 180 and -90 <= s <= n <= 90  # CRS84: longitude first


def test_geojson_class_items_are_valid_feature_collections(served: tuple[str, Feed]) -> None:
    base, _ = served
    for cid in COLLECTIONS:
        r = httpx.get(f"{base}/ogc/collections/{cid}/items", params={"f": "json"})
        assert r.headers["content-type"] == "application/geo+json"
        doc = r.json()
        assert doc["type"] == "FeatureCollection" and doc["features"], cid
        assert doc["numberReturned"] == len(doc["features"])
        for f in doc["features"]:
            _check_geojson_feature(f)
        one = httpx.get(f"{base}/ogc/collections/{cid}/items/{doc['features'][0]['id']}")
        assert one.headers["content-type"] == "application/geo+json"
        _check_geojson_feature(one.json())


def _without_f(base: str, href: str) -> str:
    """``href`` made absolute, without the ``f`` parameter, its query sorted."""
    parts = urlsplit(urljoin(base + "/", href))
    query = sorted((k, v) for k, v in parse_qsl(parts.query) if k != "f")
    return urlunsplit((parts.scheme, parts.netloc, parts.path, urlencode(query), ""))


def test_html_class_every_resource_as_html_with_its_links(served: tuple[str, Feed]) -> None:
    """/req/html/content: each resource as HTML, with every link of its JSON as an <a>."""
    base, _ = served
    pages = ["/ogc", "/ogc/conformance", "/ogc/collections"]
    for cid in COLLECTIONS:
        pages += [f"/ogc/collections/{cid}", f"/ogc/collections/{cid}/items?limit=5"]
        pages.append(f"/ogc/collections/{cid}/items/1")
    seen_links: set[str] = set()
    with httpx.Client(base_url=base, headers={"Accept": "text/html"}) as client:
        for path in pages:
            r = client.get(path)
            assert r.status_code == 200 and r.headers["content-type"].startswith("text/html")
            tree = lxml.html.fromstring(r.text)
            assert tree.findtext(".//title") and tree.findtext(".//h1")
            anchors = {_without_f(base, h) for h in tree.xpath("//body//a/@href")}
            doc = client.get(path, headers={"Accept": "application/json"}).json()
            json_links = [x["href"] for x in doc.get("links", [])]
            for c in doc.get("collections", []):
                json_links += [x["href"] for x in c["links"]]
            assert json_links and {_without_f(base, h) for h in json_links} <= anchors, path
            seen_links |= {h for h in anchors if urlsplit(h).path.startswith("/ogc")}
        for href in sorted(seen_links):
            assert client.get(href).status_code == 200, href


def test_oas30_class_the_definition_is_valid_and_describes_what_answers(
    served: tuple[str, Feed],
) -> None:
    base, _ = served
    doc = Features(f"{base}/ogc").api()  # found through the landing page's service-desc link
    validate(doc)
    assert doc["openapi"].startswith("3.0.")
    with httpx.Client(base_url=doc["servers"][0]["url"]) as client:
        for path in doc["paths"]:
            url = (
                path.replace("{collectionId}", "road_conditions")
                .replace("{featureId}", "1")
                .replace("{z}/{x}/{y}", "0/0/0")
            )
            r = client.get(url)
            assert r.status_code == 200, (url, r.text)
            declared = doc["paths"][path]["get"]["responses"]["200"]["content"]
            assert r.headers["content-type"].split(";")[0] in {m.split(";")[0] for m in declared}
            assert "head" in doc["paths"][path] and client.head(url).status_code == 200


def test_head_answers_the_headers_of_get_without_a_body(served: tuple[str, Feed]) -> None:
    base, _ = served
    for path in ("/ogc", "/ogc/collections", "/ogc/collections/road_conditions/items"):
        got = httpx.get(base + path)
        head = httpx.head(base + path)
        assert head.status_code == 200 and head.content == b""
        assert head.headers["etag"] == got.headers["etag"]
        assert head.headers["content-type"] == got.headers["content-type"]
        again = httpx.head(base + path, headers={"If-None-Match": got.headers["etag"]})
        assert again.status_code == 304
