"""The truck applies the fleet's wheel correction its route package carries (issue 18).

Only a correction made for the truck's own calibration is applied; the data observed
under it carry the correction's calibration id, and what was observed before it arrived
keeps the id it was measured with.
"""

from __future__ import annotations

from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from edge_agent.runtime.route import ZoneTracker, parse_package
from tests.edge_agent.test_runtime import batches, drive, rig
from tests.edge_agent.test_runtime_data import Drive, package

ADVICE = {
    "calibration_id": "fleet-7",
    "base_calibration_id": None,
    "gain": 1.05,
    "offset_mu": -0.1,
    "bias_mu": 0.06,
    "pairs": 180,
    "accepted_at": datetime(2026, 12, 1, tzinfo=UTC).isoformat(),
    "accepted_by": "chief",
}


def with_advice(**changes: Any) -> dict[str, Any]:
    return {**package([]), "wheel_correction": {**ADVICE, **changes}}


def observed(tmp_path: Path, pkg: dict[str, Any] | None) -> tuple[np.ndarray, set[str | None]]:
    r = rig(tmp_path, pkg)
    drive(r, Drive(duration_s=6.0))
    got = batches(r.outbox)
    return np.array([o.mu for b in got for o in b.observations]), {b.calibration_id for b in got}


def test_accepted_correction_changes_reported_mu_and_calibration_id(tmp_path: Path) -> None:
    raw, raw_ids = observed(tmp_path / "raw", package([]))
    fixed, fixed_ids = observed(tmp_path / "fixed", with_advice())
    assert raw_ids == {None} and fixed_ids == {"fleet-7"}
    # the same drive, the same estimator: every observation mapped by gain·μ + offset
    np.testing.assert_allclose(fixed, np.clip(1.05 * raw - 0.1, 0.0, 1.5), atol=1e-9)


def test_a_correction_for_another_calibration_is_not_applied(tmp_path: Path) -> None:
    raw, _ = observed(tmp_path / "raw", package([]))
    other, ids = observed(tmp_path / "other", with_advice(base_calibration_id="cal-2025"))
    assert ids == {None}
    np.testing.assert_allclose(other, raw, atol=1e-9)


def test_a_correction_arriving_mid_run_splits_the_data_by_calibration_id(
    tmp_path: Path,
) -> None:
    r = rig(tmp_path, package([]))

    def refresh() -> None:
        r.agent.set_route(ZoneTracker(parse_package(with_advice())), "version 4")

    drive(r, Drive(duration_s=8.0), at={4.0: refresh})
    got = batches(r.outbox)
    ids = [b.calibration_id for b in got]
    assert ids[0] is None and ids[-1] == "fleet-7"
    assert ids == sorted(ids, key=lambda i: i is not None)  # never back to the old id
    before = [o.t for b in got if b.calibration_id is None for o in b.observations]
    after = [o.t for b in got if b.calibration_id == "fleet-7" for o in b.observations]
    assert before and after and max(before) < min(after)
    # withdrawn (the package carries none): back to the truck's own calibration
    r.agent.set_route(ZoneTracker(parse_package(package([]))), "version 5")
    assert r.agent.calibration_id is None and r.agent.observe.correction is None


def test_the_advice_refuses_an_absurd_correction() -> None:
    with pytest.raises(ValueError, match="gain"):
        parse_package(with_advice(gain=3.0))
