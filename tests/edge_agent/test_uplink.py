"""The uplink against a real HTTP server on loopback that answers scripted status codes."""

from __future__ import annotations

import contextlib
import gzip
import json
import random
import socket
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from datetime import UTC, datetime
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path
from typing import Any

import pytest

from domain.upload import UPLOAD_V1_MEDIA_TYPE, UPLOAD_V2_MEDIA_TYPE, ObservationIn, UploadBatch
from edge_agent.outbox import Outbox
from edge_agent.uplink import V1, V2, Backoff, Outcome, Uplink, UplinkConfig

T0 = 1_765_620_000.0


@dataclass
class Script:
    statuses: list[int] = field(default_factory=list)
    delay_s: float = 0.0
    requests: list[tuple[dict[str, str], UploadBatch]] = field(default_factory=list)
    headers: dict[str, str] = field(default_factory=dict)
    takes_v2: bool = False
    """False: an old server, which answers 415 to upload-batch/2 (and records nothing)."""
    refused_v2: int = 0


def _from_columns(doc: dict[str, Any]) -> UploadBatch:
    """A v2 body read back as v1 records (the test server's own, independent reading)."""
    cols = doc.pop("observations", {})
    names = {"t_us": "t", "fix_time_us": "fix_time"}
    records = [dict(zip(cols, values, strict=True)) for values in zip(*cols.values(), strict=True)]
    for r in records:
        for wire, attr in names.items():
            if r.get(wire) is not None:
                r[attr] = datetime.fromtimestamp(r[wire] / 1e6, UTC).isoformat()
            r.pop(wire, None)
    return UploadBatch.model_validate({**doc, "observations": records})


@pytest.fixture()
def server() -> Iterator[tuple[str, Script]]:
    script = Script()

    class Handler(BaseHTTPRequestHandler):
        def do_POST(self) -> None:  # noqa: N802 (http.server's name)
            raw = self.rfile.read(int(self.headers["Content-Length"]))
            if self.headers.get("Content-Encoding") == "gzip":
                raw = gzip.decompress(raw)
            if self.headers["Content-Type"] == UPLOAD_V2_MEDIA_TYPE:
                if not script.takes_v2:
                    script.refused_v2 += 1
                    self.send_response(415)
                    self.send_header("Content-Length", "0")
                    self.end_headers()
                    return
                batch = _from_columns(json.loads(raw))
            else:
                assert self.headers["Content-Type"] == UPLOAD_V1_MEDIA_TYPE
                batch = UploadBatch.model_validate_json(raw)
            script.requests.append((dict(self.headers), batch))
            time.sleep(script.delay_s)
            code = script.statuses.pop(0) if script.statuses else 201
            body = json.dumps({"detail": f"status {code}"}).encode()
            self.send_response(code)
            for k, v in script.headers.items():
                self.send_header(k, v)
            self.send_header("Content-Type", "application/json")
            self.send_header("Content-Length", str(len(body)))
            self.end_headers()
            with contextlib.suppress(BrokenPipeError):  # the client timed out and left
                self.wfile.write(body)

        def log_message(self, *args: object) -> None:
            pass

    httpd = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
    thread = threading.Thread(target=httpd.serve_forever, args=(0.02,), daemon=True)
    thread.start()
    yield f"http://127.0.0.1:{httpd.server_address[1]}", script
    httpd.shutdown()
    httpd.server_close()


def filled_outbox(tmp_path: Path, n: int = 10, batch: int = 2000) -> Outbox:
    box = Outbox(tmp_path / "outbox.sqlite", batch_max_records=batch)
    rows = [
        ObservationIn(t=datetime.fromtimestamp(T0 + 0.2 * i, UTC), lat=45.0, lon=-93.0, mu=0.6)
        for i in range(n)
    ]
    box.put("run-7", rows)
    return box


def uplink(box: Outbox, url: str, timeout_s: float = 5.0) -> Uplink:
    cfg = UplinkConfig(base_url=url, token="tok-123", backoff_base_s=0.01, timeout_s=timeout_s)
    return Uplink(box, cfg, rng=random.Random(3))


def test_2xx_acks_and_the_body_is_gzip_with_the_bearer_token(
    tmp_path: Path, server: tuple[str, Script]
) -> None:
    url, script = server
    box = filled_outbox(tmp_path)
    up = uplink(box, url)
    res = up.upload_once()
    assert res.outcome is Outcome.ACKED and res.status == 201
    [(headers, batch)] = script.requests
    assert headers["Authorization"] == "Bearer tok-123"
    assert headers["Content-Encoding"] == "gzip"
    assert batch.batch_id == res.batch_id and len(batch.observations) == 10
    assert box.backlog().records == 0 and box.next_batch() is None
    assert up.upload_once().outcome is Outcome.IDLE


def test_5xx_is_retried_with_the_same_batch_until_acked(
    tmp_path: Path, server: tuple[str, Script]
) -> None:
    url, script = server
    script.statuses = [503, 500, 502]
    box = filled_outbox(tmp_path, n=30, batch=20)
    up = uplink(box, url)
    stop = threading.Event()
    thread = threading.Thread(target=up.run, args=(stop,))
    thread.start()
    deadline = time.time() + 5
    while box.backlog().records and time.time() < deadline:
        time.sleep(0.01)
    stop.set()
    thread.join(timeout=5)
    ids = [b.batch_id for _, b in script.requests]
    assert len(ids) == 5 and len(set(ids)) == 2  # 3 failures + 2 successes, 2 batches
    assert ids[0] == ids[1] == ids[2] == ids[3]  # the retries reused the id
    bodies = [b for _, b in script.requests[:4]]
    assert all(b == bodies[0] for b in bodies)  # ...and the content
    delivered = {b.batch_id: b for _, b in script.requests}.values()
    assert sum(len(b.observations) for b in delivered) == 30
    assert box.backlog().records == 0


@pytest.mark.parametrize("code", [409, 422, 400, 413])
def test_permanent_refusal_is_quarantined_never_retried(
    tmp_path: Path, server: tuple[str, Script], code: int
) -> None:
    url, script = server
    script.statuses = [code]
    box = filled_outbox(tmp_path)
    up = uplink(box, url)
    res = up.upload_once()
    assert res.outcome is Outcome.QUARANTINED and res.status == code
    assert up.wait_s(res) == 0.0
    assert up.upload_once().outcome is Outcome.IDLE  # not sent again
    assert len(script.requests) == 1
    [(batch_id, why)] = box.quarantined()
    assert batch_id == res.batch_id and why.startswith(str(code))


def test_auth_failure_keeps_the_batch_and_backs_off(
    tmp_path: Path, server: tuple[str, Script]
) -> None:
    url, script = server
    script.statuses = [401]
    box = filled_outbox(tmp_path)
    up = uplink(box, url)
    res = up.upload_once()
    assert res.outcome is Outcome.AUTH
    assert up.wait_s(res) > 0
    assert box.backlog().pending_batches == 1 and not box.quarantined()
    assert up.upload_once().outcome is Outcome.ACKED


def test_retry_after_is_honoured(tmp_path: Path, server: tuple[str, Script]) -> None:
    url, script = server
    script.statuses = [429]
    script.headers = {"Retry-After": "7"}
    up = uplink(filled_outbox(tmp_path), url)
    res = up.upload_once()
    assert res.outcome is Outcome.RETRY and res.retry_after_s == 7.0
    assert up.wait_s(res) >= 7.0


def test_no_server_and_timeouts_are_retries(tmp_path: Path, server: tuple[str, Script]) -> None:
    with socket.socket() as s:  # a port nobody listens on
        s.bind(("127.0.0.1", 0))
        dead = f"http://127.0.0.1:{s.getsockname()[1]}"
    box = filled_outbox(tmp_path)
    up = uplink(box, dead)
    res = up.upload_once()
    assert res.outcome is Outcome.RETRY and "Connect" in res.detail
    url, script = server
    script.delay_s = 0.5
    slow = uplink(box, url, timeout_s=0.1)
    res2 = slow.upload_once()
    assert res2.outcome is Outcome.RETRY and "Timeout" in res2.detail
    pending = box.next_batch()
    assert pending is not None and pending.attempts == 2 and pending.batch_id == res.batch_id


def test_backoff_grows_exponentially_with_bounded_jitter() -> None:
    b = Backoff(1.0, 30.0, random.Random(11))
    delays = [b.next_delay_s() for _ in range(8)]
    ceilings = [min(30.0, 2.0**n) for n in range(8)]
    for d, c in zip(delays, ceilings, strict=True):
        assert c / 2 <= d <= c
    assert len(set(delays)) == 8  # jittered, not in lock-step
    b.reset()
    assert b.next_delay_s() <= 1.0
    with pytest.raises(ValueError, match="base_s"):
        Backoff(0.0, 1.0)


def test_an_old_server_gets_v1_after_one_415_and_nothing_is_lost(
    tmp_path: Path, server: tuple[str, Script]
) -> None:
    url, script = server
    box = filled_outbox(tmp_path, n=30, batch=10)
    up = uplink(box, url)
    assert up.format == V2
    outcomes = [up.upload_once().outcome for _ in range(3)]
    assert outcomes == [Outcome.ACKED] * 3 and up.format == V1
    assert script.refused_v2 == 1  # asked once, then kept to v1
    assert [h["Content-Type"] for h, _ in script.requests] == [UPLOAD_V1_MEDIA_TYPE] * 3
    assert sum(len(b.observations) for _, b in script.requests) == 30
    assert not box.quarantined()


def test_a_new_server_gets_v2_with_the_same_content(
    tmp_path: Path, server: tuple[str, Script]
) -> None:
    url, script = server
    script.takes_v2 = True
    box = filled_outbox(tmp_path, n=12)
    pending = box.next_batch()
    assert pending is not None
    res = uplink(box, url).upload_once()
    assert res.outcome is Outcome.ACKED
    [(headers, batch)] = script.requests
    assert headers["Content-Type"] == UPLOAD_V2_MEDIA_TYPE
    assert batch == UploadBatch.model_validate_json(pending.body)


def test_after_a_fallback_v2_is_tried_again_later(
    tmp_path: Path, server: tuple[str, Script]
) -> None:
    url, script = server
    box = filled_outbox(tmp_path, n=40, batch=10)
    cfg = UplinkConfig(base_url=url, token="t", format_retry_batches=2)
    up = Uplink(box, cfg)
    up.upload_once()  # 415, then v1
    up.upload_once()  # second v1 ack: time to ask again
    assert up.format == V2
    script.takes_v2 = True  # the server was upgraded meanwhile
    up.upload_once()
    assert script.requests[-1][0]["Content-Type"] == UPLOAD_V2_MEDIA_TYPE
    assert script.refused_v2 == 1 and up.format == V2
