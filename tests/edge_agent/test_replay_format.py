"""mu.csv's rows, formatted in bulk, are the rows a per-row f-string gives (spec run-log-v1.md)."""

from __future__ import annotations

import numpy as np

from frictionlab.replay import _mu_text
from tests.edge_agent.conftest import T0


def _one_by_one(t: np.ndarray, mu: np.ndarray, lat: np.ndarray, lon: np.ndarray) -> str:
    rows = []
    for a, m, la, lo in zip(t.tolist(), mu.tolist(), lat.tolist(), lon.tolist(), strict=True):
        pos = "," if np.isnan(la) or np.isnan(lo) else f"{la:.7f},{lo:.7f}"
        rows.append(f"{a:.3f},{m:.4f},{pos}\n")
    return "".join(rows)


def test_bulk_rows_equal_row_by_row_formatting() -> None:
    rng = np.random.default_rng(3)
    n = 5000
    t = T0 + np.arange(n) * 0.02
    mu = rng.uniform(-0.01, 1.0, n)
    mu[::11] = -0.0
    mu[::13] = 0.00005  # a tie in decimal, not in binary
    lat = 44.97 + rng.uniform(0.0, 0.01, n)
    lon = -93.2 + rng.uniform(0.0, 0.01, n)
    lat[:40] = np.nan  # before the first fix
    lon[2000:2100] = np.nan  # an outage
    lat[4999] = np.nan  # the last row alone
    text = _mu_text(t, mu, lat, lon)
    assert text == _one_by_one(t, mu, lat, lon)
    assert text.count(",,\n") == 40 + 100 + 1
    assert "-0.0000" in text


def test_no_rows() -> None:
    empty = np.array([])
    assert _mu_text(empty, empty, empty, empty) == ""
