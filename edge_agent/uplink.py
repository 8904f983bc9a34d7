"""The uplink: sends outbox batches to the fleet server, retries with back-off and jitter.

``POST {base_url}/api/v1/uploads`` with the truck's bearer token and a gzip body: the
batch's frozen JSON from :class:`edge_agent.outbox.Outbox` (``upload-batch/1``), sent as
``upload-batch/2`` (``domain.upload.columnar_from_v1``, deterministic, so a retry sends
the same bytes) unless the server does not take it. Negotiation: a server that does not
know ``upload-batch/2`` answers 415; the uplink then sends the same batch at once as
``upload-batch/1`` and keeps to it, trying ``/2`` again after ``format_retry_batches``
acknowledged batches (the server may have been upgraded). The server stores the same
content under the same digest in either format, so switching between retries is safe.
What the answer means:

===========================  ============================================================
2xx                          stored (or a retry of a stored batch): ack, delete it
409                          same id, other content: permanent, quarantine and log
401, 403                     the token is wrong: keep the batch, back off, warn the operator
408, 425, 429                transient: back off (``Retry-After`` honoured) and retry
other 4xx (400, 413, 422..)  the server refuses the batch itself: quarantine, never retry
5xx, timeouts, no network    transient: back off and retry the same batch
===========================  ============================================================

Back-off is exponential with "equal jitter": the n-th consecutive failure waits a random
time in ``[d/2, d]`` with ``d = min(max_s, base_s * 2**n)``, so a fleet coming back into
coverage at once does not hammer the server in step.
"""

from __future__ import annotations

import gzip
import json
import logging
import random
import threading
import time
import uuid
from dataclasses import dataclass
from enum import StrEnum

import httpx

from domain.upload import UPLOAD_MEDIA_TYPES, columnar_from_v1
from edge_agent.outbox import Outbox, PendingBatch

log = logging.getLogger(__name__)

UPLOAD_PATH = "/api/v1/uploads"
V1, V2 = "upload-batch/1", "upload-batch/2"


class Outcome(StrEnum):
    ACKED = "acked"
    RETRY = "retry"
    AUTH = "auth"
    QUARANTINED = "quarantined"
    IDLE = "idle"


@dataclass(frozen=True)
class UploadResult:
    outcome: Outcome
    batch_id: uuid.UUID | None = None
    status: int | None = None
    detail: str = ""
    retry_after_s: float | None = None


@dataclass(frozen=True)
class UplinkConfig:
    base_url: str
    token: str
    path: str = UPLOAD_PATH
    timeout_s: float = 10.0
    backoff_base_s: float = 1.0
    backoff_max_s: float = 60.0
    idle_s: float = 1.0
    """How long to wait when the outbox is empty."""
    upload_format: str = V2
    """The newest format to send (``V1`` for a truck that must never try ``/2``)."""
    format_retry_batches: int = 500
    """After falling back to ``V1``, try ``upload_format`` again after this many acks."""


class Backoff:
    """Exponential back-off with equal jitter; :meth:`reset` after a success."""

    def __init__(self, base_s: float, max_s: float, rng: random.Random | None = None) -> None:
        if not 0 < base_s <= max_s:
            raise ValueError(f"back-off needs 0 < base_s <= max_s, got {base_s}, {max_s}")
        self.base_s, self.max_s = base_s, max_s
        self._rng = rng or random.Random()
        self.failures = 0

    def next_delay_s(self) -> float:
        ceiling = min(self.max_s, self.base_s * 2.0 ** min(self.failures, 60))
        self.failures += 1
        return self._rng.uniform(ceiling / 2, ceiling)

    def reset(self) -> None:
        self.failures = 0


def _retry_after_s(response: httpx.Response) -> float | None:
    value = response.headers.get("retry-after", "")
    try:
        return max(0.0, float(value))
    except ValueError:
        return None


def classify(response: httpx.Response) -> Outcome:
    code = response.status_code
    if 200 <= code < 300:
        return Outcome.ACKED
    if code in (401, 403):
        return Outcome.AUTH
    if code in (408, 425, 429) or code >= 500:
        return Outcome.RETRY
    return Outcome.QUARANTINED  # 409 and every other 4xx: this batch will never be accepted


class Uplink:
    """Drains the outbox to the server; :meth:`run` in a thread, :meth:`upload_once` in tests."""

    def __init__(
        self,
        outbox: Outbox,
        config: UplinkConfig,
        client: httpx.Client | None = None,
        rng: random.Random | None = None,
    ) -> None:
        self.outbox = outbox
        self.config = config
        self._client = client or httpx.Client(timeout=config.timeout_s)
        self.backoff = Backoff(config.backoff_base_s, config.backoff_max_s, rng)
        self.last: UploadResult | None = None
        self.last_ack_t: float | None = None
        self.acked_batches = 0
        if config.upload_format not in UPLOAD_MEDIA_TYPES:
            raise ValueError(
                f"upload_format {config.upload_format!r}: one of {list(UPLOAD_MEDIA_TYPES)}"
            )
        self.format = config.upload_format
        """The format being sent now (negotiated, see the module docstring)."""
        self._fallback_acks = 0

    @property
    def url(self) -> str:
        return self.config.base_url.rstrip("/") + self.config.path

    def upload_once(self) -> UploadResult:
        """Send the oldest pending batch once and act on the answer."""
        batch = self.outbox.next_batch()
        if batch is None:
            self.last = UploadResult(Outcome.IDLE)
            return self.last
        try:
            response = self._post(batch)
            if response.status_code == 415 and self.format != V1:
                log.info("server does not take %s (415): sending %s", self.format, V1)
                self.format, self._fallback_acks = V1, 0
                response = self._post(batch)
        except httpx.TransportError as exc:
            detail = f"{type(exc).__name__}: {exc}"
            self.outbox.failed_attempt(batch.batch_id, detail)
            self.last = UploadResult(Outcome.RETRY, batch.batch_id, None, detail)
            return self.last
        outcome = classify(response)
        detail = response.text[:500]
        if outcome is Outcome.ACKED:
            self.outbox.ack(batch.batch_id)
            self.acked_batches += 1
            self.last_ack_t = time.time()
            self._maybe_retry_format()
        elif outcome is Outcome.QUARANTINED:
            log.error(
                "server refused batch %s for good (%s): %s",
                batch.batch_id,
                response.status_code,
                detail,
            )
            self.outbox.quarantine(batch.batch_id, f"{response.status_code} {detail}")
        else:
            if outcome is Outcome.AUTH:
                log.warning(
                    "upload token refused (%s): check the truck's token", response.status_code
                )
            self.outbox.failed_attempt(batch.batch_id, f"{response.status_code} {detail}")
        self.last = UploadResult(
            outcome, batch.batch_id, response.status_code, detail, _retry_after_s(response)
        )
        return self.last

    def _post(self, batch: PendingBatch) -> httpx.Response:
        body = batch.body
        if self.format == V2:
            body = json.dumps(columnar_from_v1(json.loads(body)), separators=(",", ":")).encode()
        headers = {
            "Authorization": f"Bearer {self.config.token}",
            "Content-Type": UPLOAD_MEDIA_TYPES[self.format],
            "Content-Encoding": "gzip",
        }
        return self._client.post(self.url, content=gzip.compress(body, 6), headers=headers)

    def _maybe_retry_format(self) -> None:
        if self.format == self.config.upload_format:
            return
        self._fallback_acks += 1
        if self._fallback_acks >= self.config.format_retry_batches:
            self.format = self.config.upload_format

    def wait_s(self, result: UploadResult) -> float:
        """How long to wait before the next attempt after ``result``."""
        if result.outcome in (Outcome.ACKED, Outcome.QUARANTINED):
            self.backoff.reset()
            return 0.0
        if result.outcome is Outcome.IDLE:
            return self.config.idle_s
        delay = self.backoff.next_delay_s()
        if result.retry_after_s is not None:
            delay = max(delay, min(result.retry_after_s, self.config.backoff_max_s))
        return delay

    def run(self, stop: threading.Event) -> None:
        """Upload until ``stop`` is set; never raises on network or server trouble."""
        while not stop.is_set():
            try:
                result = self.upload_once()
            except Exception:  # an outbox or programming error must not kill the thread
                log.exception("uplink step failed")
                result = UploadResult(Outcome.RETRY, detail="internal error")
            stop.wait(self.wait_s(result))

    def close(self) -> None:
        self._client.close()
