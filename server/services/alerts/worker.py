"""The alert worker: looks for offline trucks and flagged wheels, and sends due
deliveries, with back-off.

Its clock is injected (``clock``): the thread reads the wall clock, tests pass their own
and call :meth:`AlertWorker.run_once` to step it, so no test sleeps. A failed try waits
``alert_retry_base_s · 2^(attempts-1)`` (at most ``alert_retry_max_s``); after
``alert_max_attempts`` tries, or a failure no retry can mend, the delivery is failed.
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable
from datetime import UTC, datetime, timedelta
from typing import Any

import httpx
from sqlalchemy import or_, select
from sqlalchemy.orm import Session, sessionmaker

from domain.units import UnitSystem
from server.models.alerts import Alert, AlertDelivery, Channel, DeliveryStatus, Webhook
from server.services.alerts import send, summaries, triggers
from server.settings import Settings

log = logging.getLogger(__name__)

Clock = Callable[[], datetime]
BATCH = 20
"""deliveries taken per transaction"""


def wall_clock() -> datetime:
    return datetime.now(UTC)


def retry_delay_s(attempts: int, base_s: float, max_s: float) -> float:
    """Wait after the ``attempts``-th failed try: base, 2·base, 4·base, … capped at max."""
    return float(min(base_s * 2 ** max(attempts - 1, 0), max_s))


def alert_payload(alert: Alert, delivery_id: int, units: UnitSystem) -> dict[str, Any]:
    """What a webhook receives (and an e-mail tells), the summary in ``units``."""
    return {
        "id": alert.id,
        "delivery_id": delivery_id,
        "kind": alert.kind,
        "summary": summaries.summary(alert.kind, alert.details, units),
        "occurred_at": alert.occurred_at.isoformat(),
        "created_at": alert.created_at.isoformat(),
        "route_id": alert.route_id,
        "truck_id": alert.truck_id,
        "details": alert.details,
    }


class AlertWorker:
    """One round: offline check, then every due delivery. A thread repeats rounds every
    ``alert_interval_s`` when started."""

    def __init__(
        self,
        session_factory: sessionmaker[Session],
        settings: Settings,
        clock: Clock = wall_clock,
        http: httpx.Client | None = None,
    ) -> None:
        self._factory = session_factory
        self._settings = settings
        self._clock = clock
        self._http = http or httpx.Client(timeout=settings.alert_timeout_s)
        self._wheels_checked_at: datetime | None = None
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._loop, name="alerts", daemon=True)

    def start(self) -> None:
        self._thread.start()

    def stop(self, timeout_s: float = 10.0) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout_s)
        self._http.close()

    def _loop(self) -> None:
        while not self._stop.wait(self._settings.alert_interval_s):
            try:
                self.run_once()
            except Exception:  # the worker must outlive a failing round
                log.exception("alert round failed; retrying")

    def run_once(self) -> tuple[int, int]:
        """Check for offline trucks (and, every ``alert_wheel_check_s``, flagged wheels) and
        send what is due at the clock's now. Returns (new alerts, delivery attempts made)."""
        now = self._clock()
        s = self._settings
        with self._factory() as session:
            new = triggers.check_offline(
                session, now, s.alert_offline_after_s, s.alert_shift_s, s.alert_offline_moving_mps
            )
            session.commit()
        last = self._wheels_checked_at
        if last is None or (now - last).total_seconds() >= s.alert_wheel_check_s:
            self._wheels_checked_at = now
            with self._factory() as session:
                new += triggers.check_wheels(session, now, s)
                session.commit()
        attempts = 0
        while True:
            made = self._deliver_batch(now)
            attempts += made
            if made < BATCH:
                return new, attempts

    def _deliver_batch(self, now: datetime) -> int:
        with self._factory() as session:
            due = session.scalars(
                select(AlertDelivery)
                .where(
                    AlertDelivery.status == DeliveryStatus.PENDING.value,
                    or_(
                        AlertDelivery.next_attempt_at.is_(None),
                        AlertDelivery.next_attempt_at <= now,
                    ),
                )
                .order_by(AlertDelivery.id)
                .limit(BATCH)
                .with_for_update(skip_locked=True)
            ).all()
            for delivery in due:
                self._attempt(session, delivery, now)
            session.commit()
            return len(due)

    def _attempt(self, session: Session, delivery: AlertDelivery, now: datetime) -> None:
        try:
            outcome = self._send(session, delivery, now)
        except Exception:  # one bad delivery must not block the others: log it, retry later
            log.exception("alert delivery %s failed unexpectedly", delivery.id)
            outcome = send.Outcome(False, error="internal error (see the server log)")
        record_attempt(delivery, outcome, now, self._settings)
        if not outcome.ok:
            log.warning(
                "alert delivery %s (%s) failed, try %s: %s; %s",
                delivery.id,
                delivery.channel,
                delivery.attempts,
                outcome.error,
                "given up" if delivery.next_attempt_at is None else "retried later",
            )

    def _send(self, session: Session, delivery: AlertDelivery, now: datetime) -> send.Outcome:
        alert = session.get_one(Alert, delivery.alert_id)
        payload = alert_payload(alert, delivery.id, self._settings.units)
        if delivery.channel == Channel.WEBHOOK.value:
            hook = session.get(Webhook, delivery.webhook_id) if delivery.webhook_id else None
            if hook is None or not hook.is_active:
                outcome = send.Outcome(False, error="the webhook was deleted", permanent=True)
            else:
                outcome = send.post_webhook(
                    self._http,
                    hook.url,
                    hook.secret,
                    payload,
                    timestamp_s=int(now.timestamp()),
                    allow_private=self._settings.webhook_allow_private,
                )
            return outcome
        return send.send_email(self._settings, delivery.target, payload)


def record_attempt(
    delivery: AlertDelivery, outcome: send.Outcome, now: datetime, settings: Settings
) -> None:
    """Write one try into the delivery's log row and schedule the next, if any."""
    delivery.attempts += 1
    delivery.last_attempt_at = now
    delivery.last_status_code = outcome.status_code
    if outcome.ok:
        delivery.status = DeliveryStatus.DELIVERED.value
        delivery.delivered_at = now
        delivery.last_error = ""
        delivery.next_attempt_at = None
        return
    delivery.last_error = outcome.error
    if outcome.permanent or delivery.attempts >= settings.alert_max_attempts:
        delivery.status = DeliveryStatus.FAILED.value
        delivery.next_attempt_at = None
        return
    wait_s = retry_delay_s(
        delivery.attempts, settings.alert_retry_base_s, settings.alert_retry_max_s
    )
    delivery.next_attempt_at = now + timedelta(seconds=wait_s)
