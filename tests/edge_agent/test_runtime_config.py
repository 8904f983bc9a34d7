"""truck.toml validation, the route package's ETag cache and its zones ahead of the wheel."""

from __future__ import annotations

import contextlib
import json
import threading
from collections.abc import Iterator
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path

import httpx
import numpy as np
import pytest

from domain.vocabulary import ApplicatorReason
from edge_agent.runtime.config import ConfigError, load_config
from edge_agent.runtime.route import (
    RoutePackageError,
    RoutePackageStore,
    ZoneTracker,
    parse_package,
)
from tests.edge_agent.test_runtime_data import package, position

REPO = Path(__file__).resolve().parents[2]


def test_example_config_loads_and_paths_are_relative_to_it() -> None:
    cfg = load_config(REPO / "examples" / "truck.toml")
    assert cfg.truck.id and cfg.sensors.source == "sim"
    assert cfg.sensors.scenario is not None and cfg.sensors.scenario.resolve().is_file()
    assert cfg.storage.dir == Path("~/.local/share/frictionmap/agent").expanduser()


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ('[truck]\nid = "p"\n', "sensors: Field required"),
        ('[truck]\nid = "p"\n[sensors]\nsource = "serial"\n', "sensors.port"),
        (
            '[truck]\nid = "p"\nwheel_to_applicator_m = -1\n[sensors]\nsource = "replay"\n'
            'run_dir = "r"\n',
            "truck.wheel_to_applicator_m",
        ),
        (
            '[truck]\nid = "p"\ncolour = "red"\n[sensors]\nsource = "replay"\nrun_dir = "r"\n',
            "truck.colour",
        ),
        ("[truck\n", "not valid TOML"),
    ],
)
def test_bad_config_names_file_and_key(tmp_path: Path, text: str, message: str) -> None:
    path = tmp_path / "truck.toml"
    path.write_text(text)
    with pytest.raises(ConfigError, match="truck.toml") as err:
        load_config(path)
    assert message in str(err.value)


def test_relative_paths_are_relative_to_the_config(tmp_path: Path) -> None:
    path = tmp_path / "truck.toml"
    path.write_text('[truck]\nid = "p"\n[sensors]\nsource = "replay"\nrun_dir = "r"\n')
    cfg = load_config(path)
    assert cfg.sensors.run_dir == tmp_path / "r" and cfg.storage.dir == tmp_path / "truck-data"


def test_missing_config_file_is_a_clear_error(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="cannot read"):
        load_config(tmp_path / "nope.toml")


@pytest.fixture()
def package_server() -> Iterator[tuple[str, list[dict[str, str]]]]:
    body = json.dumps(package(segments=[(150.0, 180.0)])).encode()
    seen: list[dict[str, str]] = []

    class Handler(BaseHTTPRequestHandler):
        def do_GET(self) -> None:  # noqa: N802
            seen.append(dict(self.headers))
            if self.headers.get("If-None-Match") == '"v3"':
                self.send_response(304)
                self.end_headers()
                return
            self.send_response(200)
            self.send_header("ETag", '"v3"')
            self.send_header("Content-Type", "application/json")
            self.send_header("Content-Length", str(len(body)))
            self.end_headers()
            with contextlib.suppress(BrokenPipeError):
                self.wfile.write(body)

        def log_message(self, *args: object) -> None:
            pass

    httpd = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
    threading.Thread(target=httpd.serve_forever, args=(0.02,), daemon=True).start()
    yield f"http://127.0.0.1:{httpd.server_address[1]}/pkg", seen
    httpd.shutdown()
    httpd.server_close()


def test_route_package_etag_cache_and_offline_use(
    tmp_path: Path, package_server: tuple[str, list[dict[str, str]]]
) -> None:
    url, seen = package_server
    store = RoutePackageStore(tmp_path / "packages")
    assert store.cached() is None
    with httpx.Client() as client:
        first = store.refresh(client, url, "tok")
        assert first is not None and first.version == 3 and "downloaded" in store.status
        again = store.refresh(client, url, "tok")
        assert again is not None and again.version == 3 and store.status == "up to date"
        assert "If-None-Match" not in seen[0] and seen[1]["If-None-Match"] == '"v3"'
        assert seen[0]["Authorization"] == "Bearer tok"
        offline = RoutePackageStore(tmp_path / "packages").refresh(
            client, "http://127.0.0.1:9/pkg", "tok"
        )
    assert offline is not None and offline.routes[0].segments[0].start_m == 150.0


def test_bad_package_names_the_field() -> None:
    raw = package(segments=[(150.0, 180.0)])
    raw["routes"][0]["segments"][0]["kind"] = "pothole"
    with pytest.raises(RoutePackageError, match=r"routes\[0\]\.segments\[0\]\.kind"):
        parse_package(raw)
    del raw["routes"][0]["geometry"]
    with pytest.raises(RoutePackageError, match=r"routes\[0\]\.geometry is missing"):
        parse_package(raw)


def test_zones_ahead_in_both_directions() -> None:
    tracker = ZoneTracker(parse_package(package(segments=[(150.0, 180.0)])), ahead_m=400.0)
    lat, lon = position(100.0)
    [zone] = tracker.zones(1000.0, lat, lon, course_deg=0.0)  # northbound, odometer at 1000
    assert zone.reason is ApplicatorReason.GIS
    np.testing.assert_allclose([zone.start_m, zone.end_m], [1050.0, 1080.0], atol=0.5)
    lat, lon = position(300.0)
    [back] = tracker.zones(0.0, lat, lon, course_deg=180.0)  # southbound from 300 m
    np.testing.assert_allclose([back.start_m, back.end_m], [120.0, 150.0], atol=0.5)
    far_lat, far_lon = position(100.0)
    assert tracker.zones(0.0, far_lat, far_lon + 0.01, 0.0) == []  # 790 m off the route
