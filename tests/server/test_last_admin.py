"""The last-admin guard holds when two requests demote the only two admins at the same time.

Two real threads, two sessions, one PostGIS: the first demotion is held just before its
commit; the second must wait on the admins' row lock (seen in pg_stat_activity), then,
once the first commits, be refused. Without the lock both commit and no admin is left.
"""

from __future__ import annotations

import threading
from typing import Any

from sqlalchemy import event, func, select, text
from sqlalchemy.orm import Session, sessionmaker

from server.errors import ConflictError
from server.models import Role, User
from server.schemas.users import UserUpdate
from server.services import users as user_service
from tests.server.fleet import Accounts

WAIT_S = 30.0


def _waiting_on_a_lock(session: Session) -> bool:
    return bool(
        session.scalar(
            text(
                "SELECT count(*) FROM pg_stat_activity WHERE datname = current_database() "
                "AND wait_event_type = 'Lock' AND query LIKE '%FOR UPDATE%'"
            )
        )
    )


def test_two_concurrent_demotions_leave_one_admin(
    app: Any, accounts: Accounts, session: Session
) -> None:
    a = accounts.user(Role.ADMIN, "admin-a")
    b = accounts.user(Role.ADMIN, "admin-b")
    session.commit()
    factory: sessionmaker[Session] = app.state.session_factory
    first_at_commit, release_first = threading.Event(), threading.Event()
    second_done = threading.Event()
    outcome: dict[str, object] = {}

    def demote(name: str, user_id: int, hold: bool) -> None:
        with factory() as s:
            if hold:

                @event.listens_for(s, "before_commit")
                def _hold(_: Session) -> None:
                    first_at_commit.set()
                    assert release_first.wait(WAIT_S)

            try:
                user_service.update_user(s, user_id, UserUpdate(role=Role.OPERATOR))
                outcome[name] = "demoted"
            except ConflictError as exc:
                outcome[name] = str(exc)
            finally:
                if not hold:
                    second_done.set()

    t1 = threading.Thread(target=demote, args=("first", a, True))
    t1.start()
    assert first_at_commit.wait(WAIT_S)
    t2 = threading.Thread(target=demote, args=("second", b, False))
    t2.start()
    with factory() as watcher:
        blocked = False
        for _ in range(int(WAIT_S / 0.05)):
            if second_done.wait(0.05):
                break  # finished without waiting for the first: the race the guard lost
            watcher.rollback()
            if _waiting_on_a_lock(watcher):
                blocked = True
                break
    release_first.set()
    t1.join(WAIT_S)
    t2.join(WAIT_S)
    assert blocked, f"the second demotion did not wait for the first: {outcome}"
    assert outcome["first"] == "demoted"
    assert "last active admin" in str(outcome["second"])
    with factory() as s:
        admins = s.scalar(select(func.count()).where(User.role == Role.ADMIN.value, User.is_active))
    assert admins == 1
