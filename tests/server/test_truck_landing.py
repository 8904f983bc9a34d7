"""Each truck's own applicator delay and drop height: set on the API, used by the judgement.

The server judges a slippery spot's treatment with ``domain.landing.LandingModel`` and the
truck's values from the trucks table (report §3.3): a longer hardware delay lands the
material further on, so more of a spot the wheel found stays untreated.
"""

from __future__ import annotations

from datetime import UTC, datetime, timedelta
from typing import Any

import numpy as np
import pytest
from fastapi.testclient import TestClient
from sqlalchemy import text
from sqlalchemy.orm import Session

from domain.landing import LandingModel
from domain.vocabulary import (
    APPLICATOR_DELAY_S_DEFAULT,
    CONVENTIONAL_DROP_HEIGHT_M_DEFAULT,
    ApplicatorKind,
)
from server.models import Role
from tests.server.fleet import Accounts
from tests.server.map_seed import ICE, SPEED_MPS, RunPlan, create_route, upload_run

START = datetime.now(UTC).replace(microsecond=0) - timedelta(hours=2)
L_M = 3.5
"""``Accounts.truck``'s wheel-to-applicator distance"""


def _patch(client: TestClient, accounts: Accounts, truck: str, **body: Any) -> Any:
    accounts.truck(truck)
    return client.patch(
        f"/api/v1/trucks/{accounts.truck_ids[truck]}",
        json=body,
        headers=accounts.headers(Role.ADMIN),
    )


def _spot_of(client: TestClient, accounts: Accounts, truck: str) -> dict[str, Any]:
    r = client.get(
        "/api/v1/maps/spots",
        params={"truck_id": accounts.truck_ids[truck]},
        headers=accounts.headers(Role.SUPERVISOR),
    )
    assert r.status_code == 200, r.text
    (feature,) = r.json()["features"]
    return dict(feature["properties"])


def _drive_over_ice(client: TestClient, accounts: Accounts, truck: str, seed: int) -> None:
    """The wheel finds the ice at 300 m and the applicator is on over the whole patch."""
    upload_run(
        client,
        accounts.headers(Role.TRUCK, truck),
        RunPlan(START, [(ICE[0], ICE[1], 0.2)], on_off_m=[ICE], seed=seed),
        f"run-{truck}",
    )


def test_a_longer_applicator_delay_leaves_a_longer_untreated_stretch(
    client: TestClient, accounts: Accounts
) -> None:
    create_route(client, accounts)
    r = _patch(client, accounts, "plow-slow", applicator_delay_s=2.0)
    assert r.status_code == 200, r.text
    assert r.json()["applicator_delay_s"] == 2.0
    accounts.truck("plow-quick")  # keeps the default delay
    _drive_over_ice(client, accounts, "plow-quick", seed=1)
    _drive_over_ice(client, accounts, "plow-slow", seed=2)

    quick, slow = (_spot_of(client, accounts, t) for t in ("plow-quick", "plow-slow"))
    # material commanded at the patch's start lands v·delay − L further on (report §3.3)
    for spot, delay_s in ((quick, APPLICATOR_DELAY_S_DEFAULT), (slow, 2.0)):
        lead = LandingModel(L_M, ApplicatorKind.ZERO_VELOCITY, delay_s).lead_m(SPEED_MPS)
        np.testing.assert_allclose(spot["untreated_m"], max(-lead, 0.0), atol=1.0)
    assert slow["untreated_m"] - quick["untreated_m"] == pytest.approx(
        SPEED_MPS * (2.0 - APPLICATOR_DELAY_S_DEFAULT), abs=1.0
    )
    assert slow["treatment"] == "partly"


def test_a_conventional_spinners_drop_height_is_the_trucks_own(
    client: TestClient, accounts: Accounts
) -> None:
    """A spinner's material keeps the truck's speed while it falls: a higher spinner throws
    it further forward, so more of the patch's start is missed."""
    create_route(client, accounts)
    for truck, height_m in (("plow-low", 0.2), ("plow-high", 3.0)):
        r = _patch(client, accounts, truck, applicator_kind="conventional", drop_height_m=height_m)
        assert r.status_code == 200 and r.json()["drop_height_m"] == height_m, r.text
    _drive_over_ice(client, accounts, "plow-low", seed=3)
    _drive_over_ice(client, accounts, "plow-high", seed=4)
    low, high = (_spot_of(client, accounts, t) for t in ("plow-low", "plow-high"))
    for spot, height_m in ((low, 0.2), (high, 3.0)):
        model = LandingModel(L_M, ApplicatorKind.CONVENTIONAL, APPLICATOR_DELAY_S_DEFAULT, height_m)
        np.testing.assert_allclose(spot["untreated_m"], -model.lead_m(SPEED_MPS), atol=1.0)
    assert high["untreated_m"] > low["untreated_m"] + 3.0


def test_new_trucks_get_the_defaults_and_read_them_back(
    client: TestClient, accounts: Accounts
) -> None:
    admin = accounts.headers(Role.ADMIN)
    spec = {"name": "plow-new", "applicator_kind": "conventional", "wheel_to_applicator_m": 4}
    r = client.post("/api/v1/trucks", json=spec, headers=admin)
    assert r.status_code == 201, r.text
    assert r.json()["applicator_delay_s"] == APPLICATOR_DELAY_S_DEFAULT
    assert r.json()["drop_height_m"] == CONVENTIONAL_DROP_HEIGHT_M_DEFAULT
    r = client.post(
        "/api/v1/trucks",
        json={**spec, "name": "plow-own", "applicator_delay_s": 0.6, "drop_height_m": 1.1},
        headers=admin,
    )
    got = client.get(f"/api/v1/trucks/{r.json()['id']}", headers=admin).json()
    assert (got["applicator_delay_s"], got["drop_height_m"]) == (0.6, 1.1)


@pytest.mark.parametrize(
    "body",
    [
        {"applicator_delay_s": -0.1},
        {"applicator_delay_s": 60},
        {"applicator_delay_s": "0.4"},
        {"applicator_delay_s": None},
        {"drop_height_m": -1},
        {"drop_height_m": 12},
        {"drop_height_m": True},
    ],
)
def test_out_of_bounds_values_are_a_422_naming_the_field(
    client: TestClient, accounts: Accounts, session: Session, body: dict[str, Any]
) -> None:
    r = _patch(client, accounts, "plow-1", **body)
    assert r.status_code == 422, r.text
    (field,) = body
    assert field in r.text
    stored = session.execute(
        text("SELECT applicator_delay_s, drop_height_m FROM trucks WHERE name = 'plow-1'")
    ).one()
    assert tuple(stored) == (APPLICATOR_DELAY_S_DEFAULT, CONVENTIONAL_DROP_HEIGHT_M_DEFAULT)
