"""``edge-agent validate`` on one library scenario: report, figures, the targets' table."""

from __future__ import annotations

from pathlib import Path

from typer.testing import CliRunner

from edge_agent.cli import _register, app

_register()
runner = CliRunner()


def test_validate_one_scenario_writes_report_and_figures(tmp_path: Path) -> None:
    out = tmp_path / "val"
    res = runner.invoke(
        app,
        [
            "validate",
            "--out",
            str(out),
            "--scenario",
            "slippery_sheet_delay",
            "--method",
            "lms",
            "--method",
            "lowpass",
            "--no-heldout",
        ],
    )
    assert res.exit_code == 0, res.output
    text = (out / "report.md").read_text()
    assert "| slippery_sheet_delay | lms | 1 | 0 | 0 |" in text  # one patch, found, no alarm
    assert "| slippery_sheet_delay | lowpass |" in text
    assert (out / "slippery_sheet_delay.png").stat().st_size > 10_000
    assert (out / "slippery_sheet_delay-onset.png").is_file()
    assert "0 missed" in res.output


def test_validate_rejects_unknown_scenario_and_method(tmp_path: Path) -> None:
    res = runner.invoke(app, ["validate", "--out", str(tmp_path), "--scenario", "nope"])
    assert res.exit_code == 2 and "not a library scenario" in res.output
    res = runner.invoke(app, ["validate", "--out", str(tmp_path), "--method", "magic"])
    assert res.exit_code == 2 and "--method" in res.output
