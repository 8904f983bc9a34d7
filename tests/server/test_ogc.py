"""The public feed (issue 19): OGC API - Features under /ogc on seeded data, its delay,
its parameters, its errors, and what it must never show (truck identity)."""

from __future__ import annotations

import json
import re
from collections.abc import Iterator
from datetime import timedelta
from typing import Any

import pytest
import shapely
from fastapi.testclient import TestClient
from openapi_spec_validator import validate
from sqlalchemy import text
from sqlalchemy.orm import Session

from domain.display import mu_classes
from server.app import create_app
from server.models import Role
from server.ogc.collections import CLASS_COLORS, legend, mu_class_sql
from server.ogc.html import show
from server.ogc.params import ITEMS_PARAMS, MAX_LIMIT
from server.ogc.router import router as ogc_router
from server.services.rate_limit import RateLimiter
from server.settings import Settings
from tests.server.fleet import Accounts
from tests.server.map_seed import ORIGIN, lonlat_at
from tests.server.mvt import decode
from tests.server.ogc_seed import RUN_ID, RUN_S, TRUCK_ID0, Feed, seed_feed

ITEMS = "/ogc/collections/{}/items"
RC = ITEMS.format("road_conditions")
PIECES = 20
"""the 1 km route in 50 m pieces"""


def make_feed(settings: Settings, **update: Any) -> Iterator[Feed]:
    s = settings.model_copy(update={"public_feed": True, **update})
    app = create_app(s)
    with TestClient(app) as client:
        session = app.state.session_factory()
        try:
            feed = seed_feed(app, client, Accounts(session, s.secret_key))
            feed.all_visible()
            yield feed
        finally:
            session.close()


@pytest.fixture()
def feed(settings: Settings) -> Iterator[Feed]:
    yield from make_feed(settings)


def get(feed: Feed, path: str, **kw: Any) -> Any:
    r = feed.client.get(path, **kw)
    assert r.status_code == 200, r.text
    return r.json()


def iso(t: Any) -> str:
    return t.isoformat().replace("+00:00", "Z")


# ---- the documents --------------------------------------------------------------------------


def test_landing_page_links_the_api_conformance_and_collections(feed: Feed) -> None:
    doc = get(feed, "/ogc")
    rels = {link["rel"]: link for link in doc["links"]}
    assert rels["self"]["type"] == "application/json"
    assert rels["alternate"]["type"] == "text/html"
    assert rels["service-desc"]["href"].endswith("/ogc/api")
    assert rels["conformance"]["href"].endswith("/ogc/conformance")
    assert rels["data"]["href"].endswith("/ogc/collections")
    assert get(feed, "/ogc/") == doc  # the address OWSLib asks for


def test_conformance_declares_core_geojson_html_and_openapi(feed: Feed) -> None:
    classes = get(feed, "/ogc/conformance")["conformsTo"]
    base = "http://www.opengis.net/spec/ogcapi-features-1/1.0/conf/"
    assert set(classes) == {base + c for c in ("core", "geojson", "html", "oas30")}


def test_collections_describe_extent_crs_and_items_links(feed: Feed) -> None:
    doc = get(feed, "/ogc/collections")
    ids = [c["id"] for c in doc["collections"]]
    assert ids == ["road_conditions", "slippery_spots", "treatment_segments"]
    rc = doc["collections"][0]
    assert rc == get(feed, "/ogc/collections/road_conditions") | {"links": rc["links"]}
    w, s, e, n = rc["extent"]["spatial"]["bbox"][0]
    lon, lat = ORIGIN
    assert w <= lon <= e and s <= lat <= n and n - s > 0.008  # the 1 km route north
    start, end = rc["extent"]["temporal"]["interval"][0]
    assert start.startswith(iso(feed.t0)[:16])
    items = [x for x in rc["links"] if x["rel"] == "items"]
    assert {x["type"] for x in items} == {"application/geo+json", "text/html"}
    assert rc["itemType"] == "feature"
    assert end >= start
    segments = doc["collections"][2]["extent"]["temporal"]["interval"][0]
    assert segments[0] is not None and segments[1] is None  # in force, no end


def test_unknown_collection_and_feature_are_404(feed: Feed) -> None:
    for path in (
        "/ogc/collections/trucks",
        "/ogc/collections/trucks/items",
        RC + "/999999",
        RC + "/abc",
        RC + "/" + "9" * 30,
        RC + "/²",  # a digit to str.isdigit, not to int()
        ITEMS.format("slippery_spots") + "/-1",
    ):
        r = feed.client.get(path)
        assert r.status_code == 404, (path, r.text)
        assert r.headers["content-type"] == "application/problem+json"


# ---- items ----------------------------------------------------------------------------------


def road(feed: Feed, **params: Any) -> dict[str, Any]:
    doc: dict[str, Any] = get(feed, RC, params=params)
    return doc


def test_road_conditions_have_mu_class_time_and_treatment(feed: Feed) -> None:
    doc = road(feed, limit=MAX_LIMIT)
    assert doc["numberMatched"] == doc["numberReturned"] == PIECES
    by_seq = {f["properties"]["seq"]: f["properties"] for f in doc["features"]}
    assert by_seq[6]["mu_class"] == "ice"  # 300-350 m: the ice patch (μ 0.15)
    assert by_seq[0]["mu_class"] == by_seq[19]["mu_class"] == "good"  # μ 0.8
    assert not any(p["treated"] for p in by_seq.values())  # the applicator stayed off
    times = [p["measured_at"] for _, p in sorted(by_seq.items())]
    assert times == sorted(times)  # driven north, piece after piece
    assert times[0].startswith(iso(feed.t0)[:16])


def test_pages_follow_next_and_prev_links_over_every_feature(feed: Feed) -> None:
    page = road(feed, limit=7)
    seen, pages = [], 0
    while True:
        pages += 1
        assert page["numberMatched"] == PIECES
        assert page["numberReturned"] == len(page["features"]) <= 7
        seen += [f["id"] for f in page["features"]]
        links = {x["rel"]: x["href"] for x in page["links"]}
        assert ("prev" in links) == (pages > 1)
        if "next" not in links:
            break
        page = get(feed, links["next"])
    assert pages == 3 and len(seen) == len(set(seen)) == PIECES
    back = get(feed, links["prev"])
    assert [f["id"] for f in back["features"]] == seen[7:14]


def test_limit_above_the_maximum_is_served_as_the_maximum(feed: Feed) -> None:
    assert road(feed, limit=10**6)["numberReturned"] == PIECES
    assert road(feed)["numberReturned"] == PIECES  # the default (100) is above 20


@pytest.mark.parametrize(
    "params, field",
    [
        ({"limit": 0}, "limit"),
        ({"limit": "ten"}, "limit"),
        ({"offset": -1}, "offset"),
        ({"bbox": "1,2,3"}, "bbox"),
        ({"bbox": "a,b,c,d"}, "bbox"),
        ({"bbox": "-93,45,-92,44"}, "bbox"),  # south above north
        ({"bbox": "-200,44,-92,45"}, "bbox"),
        ({"bbox": "nan,44,-92,45"}, "bbox"),
        ({"datetime": "yesterday"}, "datetime"),
        ({"datetime": "2026-01-05T06:00:00"}, "datetime"),  # no time zone
        ({"datetime": "2026-01-06T00:00:00Z/2026-01-05T00:00:00Z"}, "datetime"),
        ({"datetime": "2026-01-05T00:00:00Z/../.."}, "datetime"),
        ({"datetime": "0001-01-01T00:00:00+14:00"}, "datetime"),  # before year 1 in UTC
        ({"datetime": "9999-12-31T23:59:59-14:00/.."}, "datetime"),
        ({"f": "xml"}, "f"),
        ({"truck_id": 1}, "truck_id"),  # unknown parameters are 400 (/req/core/query-param-unknown)
    ],
)
def test_bad_parameters_are_400_naming_the_parameter(
    feed: Feed, params: dict[str, Any], field: str
) -> None:
    r = feed.client.get(RC, params=params)
    assert r.status_code == 400, r.text
    assert r.json()["errors"][0]["field"] == field


def test_a_repeated_parameter_is_400(feed: Feed) -> None:
    r = feed.client.get(RC + "?limit=1&limit=2")
    assert r.status_code == 400 and "more than once" in r.text


def test_bbox_selects_the_pieces_it_intersects(feed: Feed) -> None:
    (w, e), (s, n) = lonlat_at([20.0, 180.0], [-30.0, 30.0])
    doc = road(feed, bbox=f"{w},{s},{e},{n}")
    assert sorted(f["properties"]["seq"] for f in doc["features"]) == [0, 1, 2, 3]
    assert doc["numberMatched"] == 4
    (w, e), (s, n) = lonlat_at([20.0, 180.0], [300.0, 400.0])  # east of the road
    assert road(feed, bbox=f"{w},{s},{e},{n}")["numberMatched"] == 0
    six = f"{w - 1},{s},-100,{e + 1},{n + 1},100"  # with heights: ignored
    assert road(feed, bbox=six)["numberMatched"] == PIECES
    assert road(feed, bbox="170,-10,-170,10")["numberMatched"] == 0  # across the antimeridian
    assert road(feed, bbox=f"170,{s},{e + 1},{n + 1}")["numberMatched"] == PIECES


def test_datetime_instants_and_intervals_open_or_closed(feed: Feed) -> None:
    t0, t1 = feed.t0, feed.t0 + timedelta(seconds=RUN_S)
    hour = timedelta(hours=1)
    assert road(feed, datetime=f"{iso(t0 - hour)}/{iso(t1 + hour)}")["numberMatched"] == PIECES
    assert road(feed, datetime=f"{iso(t0 - hour)}/{iso(t0 - hour / 2)}")["numberMatched"] == 0
    assert road(feed, datetime=f"../{iso(t0 - hour)}")["numberMatched"] == 0
    assert road(feed, datetime=f"{iso(t0 - hour)}/..")["numberMatched"] == PIECES
    assert road(feed, datetime="../..")["numberMatched"] == PIECES
    assert road(feed, datetime=f"{iso(t0 - hour)}/")["numberMatched"] == PIECES
    # 47.5 s into the run the truck is at 475 m: pieces 0-8 (to 450 m) were measured within
    # the interval; piece 9 is not yet whole (its measurements end after the interval)
    half = road(feed, datetime=f"{iso(t0)}/{iso(t0 + timedelta(seconds=47.5))}")
    assert sorted(f["properties"]["seq"] for f in half["features"]) == list(range(9))
    last = road(feed, limit=MAX_LIMIT)["features"][-1]["properties"]["measured_at"]
    assert road(feed, datetime=last)["numberMatched"] == 1  # an instant


def test_without_datetime_only_the_last_24_hours(feed: Feed) -> None:
    feed.at(feed.t0 + timedelta(hours=23))
    assert road(feed)["numberMatched"] == PIECES
    feed.at(feed.t0 + timedelta(hours=25))
    assert road(feed)["numberMatched"] == 0
    assert road(feed, datetime="../..")["numberMatched"] == PIECES  # history stays there
    piece = road(feed, datetime="../..")["features"][0]
    assert get(feed, f"{RC}/{piece['id']}")["properties"] == piece["properties"]


def test_a_feature_has_its_links_and_equals_the_listed_one(feed: Feed) -> None:
    listed = road(feed, limit=1)["features"][0]
    one = get(feed, f"{RC}/{listed['id']}")
    assert one["type"] == "Feature"
    assert {k: one[k] for k in ("type", "id", "geometry", "properties")} == listed
    assert {x["rel"] for x in one["links"]} == {"self", "alternate", "collection"}


def test_slippery_spot_has_place_severity_and_treatment(feed: Feed) -> None:
    doc = get(feed, ITEMS.format("slippery_spots"))
    assert doc["numberMatched"] == 1
    spot = doc["features"][0]
    props = spot["properties"]
    assert props["severity"] == "ice" and props["treatment"] == "not"
    assert props["length_m"] == pytest.approx(75.0, abs=2.0)
    line = shapely.geometry.shape(spot["geometry"])
    (lon0, lon1), (lat0, lat1) = lonlat_at([300.0, 375.0])
    assert line.bounds[1] == pytest.approx(lat0, abs=2e-5)
    assert line.bounds[3] == pytest.approx(lat1, abs=2e-5)
    one = get(feed, ITEMS.format("slippery_spots") + f"/{spot['id']}")
    assert one["properties"] == props


def test_only_segments_of_routes_trucks_drive_are_published(feed: Feed) -> None:
    doc = get(feed, ITEMS.format("treatment_segments"))
    assert [f["properties"]["kind"] for f in doc["features"]] == ["bridge"]
    props = doc["features"][0]["properties"]
    assert (props["start_m"], props["end_m"], props["route_id"]) == (100.0, 200.0, feed.route_id)


# ---- the delay ------------------------------------------------------------------------------


def test_nothing_newer_than_now_minus_the_delay_appears(feed: Feed) -> None:
    delay = timedelta(seconds=feed.delay_s)
    feed.at(feed.t0 + delay + timedelta(seconds=59))  # cutoff: t0
    assert road(feed)["numberMatched"] == 0
    assert get(feed, ITEMS.format("slippery_spots"))["numberMatched"] == 0
    assert feed.client.get(RC + "/1").status_code == 404
    feed.at(feed.t0 + delay + timedelta(seconds=61))  # cutoff: t0 + 60 s, the run at 600 m
    doc = road(feed)
    assert 0 < doc["numberMatched"] < PIECES
    cutoff = iso(feed.t0 + timedelta(seconds=60))
    assert all(f["properties"]["measured_at"] <= cutoff for f in doc["features"])
    assert get(feed, ITEMS.format("slippery_spots"))["numberMatched"] == 1  # 300-375 m, 30-38 s
    # segments made just now show once they are older than the delay
    assert get(feed, ITEMS.format("treatment_segments"))["numberMatched"] == 0
    feed.at(feed.created + delay + timedelta(minutes=2))
    assert get(feed, ITEMS.format("treatment_segments"))["numberMatched"] == 1


def test_the_delay_is_a_setting(settings: Settings) -> None:
    for feed in make_feed(settings, public_feed_delay_s=7200.0):
        feed.at(feed.t0 + timedelta(hours=1, minutes=30))
        assert road(feed)["numberMatched"] == 0
        feed.at(feed.t0 + timedelta(hours=2, minutes=5))
        assert road(feed)["numberMatched"] == PIECES
        html = feed.client.get("/ogc?f=html").text
        assert "older than 2 h" in html


# ---- formats --------------------------------------------------------------------------------


def test_html_by_f_or_by_accept_and_json_otherwise(feed: Feed) -> None:
    browser = "text/html,application/xhtml+xml,application/xml;q=0.9,*/*;q=0.8"
    for path in ("/ogc", "/ogc/conformance", "/ogc/collections", RC, RC + "/1"):
        r = feed.client.get(path, headers={"Accept": browser})
        assert r.headers["content-type"].startswith("text/html"), path
        assert "<script" not in r.text  # a strict CSP may forbid inline scripts
        assert feed.client.get(path, params={"f": "html"}).text == r.text
        r = feed.client.get(path, headers={"Accept": "*/*"})
        assert r.headers["content-type"] in ("application/json", "application/geo+json")
        r = feed.client.get(path, headers={"Accept": browser}, params={"f": "json"})
        assert r.headers["content-type"] in ("application/json", "application/geo+json")
    assert feed.client.get(RC).headers["content-type"] == "application/geo+json"


def test_items_html_lists_the_features_with_paging(feed: Feed) -> None:
    html = feed.client.get(RC, params={"f": "html", "limit": 5}).text
    assert "5 of 20 features" in html
    assert html.count('href="/ogc/collections/road_conditions/items/') == 5
    assert 'rel="next"' in html and "offset=5" in html
    html = feed.client.get(RC, params={"f": "html", "limit": 20}).text
    assert f'fill="{CLASS_COLORS["ice"]}"' in html  # the ice pieces carry the legend's colour
    first = road(feed, limit=1)["features"][0]["properties"]["measured_at"]
    shown = show(first)
    assert shown.endswith(" UTC") and len(shown) == 23 and shown in html  # UTC, to the second


# ---- what the feed never shows --------------------------------------------------------------

_FORBIDDEN_KEY = re.compile(r"truck|run|operator|user|driver|token", re.IGNORECASE)


def _keys(node: Any) -> Iterator[str]:
    if isinstance(node, dict):
        for k, v in node.items():
            yield k
            yield from _keys(v)
    elif isinstance(node, list):
        for v in node:
            yield from _keys(v)


def every_feed_response(feed: Feed) -> Iterator[tuple[str, bytes, str]]:
    paths = ["/ogc", "/ogc/conformance", "/ogc/api", "/ogc/collections", "/public"]
    for cid in ("road_conditions", "slippery_spots", "treatment_segments"):
        paths += [f"/ogc/collections/{cid}", ITEMS.format(cid) + "?limit=1000"]
        for f in get(feed, ITEMS.format(cid))["features"]:
            paths.append(ITEMS.format(cid) + f"/{f['id']}")
    x, y = tile_of(15)
    paths.append(f"/ogc/tiles/road_conditions/15/{x}/{y}.mvt")
    for path in paths:
        for fmt in ("json", "html"):
            as_is = path.endswith((".mvt", "/api")) or path == "/public"
            if fmt == "html" and as_is:
                continue
            sep = "&" if "?" in path else "?"
            url = path if as_is else f"{path}{sep}f={fmt}"
            r = feed.client.get(url)
            assert r.status_code == 200, (url, r.text)
            yield url, r.content, r.headers["content-type"]


def test_no_response_names_a_truck_or_identifies_one(feed: Feed) -> None:
    assert min(feed.truck_ids) >= TRUCK_ID0  # ids that appear in no response by chance
    secrets = [*feed.truck_names, *feed.truck_tokens, RUN_ID, *map(str, feed.truck_ids)]
    checked = 0
    for url, body, media in every_feed_response(feed):
        text = body.decode("utf-8", errors="replace").lower()
        for secret in secrets:
            assert secret.lower() not in text, (url, secret)
        if "json" in media and "openapi" not in media and not url.endswith("/api"):
            bad = [k for k in _keys(json.loads(body)) if _FORBIDDEN_KEY.search(k)]
            assert not bad, (url, bad)
        if url.endswith(".mvt"):
            layers = decode(body)
            keys = {k for f in layers["road_conditions"] for k in f if k != "_type"}
            assert keys == {"piece_id", "route_id", "mu_class", "measured_at", "treated"}
        checked += 1
    assert checked >= 40


# ---- the vector tile ------------------------------------------------------------------------


def tile_of(z: int) -> tuple[int, int]:
    import math

    lon, lat = ORIGIN
    n = 1 << z
    x = int((lon + 180) / 360 * n)
    y = int((1 - math.asinh(math.tan(math.radians(lat))) / math.pi) / 2 * n)
    return x, y


def test_road_conditions_tile_has_the_feeds_pieces_and_classes(feed: Feed) -> None:
    x, y = tile_of(14)
    r = feed.client.get(f"/ogc/tiles/road_conditions/14/{x}/{y}.mvt")
    assert (
        r.status_code == 200 and r.headers["content-type"] == "application/vnd.mapbox-vector-tile"
    )
    feats = decode(r.content)["road_conditions"]
    classes = {f["mu_class"] for f in feats}
    assert {"ice", "good"} <= classes and len(feats) <= PIECES
    feed.at(feed.t0 + timedelta(seconds=feed.delay_s + 30))  # the delay applies
    assert feed.client.get(f"/ogc/tiles/road_conditions/14/{x}/{y}.mvt").content == b""


@pytest.mark.parametrize("path", ["23/0/0", "a/0/0", "3/8/0", "3/0/8", "3/-1/0", "1/0/99999999999"])
def test_bad_tile_addresses_are_400(feed: Feed, path: str) -> None:
    r = feed.client.get(f"/ogc/tiles/road_conditions/{path}.mvt")
    assert r.status_code == 400, r.text


# ---- access, rate limit, caching ------------------------------------------------------------


def test_feed_off_is_for_signed_in_readers_only(settings: Settings) -> None:
    for feed in make_feed(settings, public_feed=False):
        for path in ("/ogc", "/ogc/collections", RC, RC + "/1", "/ogc/api"):
            assert feed.client.get(path).status_code == 401, path
        supervisor = feed.accounts.headers(Role.SUPERVISOR)
        assert feed.client.get(RC, headers=supervisor).status_code == 200
        truck = feed.accounts.headers(Role.TRUCK, feed.truck_names[0])
        assert feed.client.get(RC, headers=truck).status_code == 403
        r = feed.client.get("/public", follow_redirects=False)
        assert r.status_code == 303 and r.headers["location"].startswith("/login")


def test_public_map_page_is_anonymous_when_the_feed_is_on(feed: Feed) -> None:
    r = feed.client.get("/public")
    assert r.status_code == 200 and 'src="/static/js/public.js"' in r.text
    assert "<script>" not in r.text  # no inline scripts


def test_rate_limited_per_address_with_retry_after(feed: Feed) -> None:
    now = [0.0]
    feed.app.state.ogc.limiter = RateLimiter(3, 60.0, clock=lambda: now[0])
    for _ in range(3):
        assert feed.client.get("/ogc").status_code == 200
    r = feed.client.get(RC)
    assert r.status_code == 429 and r.headers["retry-after"] == "60"
    now[0] = 30.0
    assert feed.client.get(RC).headers["retry-after"] == "30"
    now[0] = 60.5
    assert feed.client.get(RC).status_code == 200


def test_etag_gives_304_until_the_data_or_the_cutoff_changes(feed: Feed) -> None:
    first = feed.client.get(RC)
    etag = first.headers["etag"]
    assert first.headers["cache-control"].startswith("public")
    assert first.headers["access-control-allow-origin"] == "*"  # a public feed, for any site
    again = feed.client.get(RC, headers={"If-None-Match": etag})
    assert again.status_code == 304 and again.content == b""
    other = feed.client.get(RC, params={"limit": 3}, headers={"If-None-Match": etag})
    assert other.status_code == 200  # another query, another tag
    html = feed.client.get(RC, params={"f": "html"}, headers={"If-None-Match": etag})
    assert html.status_code == 200  # another format, another tag
    # a late upload of old data changes what the feed shows: a new tag
    from tests.server.map_seed import RunPlan, upload_run

    token = feed.truck_tokens[1]
    start = feed.t0 + timedelta(minutes=5)
    upload_run(
        feed.client,
        {"Authorization": f"Bearer {token}"},
        RunPlan(start=start, mu_at=[]),
        "late-run",
    )
    changed = feed.client.get(RC, headers={"If-None-Match": etag})
    assert changed.status_code == 200 and changed.headers["etag"] != etag
    ice = [f for f in changed.json()["features"] if f["properties"]["mu_class"] == "ice"]
    assert not ice  # the later run measured the patch at μ 0.8
    etag = changed.headers["etag"]
    assert feed.client.get(RC, headers={"If-None-Match": etag}).status_code == 304
    feed.at(feed.app.state.ogc.clock() + timedelta(minutes=5))  # the cutoff moved
    assert feed.client.get(RC, headers={"If-None-Match": etag}).status_code == 200


# ---- the OpenAPI class ----------------------------------------------------------------------


def test_api_is_a_valid_openapi_3_0_document_of_every_ogc_path(feed: Feed) -> None:
    r = feed.client.get("/ogc/api")
    assert r.headers["content-type"] == "application/vnd.oai.openapi+json;version=3.0"
    doc = r.json()
    validate(doc)  # raises on an invalid OpenAPI document
    assert doc["openapi"].startswith("3.0")
    served = {
        route.path.rstrip("/")
        .replace("{collection_id}", "{collectionId}")
        .replace("{feature_id}", "{featureId}")
        for route in ogc_router.routes
        if getattr(route, "path", "").startswith("/ogc")
    }
    assert len(served) == 8
    assert served == set(doc["paths"])
    items = doc["paths"]["/ogc/collections/{collectionId}/items"]["get"]["parameters"]
    assert [p["name"] for p in items if p["in"] == "query"] == list(ITEMS_PARAMS)
    schema = doc["paths"]["/ogc/collections/{collectionId}"]["get"]["parameters"][0]["schema"]
    assert schema["enum"] == ["road_conditions", "slippery_spots", "treatment_segments"]


def test_the_ogc_routes_stay_out_of_the_main_schema(feed: Feed) -> None:
    main = get(feed, "/openapi.json")
    assert not [p for p in main["paths"] if p.startswith(("/ogc", "/public"))]


# ---- one definition of the μ classes --------------------------------------------------------


def test_mu_classes_are_the_supervisor_maps_legend(session: Session) -> None:
    """The feed names μ as the supervisor map's legend does (domain/display.py): 0.4-0.6
    is reduced grip, not "wet" (the report: wet asphalt reads like dry)."""
    thr = 0.4
    assert legend(thr) == [
        {k: c[k] for k in ("key", "label", "min_mu", "color")} for c in mu_classes(thr)
    ]
    sql = text(f"SELECT {mu_class_sql('CAST(:mu AS float8)')}")
    got = {
        mu: session.execute(sql, {"mu": mu, "thr": thr}).scalar()
        for mu in (0.85, 0.6, 0.5, 0.4, 0.39, 0.2, 0.1)
    }
    assert got == {
        0.85: "good",
        0.6: "good",
        0.5: "reduced",
        0.4: "reduced",
        0.39: "slippery",
        0.2: "slippery",
        0.1: "ice",
    }
    assert session.execute(sql, {"mu": 0.45, "thr": 0.5}).scalar() == "slippery"  # the setting


def test_feed_settings_come_from_the_environment(monkeypatch: pytest.MonkeyPatch) -> None:
    for name in ("FRICTIONMAP_PUBLIC_FEED", "FRICTIONMAP_PUBLIC_FEED_DELAY_S"):
        monkeypatch.delenv(name, raising=False)
    assert Settings().public_feed is False  # off unless asked for
    assert Settings().public_feed_delay_s == 1800.0
    monkeypatch.setenv("FRICTIONMAP_PUBLIC_FEED", "on")
    monkeypatch.setenv("FRICTIONMAP_PUBLIC_FEED_DELAY_S", "600")
    assert Settings().public_feed is True and Settings().public_feed_delay_s == 600.0
    monkeypatch.setenv("FRICTIONMAP_PUBLIC_FEED_DELAY_S", "-1")
    with pytest.raises(ValueError):
        Settings()
