"""The same batch sent twice at once (a retry racing a slow first try) is stored once."""

from __future__ import annotations

import threading
from datetime import UTC, datetime

from fastapi import FastAPI
from sqlalchemy.orm import Session

from domain.upload import UploadAck, UploadBatch
from server.models import Role
from server.services.ingest import store_batch
from tests.server.fleet import Accounts, counts, make_batch


def test_concurrent_copies_of_one_batch_store_it_once(
    app: FastAPI, accounts: Accounts, session: Session
) -> None:
    accounts.headers(Role.TRUCK)  # makes the truck
    truck_id = accounts.truck_ids["plow-1"]
    batch = UploadBatch.model_validate(make_batch(200))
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
