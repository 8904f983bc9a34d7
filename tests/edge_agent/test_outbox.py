"""The outbox: batches made once and kept across restarts, the size bound, kill -9."""

from __future__ import annotations

import json
import signal
import sqlite3
import subprocess
import sys
import textwrap
from datetime import UTC, datetime
from pathlib import Path

import pytest

from domain.upload import ApplicatorEventIn, ObservationIn, UploadBatch
from domain.vocabulary import ApplicatorReason
from edge_agent.outbox import Outbox

REPO = Path(__file__).resolve().parents[2]
T0 = 1_765_620_000.0


def obs(i: int, mu: float = 0.8) -> ObservationIn:
    return ObservationIn(
        t=datetime.fromtimestamp(T0 + 0.2 * i, UTC), lat=45.0 + i * 1e-6, lon=-93.0, mu=mu
    )


def event(i: int, on: bool = True) -> ApplicatorEventIn:
    return ApplicatorEventIn(
        t=datetime.fromtimestamp(T0 + 0.2 * i + 0.01, UTC),
        event="applicator_on" if on else "applicator_off",
        reason=ApplicatorReason.FRICTION,
    )


def test_batch_is_made_once_and_survives_a_restart(tmp_path: Path) -> None:
    path = tmp_path / "outbox.sqlite"
    box = Outbox(path, batch_max_records=50)
    box.put("run-1", [obs(i) for i in range(30)], [event(3), event(9, on=False)])
    box.put("run-1", [obs(i) for i in range(30, 80)])
    first = box.next_batch()
    assert first is not None
    assert box.next_batch() == first  # not acked: the same batch again, not a new one
    box.close()

    box = Outbox(path, batch_max_records=50)
    again = box.next_batch()
    assert again == first  # same id, same bytes after a restart
    parsed = UploadBatch.model_validate_json(again.body)
    assert parsed.batch_id == first.batch_id and parsed.run_id == "run-1"
    assert (len(parsed.observations), len(parsed.events)) == (48, 2)
    assert [o.t for o in parsed.observations] == [obs(i).t for i in range(48)]
    box.ack(first.batch_id)
    second = box.next_batch()
    assert second is not None and second.batch_id != first.batch_id
    assert second.n_observations == 32
    box.ack(second.batch_id)
    assert box.next_batch() is None
    backlog = box.backlog()
    assert backlog.records == 0 and backlog.oldest_age_s is None


def test_batches_keep_runs_apart_and_report_backlog(tmp_path: Path) -> None:
    box = Outbox(tmp_path / "o.sqlite")
    box.put("run-a", [obs(i) for i in range(5)])
    box.put("run-b", [obs(i) for i in range(5, 8)], calibration_id="cal-2")
    b = box.backlog(now=T0 + 100.0)
    assert (b.observations, b.events, b.pending_batches) == (8, 0, 0)
    assert b.oldest_age_s == pytest.approx(100.0)
    first = box.next_batch()
    assert first is not None and first.run_id == "run-a" and first.n_observations == 5
    assert box.backlog().pending_batches == 1 and box.backlog().observations == 8
    box.ack(first.batch_id)
    second = box.next_batch()
    assert second is not None
    parsed = UploadBatch.model_validate_json(second.body)
    assert parsed.run_id == "run-b" and parsed.calibration_id == "cal-2"


def test_duplicate_times_are_dropped_and_counted_not_sent(tmp_path: Path) -> None:
    box = Outbox(tmp_path / "o.sqlite")
    box.put("run-1", [obs(0), obs(1), obs(1), obs(2)])
    batch = box.next_batch()
    assert batch is not None
    assert len(UploadBatch.model_validate_json(batch.body).observations) == 3
    assert box.backlog().duplicates_dropped == 1


def test_size_bound_drops_oldest_observations_never_events(tmp_path: Path) -> None:
    path = tmp_path / "o.sqlite"
    box = Outbox(path, max_observations=100)
    for k in range(5):
        box.put("run-1", [obs(i) for i in range(40 * k, 40 * k + 40)], [event(40 * k)])
    b = box.backlog()
    assert (b.observations, b.events, b.dropped_observations) == (100, 5, 100)
    box.close()
    box = Outbox(path, max_observations=100)  # the count and the bound survive a restart
    box.put("run-1", [obs(500)])
    assert box.backlog().dropped_observations == 101
    batch = box.next_batch()
    assert batch is not None
    parsed = UploadBatch.model_validate_json(batch.body)
    assert parsed.observations[0].t == obs(101).t  # the oldest went first
    assert len(parsed.events) == 5


def test_quarantine_keeps_the_batch_and_stops_sending_it(tmp_path: Path) -> None:
    box = Outbox(tmp_path / "o.sqlite")
    box.put("run-1", [obs(0)])
    bad = box.next_batch()
    assert bad is not None
    box.failed_attempt(bad.batch_id, "timeout")
    again = box.next_batch()
    assert again is not None and again.attempts == 1
    box.quarantine(bad.batch_id, "409 conflict")
    assert box.next_batch() is None
    assert box.quarantined() == [(bad.batch_id, "409 conflict")]
    assert box.backlog().quarantined_batches == 1


def test_bad_settings_and_unwritable_path_are_clear(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="batch_max_records"):
        Outbox(tmp_path / "o.sqlite", batch_max_records=0)
    blocker = tmp_path / "file"
    blocker.write_text("x")
    with pytest.raises(RuntimeError, match="outbox"):
        Outbox(blocker / "o.sqlite")


CHILD = textwrap.dedent(
    """
    import sys
    from datetime import UTC, datetime
    from pathlib import Path
    from domain.upload import ObservationIn
    from edge_agent.outbox import Outbox

    box = Outbox(Path(sys.argv[1]), batch_max_records=100)
    i = 0
    while True:
        rows = [
            ObservationIn(t=datetime.fromtimestamp(1765620000 + 0.2 * k, UTC),
                          lat=45.0, lon=-93.0, mu=0.5)
            for k in range(i, i + 10)
        ]
        box.put("run-1", rows)
        i += 10
        print("put", i, flush=True)
        if i % 50 == 0:
            batch = box.next_batch()
            print("acking", batch.body.decode(), flush=True)
            box.ack(batch.batch_id)
    """
)


def _times_in(body: str) -> list[str]:
    return [o["t"] for o in json.loads(body)["observations"]]


def test_outbox_survives_kill_9_mid_write(tmp_path: Path) -> None:
    path = tmp_path / "o.sqlite"
    proc = subprocess.Popen(
        [sys.executable, "-c", CHILD, str(path)],
        cwd=REPO,
        stdout=subprocess.PIPE,
        text=True,
    )
    assert proc.stdout is not None
    committed = 0
    acking: list[str] = []
    for line in proc.stdout:
        if line.startswith("put "):
            committed = int(line.split()[1])
            if committed >= 600:
                break
        else:
            acking += _times_in(line.split(" ", 1)[1])
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=10)
    assert proc.returncode == -signal.SIGKILL

    db = sqlite3.connect(path)
    assert db.execute("PRAGMA integrity_check").fetchone() == ("ok",)
    db.close()
    box = Outbox(path, batch_max_records=100)
    stored: list[str] = []
    while (batch := box.next_batch()) is not None:
        stored += _times_in(batch.body.decode())
        box.ack(batch.batch_id)
    assert len(stored) == len(set(stored))  # nothing twice in the outbox
    expected = {obs(k).t for k in range(committed)}
    have = {datetime.fromisoformat(t) for t in stored + acking}
    assert expected <= have  # every committed observation is stored or was acked
    assert len(have) <= committed + 10  # at most the one put in flight besides


def test_a_batch_never_spans_more_than_the_wire_format_allows(tmp_path: Path) -> None:
    """After a day parked mid-run, the records after the gap go into the next batch."""
    from datetime import timedelta

    from domain.upload import MAX_BATCH_SPAN_S

    box = Outbox(tmp_path / "outbox.sqlite", batch_max_records=50)
    later = [
        obs(i).model_copy(update={"t": obs(i).t + timedelta(seconds=MAX_BATCH_SPAN_S + 60)})
        for i in range(10, 15)
    ]
    box.put("run-1", [obs(i) for i in range(10)] + later)
    first = box.next_batch()
    assert first is not None and first.n_observations == 10
    UploadBatch.model_validate_json(first.body)
    box.ack(first.batch_id)
    second = box.next_batch()
    assert second is not None and second.n_observations == 5
    UploadBatch.model_validate_json(second.body)
