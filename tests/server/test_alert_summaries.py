"""Alert summaries are written from the alert's details (SI units) in the server's units,
and a row with odd or missing details still gets a sentence rather than an error."""

from __future__ import annotations

import pytest

from domain.units import UnitSystem
from server.services.alerts.summaries import summary

SPOT = {
    "route": "CR 14 west",
    "truck": "plow-102",
    "length_m": 58.5,
    "min_mu": 0.169,
    "seen_at": "2026-12-17T04:28:09.151319+00:00",
}


@pytest.mark.parametrize(
    ("units", "length"),
    [(UnitSystem.US, "192 ft"), (UnitSystem.METRIC, "58 m")],
)
def test_spot_length_in_the_servers_units(units: UnitSystem, length: str) -> None:
    assert summary("untreated_spot", SPOT, units) == (
        f"Untreated slippery spot on route CR 14 west: {length}, min μ 0.17, "
        "found by plow-102 at 04:28 UTC"
    )


def test_a_long_spot_goes_to_the_long_unit() -> None:
    long_spot = {**SPOT, "length_m": 1609.344}
    assert ": 1.0 mi," in summary("untreated_spot", long_spot, UnitSystem.US)
    assert ": 1.6 km," in summary("untreated_spot", long_spot, UnitSystem.METRIC)


def test_offline_and_wheel_summaries() -> None:
    offline = {
        "truck": "plow-1",
        "last_report_at": "2026-12-17T05:50:00+00:00",
        "offline_after_s": 600.0,
        "silent_s": 901.0,
    }
    assert summary("truck_offline", offline, UnitSystem.US) == (
        "Truck plow-1 has sent nothing for 15 min during its shift (last report 05:50 UTC)"
    )
    assert summary("wheel_flagged", {"truck": "plow-7", "bias": -0.05}, UnitSystem.US) == (
        "Friction wheel of plow-7 drifts from the fleet (bias -0.050)"
    )


@pytest.mark.parametrize(
    ("kind", "details", "says"),
    [
        ("untreated_spot", {}, "Untreated slippery spot on route ?: found by ?"),
        (
            "untreated_spot",
            {"length_m": "58", "seen_at": "yesterday"},
            "Untreated slippery spot on route ?: found by ?",
        ),
        (
            "truck_offline",
            {"truck": "plow-1"},
            "Truck plow-1 has sent nothing for 0 min during its shift",
        ),
        (
            "wheel_flagged",
            {"truck": "p", "bias": True},
            "Friction wheel of p drifts from the fleet",
        ),
        ("something_new", {"x": 1}, "something_new"),
    ],
)
def test_odd_details_still_read(kind: str, details: dict, says: str) -> None:
    assert summary(kind, details, UnitSystem.METRIC) == says
