"""Where de-icing material lands: the applicator's delay and throw, in distance (report §3.3).

One model for both sides: the truck's controller schedules its switching with it
(``edge_agent.control``), the server judges from it whether a slippery spot was treated
(``server.services.map_refresh``). Road positions are distances along the road in
metres, in the same coordinate as the friction wheel's odometer ``s_m``. The applicator
sits ``wheel_to_applicator_m`` (L) behind the wheel.

Model (report §3.3, Figure 3.14):

* ``delay_s`` is the applicator's hardware delay as the report measures it: the time
  from the command until material reaches the road, *expressed where it lands*. For a
  zero-velocity applicator the material has no ground speed, so it lands where the
  applicator is ``delay_s`` after the command::

      x_land = s_wheel - L + v * delay_s

* A conventional spinner turning slowly leaves the particles with the truck's forward
  speed ``v`` while they fall from the spinner's height ``h``. Free fall takes
  ``t_fall = sqrt(2 h / g)``, so they land ``throw = v * t_fall`` further forward; the
  report calls ``L - throw`` the truck's *effective length*::

      x_land = s_wheel - L + v * (delay_s + t_fall)

  The spinner's own angular velocity is neglected, as in the report.

The default drop height (1.35 m) is fitted to the report's measurement: at about 26 mph
the conventional applicator's first sand lay 20 ft (6.1 m) further on than the
zero-velocity applicator's (§3.3), which at 11.6 m/s is a fall of 0.525 s. Measure your
own truck's spinner height and put it in the configuration.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from domain.units import STANDARD_GRAVITY_MS2
from domain.vocabulary import CONVENTIONAL_DROP_HEIGHT_M_DEFAULT, ApplicatorKind

DROP_HEIGHT_DEFAULT_M = CONVENTIONAL_DROP_HEIGHT_M_DEFAULT
"""Fall height of a conventional spinner fitted to report §3.3 (20 ft at 26 mph)."""


@dataclass(frozen=True)
class LandingModel:
    """The truck's geometry and its applicator: where a command's material lands."""

    wheel_to_applicator_m: float
    applicator_kind: ApplicatorKind
    delay_s: float
    drop_height_m: float = DROP_HEIGHT_DEFAULT_M

    def __post_init__(self) -> None:
        if not self.wheel_to_applicator_m >= 0:
            raise ValueError(
                f"wheel_to_applicator_m must be >= 0, got {self.wheel_to_applicator_m}"
            )
        if not self.delay_s >= 0:
            raise ValueError(f"applicator delay_s must be >= 0, got {self.delay_s}")
        if not self.drop_height_m >= 0:
            raise ValueError(f"drop_height_m must be >= 0, got {self.drop_height_m}")

    @property
    def fall_time_s(self) -> float:
        """Free-fall time from the spinner, ``sqrt(2h/g)``; 0 for a zero-velocity applicator."""
        if self.applicator_kind is ApplicatorKind.ZERO_VELOCITY:
            return 0.0
        return math.sqrt(2.0 * self.drop_height_m / STANDARD_GRAVITY_MS2)

    def throw_m(self, speed_mps: float) -> float:
        """Forward throw of a conventional spinner at ``speed_mps`` (0 for zero-velocity)."""
        return max(speed_mps, 0.0) * self.fall_time_s

    @property
    def landing_delay_s(self) -> float:
        """Command to material on the road, counted where it lands: ``delay_s + t_fall``.

        At constant speed material commanded at t lands at ``s_wheel(t + landing_delay_s)
        - L`` (a spinner's material keeps the truck's speed while it falls).
        """
        return self.delay_s + self.fall_time_s

    def lead_m(self, speed_mps: float) -> float:
        """How far the wheel is ahead of the point where a command issued now lands.

        ``lead = L - v * (delay_s + t_fall)``; negative when the truck is so fast that
        material lands ahead of the wheel's present position.
        """
        return self.wheel_to_applicator_m - max(speed_mps, 0.0) * (self.delay_s + self.fall_time_s)

    def landing_m(self, s_wheel_m: float, speed_mps: float) -> float:
        """Road position where material commanded now lands (constant speed assumed)."""
        return s_wheel_m - self.lead_m(speed_mps)

    def cover_speed_mps(self, detection_delay_s: float = 0.0) -> float:
        """Highest speed at which a patch the wheel finds is covered from its first metre.

        Solves ``v * (detection_delay_s + delay_s + t_fall) = L`` (report §3.5, Fig 3.20).
        """
        total_s = detection_delay_s + self.delay_s + self.fall_time_s
        if total_s <= 0:
            return math.inf
        return self.wheel_to_applicator_m / total_s
