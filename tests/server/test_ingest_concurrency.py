"""The same batch sent twice at once (a retry racing a slow first try) is stored once."""

from __future__ import annotations

import json
import threading
from datetime import UTC, datetime

import pytest
from fastapi import FastAPI
from sqlalchemy.orm import Session

from domain.upload import UploadAck, UploadBatch, columnar_from_v1
from server.models import Role
from server.services.columnar import parse_v2
from server.services.copy_format import PreparedBatch, prepare_v1
from server.services.ingest import POSITION_CLOCK_TOLERANCE_S, store_batch
from tests.server.fleet import Accounts, counts, make_batch


def _prepared(fmt: int) -> PreparedBatch:
    doc, now = make_batch(200), datetime.now(UTC)
    if fmt == 1:
        return prepare_v1(UploadBatch.model_validate(doc), now, POSITION_CLOCK_TOLERANCE_S)
    return parse_v2(json.dumps(columnar_from_v1(doc)).encode(), now, POSITION_CLOCK_TOLERANCE_S)


@pytest.mark.parametrize("fmt", [1, 2], ids=["upload-batch/1", "upload-batch/2"])
def test_concurrent_copies_of_one_batch_store_it_once(
    app: FastAPI, accounts: Accounts, session: Session, fmt: int
) -> None:
    accounts.headers(Role.TRUCK)  # makes the truck
    truck_id = accounts.truck_ids["plow-1"]
    batch = _prepared(fmt)
    barrier = threading.Barrier(4)
    acks: list[UploadAck] = []
    errors: list[BaseException] = []

    def send() -> None:
        with app.state.session_factory() as own:
            barrier.wait()
            try:
                acks.append(store_batch(own, app.state.engine, truck_id, batch, datetime.now(UTC)))
            except BaseException as exc:  # noqa: BLE001 - reported below
                errors.append(exc)

    threads = [threading.Thread(target=send) for _ in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert errors == []
    assert sorted(a.duplicate for a in acks) == [False, True, True, True]
    assert len({a.run_id for a in acks}) == 1
    assert counts(session)["observations"] == 200
    assert counts(session)["upload_batches"] == 1
