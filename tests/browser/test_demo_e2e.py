"""End to end: the demo stack started natively (shortened, two trucks), checked through the
API and in Chromium, then stopped with Ctrl-C leaving no process behind."""

from __future__ import annotations

import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx
import pytest
from playwright.sync_api import Browser, expect

from tests.browser.conftest import LiveServer, open_guarded_page

pytestmark = [pytest.mark.browser, pytest.mark.slow]

TRUCKS = ("plow-102", "plow-104")  # the demo's first two trucks: both reach ice within ~70 s
WAIT_S = 180.0


def _distinct_free_ports(n: int, *, consecutive_last: int) -> list[int]:
    """``n`` different free loopback ports; the last one starts a free run of
    ``consecutive_last`` ports (the trucks' cab screens take base, base+1, ...).

    Every socket stays bound until all are chosen, so the kernel cannot hand the same
    port out twice (a truck whose screen port collided with the database's would never
    report)."""
    held: list[socket.socket] = []
    try:
        while len(held) < n - 1:
            s = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
            s.bind(("127.0.0.1", 0))
            held.append(s)
        for base in range(20_000, 30_000, consecutive_last):
            block = []
            try:
                for port in range(base, base + consecutive_last):
                    s = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
                    block.append(s)
                    s.bind(("127.0.0.1", port))
            except OSError:
                for s in block:
                    s.close()
                continue
            held.extend(block)
            break
        ports = [int(s.getsockname()[1]) for s in held]
        return ports[:n]
    finally:
        for s in held:
            s.close()


def _diagnostics(data_dir: Path) -> str:
    """The demo's output and the end of each truck's agent log, for a failure message."""
    parts = []
    for path in [data_dir / "demo.out", *sorted(data_dir.rglob("agent.log"))]:
        if path.exists():
            tail = "\n".join(path.read_text(errors="replace").splitlines()[-15:])
            parts.append(f"--- {path.relative_to(data_dir)}\n{tail}")
    return "\n".join(parts)


def _processes_mentioning(text: str) -> list[str]:
    out = subprocess.run(["ps", "-eo", "pid=,args="], capture_output=True, text=True).stdout
    return [line for line in out.splitlines() if text in line and "ps -eo" not in line]


@pytest.fixture(scope="module")
def demo() -> Iterator[tuple[str, subprocess.Popen[bytes], Path]]:
    data_dir = Path(tempfile.mkdtemp(prefix="fm-demo-"))
    os.chmod(data_dir, 0o755)  # the embedded cluster runs as the postgres user
    port, db_port, screen_port = _distinct_free_ports(3, consecutive_last=len(TRUCKS))
    env = {k: v for k, v in os.environ.items() if k not in ("DATABASE_URL", "TEST_DATABASE_URL")}
    env |= {"FRICTIONMAP_DATA_DIR": str(data_dir), "FRICTIONMAP_LOCAL_DB_PORT": str(db_port)}
    script = Path(sys.executable).with_name("frictionmap")
    log = (data_dir / "demo.out").open("wb")
    proc = subprocess.Popen(
        [
            str(script),
            "demo",
            "--trucks",
            "2",
            "--port",
            str(port),
            "--screen-port",
            str(screen_port),
            "--duration-s",
            str(WAIT_S + 120),
        ],
        env=env,
        stdout=log,
        stderr=subprocess.STDOUT,
        start_new_session=True,
    )
    try:
        yield f"http://127.0.0.1:{port}", proc, data_dir
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
        for line in _processes_mentioning(str(data_dir)):
            os.kill(int(line.split()[0]), signal.SIGKILL)
        log.close()
        shutil.rmtree(data_dir, ignore_errors=True)


def _supervisor(base: str) -> httpx.Client:
    client = httpx.Client(base_url=base, timeout=10)
    r = client.post(
        "/api/v1/auth/login", json={"username": "supervisor", "password": "demo-supervisor"}
    )
    assert r.status_code == 200, r.text
    return client


def _wait_for(base: str, proc: subprocess.Popen[bytes], data_dir: Path) -> dict[str, Any]:
    """Poll the API until every truck reported and an untreated spot exists."""
    deadline = time.monotonic() + WAIT_S
    client: httpx.Client | None = None
    state: dict[str, Any] = {}
    while time.monotonic() < deadline:
        assert proc.poll() is None, (data_dir / "demo.out").read_text()
        try:
            client = client or _supervisor(base)
            trucks = client.get("/api/v1/trucks").json()
            spots = client.get("/api/v1/maps/spots", params={"untreated": "true"}).json()
        except (httpx.HTTPError, AssertionError):
            time.sleep(2)
            continue
        items = trucks["items"] if isinstance(trucks, dict) else trucks
        state = {
            "reported": {t["name"] for t in items if t["state"]["position"] is not None},
            "spots": spots["features"],
        }
        if set(TRUCKS) <= state["reported"] and state["spots"]:
            return state
        time.sleep(3)
    summary = {"reported": state.get("reported"), "spots": len(state.get("spots", []))}
    raise AssertionError(
        f"demo data did not arrive in {WAIT_S:.0f} s: {summary}\n{_diagnostics(data_dir)}"
    )


def test_demo_stack_end_to_end(
    demo: tuple[str, subprocess.Popen[bytes], Path], browser: Browser
) -> None:
    base, proc, data_dir = demo
    state = _wait_for(base, proc, data_dir)
    assert set(TRUCKS) <= state["reported"]
    spot = state["spots"][0]["properties"]
    assert spot["treatment"] in ("partly", "not")
    assert spot["untreated_m"] > 0

    page, guard = open_guarded_page(browser, LiveServer(None, base, ""))  # type: ignore[arg-type]
    r = page.request.post(
        base + "/api/v1/auth/login", data={"username": "supervisor", "password": "demo-supervisor"}
    )
    assert r.ok
    page.goto(base + "/map")
    expect(page.locator("body")).to_have_attribute("data-ready", "true", timeout=30_000)
    summary = page.evaluate("window.fm.summary()")
    assert summary["pieces"] > 0
    assert len(set(summary["piece_colors"]) - {"#888888"}) >= 1  # pieces coloured by μ
    assert summary["trucks"] >= len(TRUCKS)
    expect(page.locator("#spots li").first).to_be_visible()
    guard.check()
    page.context.close()

    # Ctrl-C: the demo stops its trucks, the server and the embedded database
    os.killpg(proc.pid, signal.SIGINT)
    assert proc.wait(60) == 0
    time.sleep(1)
    assert _processes_mentioning(str(data_dir)) == []
    assert not (data_dir / "postgres" / "pgdata" / "postmaster.pid").exists()
