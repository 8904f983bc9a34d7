"""Delay model of the closed loop: available time, untreated length, what look-ahead buys.

Reproduces the report's Table 2.1 (eq. 2.1, ``T_available = L / V``) and Figure 3.20
(untreated length of an ice patch vs truck speed, §3.5) from the landing model of
:mod:`edge_agent.control.landing`:

* A patch the friction wheel finds is detected ``detection_delay_s`` after the wheel
  enters it; the applicator's material then lands ``delay_s`` later, a conventional
  spinner's a further ``v * t_fall`` forward. The signed *distance delay* (Fig 3.20's
  ordinate; positive = that many metres of the patch untreated) is::

      delay_m(v) = v * (detection_delay_s + delay_s + t_fall) - L

* With look-ahead the patch is a known spot of the route package: the controller
  switches ahead of it by distance, so the untreated length no longer grows with speed;
  what remains is the position error not absorbed by the switching margin,
  ``max(0, gps_error_m - lookahead_margin_m)``.

Default parameters: L = 6 m (Table 2.1), detection delay 150 ms (§3.4, Fig 3.19), and
an applicator delay of 0.387 s fitted so the zero-velocity system's untreated length is
zero at 25 mph, as Fig 3.20 reports. The report also says the zero-velocity applicator
alone had no delay at 26 mph (§3.3); under a constant-delay model both statements cannot
hold together with a 150 ms detection delay, so the fit keeps the closed-loop one. The
conventional spinner's drop height (1.35 m) is fitted to its 20 ft lag at 26 mph (§3.3).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from domain.vocabulary import ApplicatorKind
from edge_agent.control.landing import DROP_HEIGHT_DEFAULT_M, LandingModel

MPS_PER_MPH = 0.44704
FT_PER_M = 1 / 0.3048

TABLE_2_1_MPH = (20, 30, 40, 50)
"""Speeds of the report's Table 2.1."""

REPORT_POINTS = (
    # (speed mph, distance delay m, label): the numbers the report's text states
    (25.0, 0.0, "report §3.5: system zero delay at ~25 mph"),
    (26.0, 20 / FT_PER_M, "report §3.3: conventional +20 ft at ~26 mph"),
)


@dataclass(frozen=True)
class CoverageParams:
    """The closed loop's delays; lengths in metres, times in seconds."""

    wheel_to_applicator_m: float = 6.0
    detection_delay_s: float = 0.15
    applicator_delay_s: float = 0.387
    drop_height_m: float = DROP_HEIGHT_DEFAULT_M
    gps_error_m: float = 3.0
    lookahead_margin_m: float = 3.0

    def model(self, kind: ApplicatorKind) -> LandingModel:
        return LandingModel(
            self.wheel_to_applicator_m, kind, self.applicator_delay_s, self.drop_height_m
        )


def available_time_s(wheel_to_applicator_m: float, speed_mps: float) -> float:
    """Eq. 2.1: time from the wheel reaching a transition to the applicator reaching it."""
    if speed_mps <= 0:
        return math.inf
    return wheel_to_applicator_m / speed_mps


def distance_delay_m(speed_mps: float, model: LandingModel, detection_delay_s: float) -> float:
    """Fig 3.20's signed distance delay: where the first material lands, from the patch start."""
    return speed_mps * (detection_delay_s + model.delay_s + model.fall_time_s) - (
        model.wheel_to_applicator_m
    )


def untreated_m(speed_mps: float, model: LandingModel, detection_delay_s: float) -> float:
    """Metres at the start of a wheel-found patch that get no material (>= 0)."""
    return max(0.0, distance_delay_m(speed_mps, model, detection_delay_s))


def lookahead_untreated_m(params: CoverageParams) -> float:
    """Untreated metres of a known spot treated by look-ahead (independent of speed)."""
    return max(0.0, params.gps_error_m - params.lookahead_margin_m)


@dataclass(frozen=True)
class CoverageRow:
    speed_mph: float
    available_ms: float
    untreated_zero_velocity_m: float
    untreated_conventional_m: float
    untreated_lookahead_m: float


def coverage_rows(params: CoverageParams, speeds_mph: Sequence[float]) -> list[CoverageRow]:
    zv = params.model(ApplicatorKind.ZERO_VELOCITY)
    conv = params.model(ApplicatorKind.CONVENTIONAL)
    rows = []
    for mph in speeds_mph:
        v = mph * MPS_PER_MPH
        rows.append(
            CoverageRow(
                speed_mph=mph,
                available_ms=1000 * available_time_s(params.wheel_to_applicator_m, v),
                untreated_zero_velocity_m=untreated_m(v, zv, params.detection_delay_s),
                untreated_conventional_m=untreated_m(v, conv, params.detection_delay_s),
                untreated_lookahead_m=lookahead_untreated_m(params),
            )
        )
    return rows


def render_markdown(params: CoverageParams, speeds_mph: Sequence[float], png_name: str) -> str:
    """The tables and the figure reference, as a markdown document."""
    zv = params.model(ApplicatorKind.ZERO_VELOCITY)
    conv = params.model(ApplicatorKind.CONVENTIONAL)
    lines = [
        "# Coverage: available time and untreated length vs speed",
        "",
        "Generated by `edge-agent coverage` (edge_agent/coverage.py). Parameters: "
        f"L = {params.wheel_to_applicator_m:g} m, detection delay "
        f"{1000 * params.detection_delay_s:.0f} ms, applicator delay "
        f"{1000 * params.applicator_delay_s:.0f} ms, conventional spinner drop height "
        f"{params.drop_height_m:g} m (fall {1000 * conv.fall_time_s:.0f} ms), GPS error "
        f"{params.gps_error_m:g} m, look-ahead margin {params.lookahead_margin_m:g} m.",
        "",
        "## Table 2.1: available time for L = "
        f"{params.wheel_to_applicator_m:g} m (eq. 2.1, T = L/V)",
        "",
        "| truck speed [mph] | available time [ms] |",
        "| ---: | ---: |",
    ]
    for mph in TABLE_2_1_MPH:
        ms = 1000 * available_time_s(params.wheel_to_applicator_m, mph * MPS_PER_MPH)
        lines.append(f"| {mph} | {ms:.0f} |")
    lines += [
        "",
        "## Figure 3.20: untreated length at the start of a patch the wheel finds",
        "",
        "| speed [mph] | available [ms] | zero-velocity [m] | conventional [m] "
        "| with look-ahead [m] |",
        "| ---: | ---: | ---: | ---: | ---: |",
    ]
    for r in coverage_rows(params, speeds_mph):
        lines.append(
            f"| {r.speed_mph:g} | {r.available_ms:.0f} | {r.untreated_zero_velocity_m:.2f} "
            f"| {r.untreated_conventional_m:.2f} | {r.untreated_lookahead_m:.2f} |"
        )
    lines += [
        "",
        "Highest speed at which the wheel alone covers a patch from its first metre: "
        f"zero-velocity {_speed(zv.cover_speed_mps(params.detection_delay_s))}, "
        f"conventional {_speed(conv.cover_speed_mps(params.detection_delay_s))} "
        f"(applicator alone, no detection delay: zero-velocity "
        f"{_speed(zv.cover_speed_mps())}, conventional {_speed(conv.cover_speed_mps())}).",
        "",
        "With look-ahead the fleet's known spots are switched for by distance ahead of the "
        "wheel, so their untreated length does not grow with speed: it is the GPS error "
        "that the switching margin does not absorb. The price is material laid over the "
        "margin before the spot.",
        "",
        f"![untreated length vs speed]({png_name})",
        "",
    ]
    return "\n".join(lines)


def _speed(speed_mps: float) -> str:
    return f"{speed_mps / MPS_PER_MPH:.1f} mph ({speed_mps:.2f} m/s)"


def plot(params: CoverageParams, path: Path, max_mph: float = 50.0) -> None:
    """Fig 3.20 redrawn: signed distance delay vs speed for both kinds and look-ahead."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    mph = np.linspace(5.0, max_mph, 91)
    v = mph * MPS_PER_MPH
    fig, ax = plt.subplots(figsize=(8, 5), dpi=110)
    styles = {ApplicatorKind.ZERO_VELOCITY: "tab:blue", ApplicatorKind.CONVENTIONAL: "tab:red"}
    for kind, colour in styles.items():
        model = params.model(kind)
        name = kind.value.replace("_", "-")
        alone = [distance_delay_m(x, model, 0.0) for x in v]
        total = [distance_delay_m(x, model, params.detection_delay_s) for x in v]
        ax.plot(mph, alone, "--", color=colour, label=f"{name} applicator alone")
        ax.plot(
            mph,
            total,
            "-",
            color=colour,
            label=f"{name} + detection ({1000 * params.detection_delay_s:.0f} ms)",
        )
    ax.plot(
        mph,
        np.full_like(mph, lookahead_untreated_m(params)),
        "-",
        color="tab:green",
        linewidth=3,
        alpha=0.7,
        label=(
            f"look-ahead, untreated (GPS ±{params.gps_error_m:g} m, "
            f"margin {params.lookahead_margin_m:g} m)"
        ),
    )
    for point_mph, delay, label in REPORT_POINTS:
        ax.plot([point_mph], [delay], "ko", markersize=6)
        ax.annotate(label, (point_mph, delay), textcoords="offset points", xytext=(6, -12))
    ax.axhline(0.0, color="black", linewidth=1)
    ax.set_xlabel("truck speed [mph]")
    ax.set_ylabel("distance delay [m]  (> 0: untreated start of the patch)")
    ax.set_title(f"Closed-loop coverage, L = {params.wheel_to_applicator_m:g} m (report Fig 3.20)")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="upper left", fontsize=8)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
