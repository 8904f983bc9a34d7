"""Helpers for server tests: accounts with tokens, and upload batches as the truck sends them."""

from __future__ import annotations

import json
import uuid
from dataclasses import dataclass, field
from datetime import UTC, datetime, timedelta
from typing import Any

import numpy as np
from sqlalchemy import select, text
from sqlalchemy.orm import Session

from domain.vocabulary import ApplicatorKind
from server.models import Role, User
from server.schemas.trucks import TruckCreate
from server.schemas.users import UserCreate
from server.security import UserTokens
from server.services import trucks as truck_service
from server.services import users as user_service

PASSWORD = "correct horse battery"


@dataclass
class Accounts:
    """Users (one per role) and trucks, made on first use; ``headers(role)`` to call as them."""

    session: Session
    secret_key: str
    user_ids: dict[str, int] = field(default_factory=dict)
    truck_tokens: dict[str, str] = field(default_factory=dict)
    truck_ids: dict[str, int] = field(default_factory=dict)

    def user(self, role: Role, username: str | None = None) -> int:
        name = username or f"{role.value}-user"
        if name not in self.user_ids:
            user = user_service.create_user(
                self.session, UserCreate(username=name, password=PASSWORD, role=role)
            )
            self.user_ids[name] = user.id
        return self.user_ids[name]

    def truck(self, name: str = "plow-1") -> str:
        if name not in self.truck_tokens:
            created = truck_service.create_truck(
                self.session,
                TruckCreate(
                    name=name,
                    applicator_kind=ApplicatorKind.ZERO_VELOCITY,
                    wheel_to_applicator_m=3.5,
                ),
            )
            self.truck_tokens[name], self.truck_ids[name] = created.token, created.id
        return self.truck_tokens[name]

    def headers(self, role: Role | None, name: str | None = None) -> dict[str, str]:
        if role is None:
            return {}
        if role == Role.TRUCK:
            return {"Authorization": f"Bearer {self.truck(name or 'plow-1')}"}
        uid = self.user(role, name)
        version = self.session.scalar(select(User.token_version).where(User.id == uid))
        assert version is not None
        token = UserTokens(self.secret_key).issue(uid, "api", version=version)
        return {"Authorization": f"Bearer {token}"}


def iso(t: datetime) -> str:
    return t.isoformat().replace("+00:00", "Z")


def make_batch(
    n: int = 20,
    *,
    start: datetime | None = None,
    run_id: str = "run-1",
    batch_id: uuid.UUID | None = None,
    step_s: float = 1.0,
    seed: int = 0,
    events: int = 2,
) -> dict[str, Any]:
    """A valid batch: ``n`` observations heading north from Minneapolis at ~11 m/s."""
    rng = np.random.default_rng(seed)
    start = start or datetime.now(UTC) - timedelta(minutes=30)
    mu = np.clip(0.5 + 0.2 * rng.standard_normal(n), 0.05, 1.2)
    obs = [
        {
            "t": iso(start + timedelta(seconds=i * step_s)),
            "fix_time": iso(start + timedelta(seconds=i * step_s - 0.2)),
            "lat": 44.9778 + 1e-4 * i,
            "lon": -93.2650,
            "mu": round(float(mu[i]), 4),
            "speed_mps": 11.1,
            "heading_deg": 0.0,
            "applicator_on": bool(mu[i] < 0.4),
            "applicator_reason": "friction" if mu[i] < 0.4 else "none",
            "quality": ["calibrated"],
        }
        for i in range(n)
    ]
    evs = [
        {
            "t": iso(start + timedelta(seconds=i * step_s + 0.5)),
            "event": "applicator_on" if i % 2 == 0 else "applicator_off",
            "reason": "friction",
            "lat": 44.9778,
            "lon": -93.2650,
        }
        for i in range(events)
    ]
    return {
        "batch_id": str(batch_id or uuid.uuid4()),
        "run_id": run_id,
        "calibration_id": "cal-2026-12",
        "observations": obs,
        "events": evs,
    }


def counts(session: Session) -> dict[str, int]:
    """Rows in every table an upload writes."""
    tables = ("runs", "upload_batches", "observations", "applicator_events")
    return {t: session.execute(text(f"SELECT count(*) FROM {t}")).scalar_one() for t in tables}


def body(batch: dict[str, Any]) -> bytes:
    return json.dumps(batch).encode()
