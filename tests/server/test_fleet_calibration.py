"""Cross-calibration of the fleet's wheels on real PostGIS, through the real upload path.

Four simulated trucks of known wheel bias and gain drive one route in rounds; the fit must
find the drifting wheel, the interval must hold its true bias, the others must stay clean.
Accepting the correction puts it into the truck's route package; data recorded under the
correction's new calibration id then read like the fleet's.
"""

from __future__ import annotations

from datetime import UTC, datetime, timedelta
from typing import Any

import numpy as np
import pytest
from fastapi import FastAPI
from fastapi.testclient import TestClient
from sqlalchemy import select
from sqlalchemy.orm import Session

from server.models import Role, Truck
from server.models.alerts import Alert, AlertKind
from server.services import fleet_calibration, map_refresh, wheel_fit
from server.services.alerts.worker import AlertWorker
from server.services.fleet_calibration import CalibrationConfig
from server.services.friction_map import Window
from server.settings import Settings
from tests.server.calibration_fleet import MU_PIVOT, Wheel, drive_round
from tests.server.fleet import Accounts, iso
from tests.server.map_seed import create_route

START = datetime(2026, 11, 30, 22, tzinfo=UTC)  # fixed, across midnight: no wall clock
ROUNDS = 3
WINDOW = {"since": iso(START - timedelta(minutes=1)), "until": iso(START + timedelta(hours=4))}
FLEET = [Wheel("plow-a"), Wheel("plow-b"), Wheel("plow-c"), Wheel("plow-d", bias_mu=0.08)]


def drive_fleet(
    client: TestClient, accounts: Accounts, wheels: list[Wheel], rounds: range, **kw: Any
) -> None:
    create_route(client, accounts)
    headers = {w.name: accounts.headers(Role.TRUCK, w.name) for w in wheels}
    for k in rounds:
        drive_round(client, headers, wheels, START + timedelta(hours=k), k, **kw)
    # every run's map state, not what a request's refresh budget got through (it is time,
    # and a loaded machine gets through fewer runs)
    app = client.app
    with app.state.session_factory() as session:  # type: ignore[attr-defined]
        map_refresh.refresh_pending(session, app.state.settings.mu_threshold)  # type: ignore[attr-defined]


def calibration(client: TestClient, accounts: Accounts, **params: str) -> dict[str, Any]:
    r = client.get(
        "/api/v1/fleet/calibration",
        params={**WINDOW, **params},
        headers=accounts.headers(Role.SUPERVISOR),
    )
    assert r.status_code == 200, r.text
    return r.json()


def by_truck(body: dict[str, Any]) -> dict[str, dict[str, Any]]:
    return {w["truck_name"]: w for w in body["wheels"] if w["current"]}


@pytest.fixture()
def fleet(client: TestClient, accounts: Accounts) -> dict[str, Any]:
    drive_fleet(client, accounts, FLEET, range(ROUNDS))
    return calibration(client, accounts)


def test_the_drifting_wheel_is_found_and_flagged(fleet: dict[str, Any]) -> None:
    wheels = by_truck(fleet)
    assert set(wheels) == {"plow-a", "plow-b", "plow-c", "plow-d"}
    d = wheels["plow-d"]
    assert d["bias_mu"] == pytest.approx(0.08, abs=0.01)
    assert d["bias_ci_mu"][0] <= 0.08 <= d["bias_ci_mu"][1]
    assert d["bias_ci_mu"][0] > 0.05  # well clear of the threshold
    assert d["gain"] == pytest.approx(1.0, abs=0.04)
    assert d["flagged"] and d["reasons"][0].startswith("bias +0.08")
    # 20 pieces × 3 rounds shared; in each cell 3 other wheels: 3 pairs
    assert d["cells"] == 20 * ROUNDS
    assert d["pairs"] == 3 * d["cells"]
    for name in ("plow-a", "plow-b", "plow-c"):
        w = wheels[name]
        assert abs(w["bias_mu"]) < 0.01, w
        assert not w["flagged"] and w["reasons"] == []
    # the correction undoes the drift: gain·μ + offset brings d's reading to the fleet's
    c = d["correction"]
    assert c["gain"] * (0.6 + 0.08) + c["offset_mu"] == pytest.approx(0.6, abs=0.015)
    assert fleet["passes"] == 4 * 20 * ROUNDS and fleet["cells"] == 20 * ROUNDS
    assert fleet["thresholds"] == {"bias_mu": 0.05, "gain": 0.08, "min_pairs": 30, "bucket_s": 1800}


def test_a_wheel_off_in_gain_is_flagged_for_gain(client: TestClient, accounts: Accounts) -> None:
    wheels = [Wheel("plow-a"), Wheel("plow-b"), Wheel("plow-c", gain=0.85), Wheel("plow-d")]
    drive_fleet(client, accounts, wheels, range(ROUNDS))
    body = calibration(client, accounts)
    c = by_truck(body)["plow-c"]
    assert c["gain"] == pytest.approx(0.85, abs=0.03)
    assert c["gain_ci"][0] <= 0.85 <= c["gain_ci"][1]
    # its bias at the fleet's mean μ: (gain - 1) (mu_ref - pivot), small
    expected_bias = (0.85 - 1.0) * (body["mu_ref"] - MU_PIVOT)
    assert c["bias_mu"] == pytest.approx(expected_bias, abs=0.01)
    assert c["flagged"] and any(r.startswith("gain 0.85") for r in c["reasons"])
    assert not by_truck(body)["plow-a"]["flagged"]


def test_too_few_pairs_are_not_judged(
    client: TestClient, accounts: Accounts, session: Session, settings: Settings
) -> None:
    drive_fleet(client, accounts, FLEET, range(1))  # one round: 20 cells, 60 pairs for d
    map_refresh.refresh_pending(session, settings.mu_threshold)
    window = Window(START - timedelta(minutes=1), START + timedelta(hours=4))
    strict = CalibrationConfig(min_pairs=100)
    wheels = {w.truck_name: w for w in fleet_calibration.calibrate(session, window, strict).wheels}
    assert wheels["plow-d"].bias_mu == pytest.approx(0.08, abs=0.015)
    assert not wheels["plow-d"].flagged
    assert wheels["plow-d"].reasons == ["not judged: 60 pairs, 100 needed"]
    assert fleet_calibration.flagged_trucks(session, window, strict) == []
    [flagged] = fleet_calibration.flagged_trucks(session, window, CalibrationConfig())
    assert flagged.truck_name == "plow-d" and flagged.pairs == 60


def test_passes_hours_apart_are_not_paired(client: TestClient, accounts: Accounts) -> None:
    # each truck 40 minutes after the other: never two in one 30-minute bucket
    drive_fleet(client, accounts, FLEET, range(1), gap_s=2400.0)
    body = calibration(client, accounts)
    assert body["wheels"] == [] and body["passes"] == 0


def test_flagged_endpoint_lists_the_drifting_truck(
    client: TestClient, accounts: Accounts, fleet: dict[str, Any]
) -> None:
    r = client.get(
        "/api/v1/fleet/calibration/flagged",
        params=WINDOW,
        headers=accounts.headers(Role.SUPERVISOR),
    )
    assert r.status_code == 200, r.text
    [only] = r.json()
    assert only["truck_name"] == "plow-d" and only["pairs"] == 3 * 20 * ROUNDS


@pytest.mark.parametrize(
    ("params", "field"),
    [
        ({"since": "2026-01-02T00:00:00Z", "until": "2026-01-01T00:00:00Z"}, "since"),
        ({"since": "2025-01-01T00:00:00Z", "until": "2025-03-01T00:00:00Z"}, "since"),
        ({"since": "yesterday"}, "since"),
        ({"until": "2026-01-01T00:00:00"}, "until"),  # naive: ambiguous
    ],
)
def test_bad_windows_are_refused_by_name(
    client: TestClient, accounts: Accounts, params: dict[str, str], field: str
) -> None:
    r = client.get(
        "/api/v1/fleet/calibration", params=params, headers=accounts.headers(Role.SUPERVISOR)
    )
    assert r.status_code == 422, r.text
    assert field in [e["field"] for e in r.json()["errors"]]


ROLES_MATRIX = [
    ("GET", "/api/v1/fleet/calibration", {Role.ADMIN, Role.OPERATOR, Role.SUPERVISOR}),
    ("GET", "/api/v1/fleet/calibration/flagged", {Role.ADMIN, Role.OPERATOR, Role.SUPERVISOR}),
    ("GET", "/api/v1/fleet/calibration/corrections", {Role.ADMIN, Role.OPERATOR, Role.SUPERVISOR}),
    ("POST", "/api/v1/fleet/calibration/trucks/{truck_id}/accept", {Role.ADMIN}),
    ("DELETE", "/api/v1/fleet/calibration/trucks/{truck_id}/correction", {Role.ADMIN}),
]


@pytest.mark.parametrize("role", [*Role, None], ids=lambda r: r.value if r else "anonymous")
def test_roles_of_every_calibration_endpoint(
    app: FastAPI, client: TestClient, accounts: Accounts, role: Role | None
) -> None:
    documented = {
        (m.upper(), p)
        for p, ops in app.openapi()["paths"].items()
        if p.startswith("/api/v1/fleet/calibration")
        for m in ops
    }
    assert documented == {(m, p) for m, p, _ in ROLES_MATRIX}, "list every endpoint here"
    accounts.truck("plow-a")
    tid = accounts.truck_ids["plow-a"]
    for method, template, allowed in ROLES_MATRIX:
        json = {"since": WINDOW["since"], "until": WINDOW["until"]} if method == "POST" else None
        r = client.request(
            method, template.format(truck_id=tid), json=json, headers=accounts.headers(role)
        )
        where = f"{method} {template} as {role}"
        if role is None:
            assert r.status_code == 401, where
        elif role in allowed:
            assert r.status_code not in (401, 403), f"{where}: {r.text}"
        else:
            assert r.status_code == 403, where


def test_reading_needs_a_user_and_accepting_an_admin(
    client: TestClient, accounts: Accounts
) -> None:
    assert client.get("/api/v1/fleet/calibration").status_code == 401
    truck = accounts.headers(Role.TRUCK, "plow-a")
    assert client.get("/api/v1/fleet/calibration", headers=truck).status_code == 403
    accounts.truck("plow-a")
    tid = accounts.truck_ids["plow-a"]
    body = {"since": WINDOW["since"], "until": WINDOW["until"]}
    url = f"/api/v1/fleet/calibration/trucks/{tid}/accept"
    assert client.post(url, json=body, headers=accounts.headers(Role.OPERATOR)).status_code == 403
    admin = accounts.headers(Role.ADMIN)
    assert client.post(url, json={**body, "extra": 1}, headers=admin).status_code == 422
    missing = client.post("/api/v1/fleet/calibration/trucks/99999/accept", json=body, headers=admin)
    assert missing.status_code == 404
    none = client.post(url, json=body, headers=admin)  # no shared road yet
    assert none.status_code == 409 and "shared no road piece" in none.json()["detail"]


def test_accepted_correction_reaches_the_package_and_new_data_read_true(
    client: TestClient, accounts: Accounts, fleet: dict[str, Any]
) -> None:
    d_id = accounts.truck_ids["plow-d"]
    admin = accounts.headers(Role.ADMIN, "chief")
    few = client.post(
        f"/api/v1/fleet/calibration/trucks/{accounts.truck_ids['plow-a']}/accept",
        json={"since": WINDOW["since"], "until": iso(START + timedelta(minutes=5))},
        headers=admin,
    )
    assert few.status_code == 409 and "pairs" in few.json()["detail"]  # the first pieces only
    truck = accounts.headers(Role.TRUCK, "plow-d")
    before = client.get("/api/v1/routes/packages/mine", headers=truck).json()
    assert before["wheel_correction"] is None
    r = client.post(
        f"/api/v1/fleet/calibration/trucks/{d_id}/accept",
        json={"since": WINDOW["since"], "until": WINDOW["until"]},
        headers=admin,
    )
    assert r.status_code == 201, r.text
    corr = r.json()
    assert corr["calibration_id"] == f"fleet-{corr['id']}"
    assert corr["base_calibration_id"] is None and corr["accepted_by"] == "chief"
    assert corr["gain"] == pytest.approx(1.0, abs=0.04)
    assert corr["gain"] * 0.68 + corr["offset_mu"] == pytest.approx(0.60, abs=0.015)

    pkg = client.get("/api/v1/routes/packages/mine", headers=truck)
    assert pkg.status_code == 200
    assert pkg.json()["version"] == before["version"] + 1  # a change the truck fetches
    advice = pkg.json()["wheel_correction"]
    assert advice["calibration_id"] == corr["calibration_id"]
    assert advice["gain"] == corr["gain"] and advice["offset_mu"] == corr["offset_mu"]
    other = client.get(
        "/api/v1/routes/packages/mine", headers=accounts.headers(Role.TRUCK, "plow-a")
    )
    assert other.json()["wheel_correction"] is None

    # the truck applies it: a later round's data carry the new id and the fleet's μ
    fixed = Wheel("plow-d", calibration_id=corr["calibration_id"])
    headers = {w.name: accounts.headers(Role.TRUCK, w.name) for w in FLEET}
    for k in (ROUNDS, ROUNDS + 1):
        drive_round(client, headers, [*FLEET[:3], fixed], START + timedelta(hours=k), k)
    body = calibration(client, accounts)
    d_wheels = {w["calibration_id"]: w for w in body["wheels"] if w["truck_name"] == "plow-d"}
    assert set(d_wheels) == {None, corr["calibration_id"]}
    assert d_wheels[None]["flagged"] and not d_wheels[None]["current"]
    new = d_wheels[corr["calibration_id"]]
    assert new["current"] and not new["flagged"] and abs(new["bias_mu"]) < 0.015

    # withdrawn: recorded, and the package carries none
    gone = client.delete(f"/api/v1/fleet/calibration/trucks/{d_id}/correction", headers=admin)
    assert gone.status_code == 204
    assert (
        client.get("/api/v1/routes/packages/mine", headers=truck).json()["wheel_correction"] is None
    )
    [rec] = client.get(
        "/api/v1/fleet/calibration/corrections",
        params={"truck_id": d_id},
        headers=accounts.headers(Role.SUPERVISOR),
    ).json()
    assert rec["revoked_by"] == "chief" and rec["revoked_at"] is not None
    again = client.delete(f"/api/v1/fleet/calibration/trucks/{d_id}/correction", headers=admin)
    assert again.status_code == 404


def test_the_fit_recovers_bias_and_gain_despite_outliers() -> None:
    rng = np.random.default_rng(7)
    n_cells, bias, gain = 300, np.array([0.0, 0.01, -0.01, 0.1]), np.array([1.0, 1.0, 1.0, 0.9])
    m = rng.uniform(0.2, 0.9, n_cells)
    cell = np.repeat(np.arange(n_cells), 4)
    unit = np.tile(np.arange(4), n_cells)
    mu = m[cell] + bias[unit] + (gain[unit] - 1.0) * (m[cell] - 0.5)
    mu = mu + rng.normal(0.0, 0.02, mu.size)
    wild = rng.random(mu.size) < 0.03
    mu[wild] += rng.choice([-0.4, 0.4], int(wild.sum()))  # a stone, a puddle
    passes = wheel_fit.Passes(cell, unit, mu, 4)
    fit = wheel_fit.fit(passes)
    # the median wheel is the reference (of 4: the mean of the middle two)
    at_ref = bias + (gain - 1.0) * (fit.mu_ref - 0.5)
    expected = at_ref - np.median(at_ref)
    # plain least squares (no Huber weights) misses by 0.006 μ and 0.037 in gain here
    np.testing.assert_allclose(fit.bias_mu, expected, atol=0.005)
    np.testing.assert_allclose(fit.gain, gain, atol=0.025)
    # the robust scale is the noise's, about a cell mean of 4 (sqrt(3/4)), not the outliers'
    assert fit.scale_mu == pytest.approx(0.02 * np.sqrt(3 / 4), rel=0.25)


def test_a_window_with_too_many_passes_is_refused_not_fitted(
    client: TestClient, accounts: Accounts, monkeypatch: pytest.MonkeyPatch
) -> None:
    drive_fleet(client, accounts, FLEET, range(1))  # 80 passes
    monkeypatch.setattr(fleet_calibration, "MAX_PASSES", 50)
    r = client.get(
        "/api/v1/fleet/calibration", params=WINDOW, headers=accounts.headers(Role.SUPERVISOR)
    )
    assert r.status_code == 422, r.text
    assert "80 passes" in r.json()["detail"] and r.json()["errors"][0]["field"] == "since"


def test_the_alert_worker_raises_one_wheel_alert_for_the_drifting_truck(
    app: FastAPI, session: Session, fleet: dict[str, Any]
) -> None:
    """The worker re-fits the wheels every ``alert_wheel_check_s`` of its (driven) clock and
    alerts the flagged one once per day, however often it looks."""
    now = START + timedelta(hours=4)
    clock = {"now": now}
    settings = app.state.settings.model_copy(update={"alert_wheel_check_s": 3600.0})
    worker = AlertWorker(app.state.session_factory, settings, clock=lambda: clock["now"])
    try:

        def wheel_alerts() -> list[tuple[str | None, dict[str, Any]]]:
            session.expire_all()
            rows = session.execute(
                select(Truck.name, Alert.details)
                .join(Truck, Truck.id == Alert.truck_id)
                .where(Alert.kind == AlertKind.WHEEL_FLAGGED.value)
            ).all()
            return [(name, details) for name, details in rows]

        new, _ = worker.run_once()
        [(name, details)] = wheel_alerts()
        assert new == 1 and name == "plow-d"
        assert details["bias"] == pytest.approx(0.08, abs=0.02) and details["pairs"] >= 30
        clock["now"] = now + timedelta(minutes=10)  # too soon to re-fit
        assert worker.run_once()[0] == 0
        clock["now"] = now + timedelta(hours=2)  # re-fitted, the same day: no second alert
        assert worker.run_once()[0] == 0 and len(wheel_alerts()) == 1
    finally:
        worker.stop()
