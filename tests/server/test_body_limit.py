"""Every endpoint bounds the body it reads: 413 before authentication and before parsing.

The 300 MB bodies go to a real uvicorn over a real socket, sent in chunks only while the
server keeps reading, so the test sees how much it actually took in.
"""

from __future__ import annotations

import json
import select
import socket
from collections.abc import Iterator
from urllib.parse import urlsplit

import pytest
from fastapi.testclient import TestClient

from server.models import Role
from server.settings import Settings
from tests.browser.conftest import LiveServer, run_live_server
from tests.server.fleet import Accounts

MiB = 1024 * 1024
CHUNK = 64 * 1024
HUGE = 300 * MiB
SOCKET_SLACK = 16 * MiB
"""Kernel socket buffers on loopback hold this much of what we "sent" but nobody read."""


@pytest.fixture()
def live(settings: Settings) -> Iterator[LiveServer]:
    yield from run_live_server(settings)


def stream_post(base_url: str, path: str, total: int, chunked: bool) -> tuple[int, dict, int]:
    """POST ``total`` bytes of blanks, a chunk at a time while the server reads and has not
    answered; the status, the problem body and the bytes handed to the socket."""
    url = urlsplit(base_url)
    sock = socket.create_connection((url.hostname, url.port), timeout=10)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, CHUNK)
    framing = "Transfer-Encoding: chunked" if chunked else f"Content-Length: {total}"
    head = f"POST {path} HTTP/1.1\r\nHost: {url.netloc}\r\nContent-Type: application/json\r\n"
    sock.sendall((head + framing + "\r\n\r\n").encode())
    piece = b" " * CHUNK
    if chunked:
        piece = f"{CHUNK:x}\r\n".encode() + piece + b"\r\n"
    sent, pending = 0, b""
    with sock:
        while sent < total:
            readable, writable, _ = select.select([sock], [sock], [], 10)
            if readable or not writable:
                break  # the server answered (or stalled: the read below tells)
            pending = pending or piece
            try:
                n = sock.send(pending)
            except (BrokenPipeError, ConnectionResetError):
                break
            sent, pending = sent + n, pending[n:]
        answer = b""
        while b"\r\n\r\n" not in answer or not answer.rstrip().endswith(b"}"):
            data = sock.recv(65536)
            if not data:
                break
            answer += data
    status = int(answer.split(b" ", 2)[1])
    body = json.loads(answer.split(b"\r\n\r\n", 1)[1])
    return status, body, sent


def test_declared_300_mb_anonymous_route_post_is_413_without_reading(live: LiveServer) -> None:
    status, problem, sent = stream_post(live.base_url, "/api/v1/routes", HUGE, chunked=False)
    assert status == 413, problem
    assert problem["type"] == "/problems/payload-too-large"
    assert f"{HUGE} bytes exceeds {MiB} bytes" in problem["detail"]
    assert sent < SOCKET_SLACK  # answered at once, before authentication and parsing


def test_chunked_300_mb_body_is_cut_off_at_the_limit(live: LiveServer) -> None:
    status, problem, sent = stream_post(live.base_url, "/api/v1/routes", HUGE, chunked=True)
    assert status == 413, problem
    assert problem["type"] == "/problems/payload-too-large"
    assert sent < MiB + SOCKET_SLACK


def test_uploads_keep_their_larger_limit_and_json_endpoints_the_smaller(
    client: TestClient, accounts: Accounts
) -> None:
    truck = accounts.headers(Role.TRUCK)
    big = b"[" + b" " * (2 * MiB) + b"]"  # over the JSON limit, under the upload limit
    r = client.post(
        "/api/v1/uploads", content=big, headers={**truck, "Content-Type": "application/json"}
    )
    assert r.status_code == 422, r.text  # read and parsed: the body is not a batch
    admin = accounts.headers(Role.ADMIN)
    r = client.post(
        "/api/v1/trucks", content=big, headers={**admin, "Content-Type": "application/json"}
    )
    assert r.status_code == 413, r.text


def test_a_content_length_that_is_not_a_number_is_400(client: TestClient) -> None:
    r = client.post("/api/v1/routes", content=b"{}", headers={"Content-Length": "12x"})
    assert r.status_code in (400,), r.text
