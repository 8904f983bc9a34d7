"""The simulated truck: its friction-wheel assembly, sensors and GPS, with shared defaults.

Every scenario starts from :class:`TruckParams` ``()`` and overrides what it needs in its
``[truck]`` table. The defaults describe a single-axle plow with the report's friction
wheel: 900 N static load (the spec's example), 6 degrees slip angle, 6 m to a
zero-velocity applicator (Table 2.1), a body bounce mode near 1.6 Hz and a friction-wheel
hop mode near 10 Hz (Figure 2.5). ``docs/simulator.md`` argues each number.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from domain.vocabulary import ApplicatorKind


@dataclass(frozen=True)
class TruckParams:
    """Physical and sensor parameters of one instrumented truck (SI units in the names)."""

    truck_id: str = "plow-17"
    # -- what meta.json says, and the truth behind it ---------------------------------
    vertical_load_n: float = 900.0
    """True static load the pneumatic servo holds on the friction wheel."""
    meta_load_error: float = 0.0
    """Relative error of the load written to meta.json (0.03: meta says 3 % more)."""
    slip_angle_deg: float = 6.0
    wheel_to_applicator_m: float = 6.0
    applicator_kind: str = ApplicatorKind.ZERO_VELOCITY.value
    applicator_delay_s: float = 0.25
    # -- truck body: a quarter-truck at the friction wheel's station ----------------------
    body_mass_kg: float = 2500.0
    body_freq_hz: float = 1.6
    """Body bounce on the suspension (1-2 Hz band of Figure 2.5)."""
    body_damping: float = 0.25
    axle_mass_kg: float = 350.0
    truck_tire_stiffness_n_per_m: float = 1.0e6
    track_coherence_wavelength_m: float = 5.0
    """Road wavelength at which the truck's wheel tracks and the friction wheel's track are
    half coherent: longer waves lift both alike, shorter ones differ."""
    # -- friction-wheel assembly --------------------------------------------------------
    wheel_mass_kg: float = 30.0
    """Vertically moving mass: tyre, rim, hub and the lower arm."""
    tire_stiffness_n_per_m: float = 1.0e5
    tire_damping_ns_per_m: float = 150.0
    arm_stiffness_n_per_m: float = 2.0e4
    """Pneumatic actuator and arm bushings between the wheel and the truck body."""
    arm_damping_ns_per_m: float = 600.0
    servo_bandwidth_hz: float = 0.1
    """The pressure servo restores the static load only this slowly (report §2.5)."""
    lateral_mass_kg: float = 40.0
    """Mass the load cell accelerates sideways with the truck (wheel assembly)."""
    relaxation_length_m: float = 0.2
    """Tyre lateral relaxation length: the side force follows changes within ~this distance."""
    load_sensitivity: float = 0.1
    """Relative drop of μ per unit relative load increase (tyre load sensitivity)."""
    contact_length_m: float = 0.1
    """Contact patch length: the tyre envelops road texture shorter than this."""
    # -- sensors ------------------------------------------------------------------------
    sample_rate_hz: float = 250.0
    loadcell_sign: int = -1
    """+1 or -1: the load cell's sign as mounted (the estimator must not assume one)."""
    loadcell_offset_n: float = 0.0
    loadcell_gain_error: float = 0.0
    """Relative gain error of the load cell and its amplifier (0.02: reads 2 % high)."""
    loadcell_noise_n: float = 3.0
    loadcell_delay_s: float = 0.008
    """Transport delay through the wheel's frame and the load-cell amplifier."""
    antialias_hz: float = 90.0
    """Corner of the 4th-order anti-alias filter in front of every ADC channel."""
    accel_noise_ms2: float = 0.05
    accel_bias_ms2: float = 0.0
    accel_body_coupling: float = 0.5
    """Where the vertical accelerometer sits on the wheel's frame, from the wheel centre (0)
    to the frame's hinge on the truck (1): how much of the body's 1-2 Hz motion it sees."""
    accel_lat_sign: int = 1
    """+1 or -1: the lateral accelerometer's sign relative to the load cell's positive axis."""
    accel_cross_axis: float = 0.05
    """Fraction of the wheel's vertical vibration the lateral and longitudinal axes see."""
    # -- GPS ---------------------------------------------------------------------------
    gps_error_m: float = 2.5
    """Standard deviation of the slowly wandering horizontal error, per axis."""
    gps_error_tau_s: float = 120.0
    """Correlation time of that error (first-order Gauss-Markov)."""
    gps_altitude_error_m: float = 4.0
    antenna_height_m: float = 3.0
    gps_quality: int = 1

    def validate(self) -> list[str]:
        """Problems with these parameters, each a sentence naming the key (empty: fine)."""
        problems: list[str] = []
        for key in ("loadcell_sign", "accel_lat_sign"):
            if getattr(self, key) not in (1, -1):
                problems.append(f"'{key}' must be +1 or -1, got {getattr(self, key)!r}")
        positive = (
            "vertical_load_n",
            "body_mass_kg",
            "body_freq_hz",
            "axle_mass_kg",
            "truck_tire_stiffness_n_per_m",
            "wheel_mass_kg",
            "tire_stiffness_n_per_m",
            "arm_stiffness_n_per_m",
            "lateral_mass_kg",
            "relaxation_length_m",
            "contact_length_m",
            "sample_rate_hz",
            "antialias_hz",
            "gps_error_tau_s",
            "track_coherence_wavelength_m",
        )
        for key in positive:
            if not getattr(self, key) > 0:
                problems.append(f"'{key}' must be > 0, got {getattr(self, key)!r}")
        nonneg = (
            "body_damping",
            "tire_damping_ns_per_m",
            "arm_damping_ns_per_m",
            "servo_bandwidth_hz",
            "loadcell_noise_n",
            "loadcell_delay_s",
            "accel_noise_ms2",
            "accel_cross_axis",
            "load_sensitivity",
            "gps_error_m",
            "gps_altitude_error_m",
            "wheel_to_applicator_m",
            "applicator_delay_s",
        )
        for key in nonneg:
            if not getattr(self, key) >= 0:
                problems.append(f"'{key}' must be >= 0, got {getattr(self, key)!r}")
        if not 0 <= self.accel_body_coupling <= 1:
            problems.append(
                f"'accel_body_coupling' must be in [0, 1], got {self.accel_body_coupling!r}"
            )
        if abs(self.meta_load_error) >= 0.5:
            problems.append(f"'meta_load_error' must be within ±0.5, got {self.meta_load_error!r}")
        k_series = self.body_mass_kg * (2 * math.pi * self.body_freq_hz) ** 2
        if k_series >= self.truck_tire_stiffness_n_per_m:
            problems.append(
                "'body_freq_hz' is too high for 'truck_tire_stiffness_n_per_m' and 'body_mass_kg'"
                " (the body cannot bounce faster than on its tyres alone)"
            )
        if self.antialias_hz >= self.sample_rate_hz * 2:
            problems.append("'antialias_hz' must be below the 1 kHz internal Nyquist limit")
        try:
            ApplicatorKind(self.applicator_kind)
        except ValueError:
            kinds = ", ".join(k.value for k in ApplicatorKind)
            problems.append(
                f"'applicator_kind' is {self.applicator_kind!r}, expected one of {kinds}"
            )
        return problems

    # -- derived quantities, for the docs and the tests -------------------------------------
    @property
    def wheel_hop_hz(self) -> float:
        """Undamped natural frequency of the friction wheel on tyre and arm springs."""
        k = self.tire_stiffness_n_per_m + self.arm_stiffness_n_per_m
        return math.sqrt(k / self.wheel_mass_kg) / (2 * math.pi)

    @property
    def meta_vertical_load_n(self) -> float:
        return self.vertical_load_n * (1 + self.meta_load_error)
