"""The delay model: Table 2.1, Fig 3.20's distance delay, look-ahead, the command."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import typer
from typer.testing import CliRunner

from domain.vocabulary import ApplicatorKind
from edge_agent.commands import coverage as coverage_cmd
from frictionlab.coverage import (
    MPS_PER_MPH,
    CoverageParams,
    available_time_s,
    coverage_rows,
    distance_delay_m,
    lookahead_untreated_m,
    untreated_m,
)


def test_table_2_1_is_reproduced() -> None:
    report = {20: 671, 30: 447, 40: 336, 50: 268}  # report Table 2.1, ms for L ~ 6 m
    ours = {mph: round(1000 * available_time_s(6.0, mph * MPS_PER_MPH)) for mph in report}
    assert ours == report


def test_distance_delay_known_answers() -> None:
    p = CoverageParams(applicator_delay_s=0.3, drop_height_m=1.0, detection_delay_s=0.1)
    zv, conv = p.model(ApplicatorKind.ZERO_VELOCITY), p.model(ApplicatorKind.CONVENTIONAL)
    np.testing.assert_allclose(distance_delay_m(20.0, zv, 0.1), 20 * 0.4 - 6.0)
    fall = math.sqrt(2 / 9.80665)
    np.testing.assert_allclose(distance_delay_m(20.0, conv, 0.1), 20 * (0.4 + fall) - 6.0)
    assert untreated_m(5.0, zv, 0.1) == 0.0  # early enough: nothing untreated
    # zero untreated exactly at the cover speed, for both kinds
    for model in (zv, conv):
        v = model.cover_speed_mps(0.1)
        np.testing.assert_allclose(distance_delay_m(v, model, 0.1), 0.0, atol=1e-12)


def test_default_parameters_match_the_reports_statements() -> None:
    p = CoverageParams()
    zv, conv = p.model(ApplicatorKind.ZERO_VELOCITY), p.model(ApplicatorKind.CONVENTIONAL)
    # §3.5: the zero-velocity system covers the patch up to about 25 mph
    assert 24.5 < zv.cover_speed_mps(p.detection_delay_s) / MPS_PER_MPH < 25.5
    # §3.3: at ~26 mph the conventional spinner's sand lands 20 ft further than zero-velocity
    v26 = 26 * MPS_PER_MPH
    lag_m = distance_delay_m(v26, conv, 0.0) - distance_delay_m(v26, zv, 0.0)
    np.testing.assert_allclose(lag_m, 20 * 0.3048, rtol=0.02)


def test_lookahead_does_not_grow_with_speed() -> None:
    p = CoverageParams(gps_error_m=4.0, lookahead_margin_m=3.0)
    rows = coverage_rows(p, [20, 50])
    assert [r.untreated_lookahead_m for r in rows] == [1.0, 1.0]
    assert rows[1].untreated_zero_velocity_m > rows[0].untreated_zero_velocity_m
    assert lookahead_untreated_m(CoverageParams()) == 0.0


def test_coverage_command_writes_table_and_figure(tmp_path: Path) -> None:
    app = typer.Typer()
    app.callback()(lambda: None)
    coverage_cmd.register(app)
    out = tmp_path / "cov"
    res = CliRunner().invoke(app, ["coverage", "--out", str(out), "--detection-delay-s", "0.1"])
    assert res.exit_code == 0, res.output
    md = (out / "coverage.md").read_text()
    assert "| 20 | 671 |" in md and "| 50 | 268 |" in md
    assert "detection delay 100 ms" in md
    png = (out / "coverage.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 10_000
    bad = CliRunner().invoke(app, ["coverage", "--out", str(out), "--applicator-delay-s", "-1"])
    assert bad.exit_code == 2 and "applicator-delay-s" in bad.output


def test_coverage_writes_to_a_folder_that_shadows_no_package(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Issue 16: the default ./coverage/ made `import coverage` find the folder."""
    app = typer.Typer()
    app.callback()(lambda: None)
    coverage_cmd.register(app)
    monkeypatch.chdir(tmp_path)
    res = CliRunner().invoke(app, ["coverage"])
    assert res.exit_code == 0, res.output
    (made,) = [p for p in tmp_path.iterdir()]
    assert (made / "coverage.md").is_file()
    assert not made.name.isidentifier()  # can never be imported as a module
