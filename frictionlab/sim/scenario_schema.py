"""What a scenario file may say: pydantic models of its tables, and their conversion.

The tables are those of ``docs/simulator.md`` (``[road]``, ``[[surface]]``, ``[[bump]]``,
``[speed]``, ``[[weave]]``, ``[faults]``, ``[truck]``, ``[calibration]``). Every model
forbids unknown keys, takes numbers strictly (``"30"`` and ``true`` are not numbers) and
checks its bounds; :func:`frictionlab.sim.scenario.scenario_from_dict` turns a
``ValidationError`` into a :class:`~frictionlab.sim.scenario.ScenarioError` naming the file
and the key. :meth:`ScenarioFile.to_scenario` then builds the plain
:class:`~frictionlab.sim.model.Scenario` without further checks.

Distances are metres (``*_m``) or, where a key says so, feet (``*_ft``); a table gives one
of the two.
"""

from __future__ import annotations

import datetime as dt
from collections.abc import Mapping
from dataclasses import fields
from typing import Annotated, Any, Literal, Self

from pydantic import (
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Field,
    StrictInt,
    StrictStr,
    create_model,
    field_validator,
    model_validator,
)

from domain.fields import Flag, Number, Time
from edge_agent.gps.geo import destination
from frictionlab.sim.model import (
    FOOT,
    ISO_8608_GD0,
    MPH,
    SPEED_UNITS,
    SURFACE_MU,
    Bump,
    Calibration,
    Faults,
    Road,
    Scenario,
    Speed,
    Surface,
    Weave,
)
from frictionlab.sim.truck import TruckParams

Name = Annotated[StrictStr, Field(min_length=1)]
Metres = Annotated[Number, Field(ge=0)]
"""A distance along the road or a length, m (feet where the key ends ``_ft``)."""
Row = tuple[Number, Number]
"""``[a, b]``: a profile knot (distance or time, speed) or an interval (start_s, end_s)."""


def _one_or_many(value: Any) -> Any:
    """``[surface]`` (one table) reads like ``[[surface]]`` with one entry."""
    return [value] if isinstance(value, Mapping) else value


def _position(row: list[float], where: str = "") -> None:
    """Check a ``[lat, lon(, elevation_m)]`` row (WGS 84 degrees)."""
    if not -90 <= row[0] <= 90:
        raise ValueError(f"{where}latitude must be in [-90, 90] degrees, got {row[0]!r}")
    if not -180 <= row[1] <= 180:
        raise ValueError(f"{where}longitude must be in [-180, 180] degrees, got {row[1]!r}")


def _metres(m: float | None, ft: float | None) -> float | None:
    return ft * FOOT if ft is not None else m


class _Table(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class RoadTable(_Table):
    """``[road]``: a polyline, or a start, heading and length; roughness; default surface."""

    points: list[list[Number]] | None = None
    start: list[Number] | None = None
    heading_deg: Number = 90.0
    length_m: Annotated[Number, Field(ge=1)] | None = None
    elevation_m: Number = 280.0
    roughness: StrictStr = "B"
    roughness_gd0: Annotated[Number, Field(ge=0)] | None = None
    default_surface: Name = "dry_asphalt"
    default_mu: Annotated[Number, Field(ge=0, le=1.5)] | None = None
    curve_smoothing_m: Metres = 15.0

    @field_validator("points")
    @classmethod
    def _points(cls, rows: list[list[float]]) -> list[list[float]]:
        if len(rows) < 2:
            raise ValueError("needs at least two [lat, lon(, elevation_m)] rows")
        for i, row in enumerate(rows):
            if len(row) not in (2, 3):
                raise ValueError(f"[{i}] has {len(row)} numbers; give [lat, lon(, elevation_m)]")
            _position(row, f"[{i}] ")
        return rows

    @field_validator("start")
    @classmethod
    def _start(cls, start: list[float]) -> list[float]:
        if len(start) != 2:
            raise ValueError(f"must be [lat, lon], got {len(start)} numbers")
        _position(start)
        return start

    @field_validator("roughness")
    @classmethod
    def _roughness(cls, value: str) -> str:
        if value.upper() not in ISO_8608_GD0:
            raise ValueError(f"ISO 8608 class must be one of A-E, got {value!r}")
        return value.upper()

    @model_validator(mode="after")
    def _shape(self) -> Self:
        if self.points is None and self.start is None:
            raise ValueError("give 'points' (a polyline) or 'start' = [lat, lon]")
        if self.points is None and self.length_m is None:
            raise ValueError("length_m: is required with 'start'")
        if self.default_mu is None and self.default_surface not in SURFACE_MU:
            known = ", ".join(SURFACE_MU)
            raise ValueError(
                f"default_mu: is required for surface {self.default_surface!r} (known: {known})"
            )
        return self

    def to_road(self, surfaces: tuple[Surface, ...], bumps: tuple[Bump, ...]) -> Road:
        if self.points is not None:
            points = tuple(
                (r[0], r[1], r[2] if len(r) == 3 else self.elevation_m) for r in self.points
            )
        else:
            assert self.start is not None and self.length_m is not None  # _shape checked
            lat0, lon0 = self.start
            lat1, lon1 = destination(lat0, lon0, self.heading_deg, self.length_m)
            points = ((lat0, lon0, self.elevation_m), (float(lat1), float(lon1), self.elevation_m))
        gd0 = self.roughness_gd0
        return Road(
            points=points,
            roughness_gd0=ISO_8608_GD0[self.roughness] if gd0 is None else gd0,
            default_surface=self.default_surface,
            default_mu=(
                SURFACE_MU[self.default_surface] if self.default_mu is None else self.default_mu
            ),
            surfaces=surfaces,
            bumps=bumps,
            curve_smoothing_m=self.curve_smoothing_m,
        )


class SurfaceTable(_Table):
    """``[[surface]]``: a named stretch, ``start`` to ``end`` (or ``length``), its μ."""

    name: Name
    mu: Annotated[Number, Field(ge=0, le=1.5)] | None = None
    start_m: Metres | None = None
    start_ft: Metres | None = None
    end_m: Metres | None = None
    end_ft: Metres | None = None
    length_m: Metres | None = None
    length_ft: Metres | None = None
    transition_m: Metres | None = None
    transition_ft: Metres | None = None

    @model_validator(mode="after")
    def _stretch(self) -> Self:
        if self.start is None:
            raise ValueError("start_m: is required (or start_ft)")
        if self.end is None:
            raise ValueError("end_m: give end_m or length_m (or end_ft, length_ft)")
        if self.end <= self.start:
            raise ValueError(f"end_m: must be after start_m ({self.start} m), got {self.end} m")
        if self.mu is None and self.name not in SURFACE_MU:
            known = ", ".join(SURFACE_MU)
            raise ValueError(f"mu: is required for surface {self.name!r} (known surfaces: {known})")
        return self

    @property
    def start(self) -> float | None:
        return _metres(self.start_m, self.start_ft)

    @property
    def end(self) -> float | None:
        length = _metres(self.length_m, self.length_ft)
        if length is not None and self.start is not None:
            return self.start + length
        return _metres(self.end_m, self.end_ft)

    def to_surface(self) -> Surface:
        assert self.start is not None and self.end is not None  # _stretch checked
        transition = _metres(self.transition_m, self.transition_ft)
        return Surface(
            name=self.name,
            start_m=self.start,
            end_m=self.end,
            mu=SURFACE_MU[self.name] if self.mu is None else self.mu,
            transition_m=3.0 if transition is None else transition,
        )


class BumpTable(_Table):
    """``[[bump]]``: a raised-cosine bump across the lane (height < 0: a pothole)."""

    at_m: Metres | None = None
    at_ft: Metres | None = None
    height_m: Annotated[Number, Field(ge=-0.2, le=0.2)]
    length_m: Annotated[Number, Field(ge=0.05)] = 0.5

    @model_validator(mode="after")
    def _where(self) -> Self:
        if self.at_m is None and self.at_ft is None:
            raise ValueError("at_m: is required (or at_ft)")
        return self

    def to_bump(self) -> Bump:
        at = _metres(self.at_m, self.at_ft)
        assert at is not None  # _where checked
        return Bump(at_m=at, height_m=self.height_m, length_m=self.length_m)


Speed01 = Annotated[Number, Field(ge=0.1)]


class SpeedTable(_Table):
    """``[speed]``: ``mph``/``kmh``/``mps`` (constant), or ``by_distance``/``by_time`` rows
    of ``[m or s, speed]`` in ``unit``; curves and the truck's limits slow it."""

    mph: Speed01 | None = None
    kmh: Speed01 | None = None
    mps: Speed01 | None = None
    unit: Literal["mph", "kmh", "mps"] = "mph"
    by_distance: list[Row] | None = None
    by_time: list[Row] | None = None
    max_lat_accel_ms2: Speed01 = 3.0
    max_accel_ms2: Speed01 = 1.5
    max_brake_ms2: Speed01 = 2.5

    @model_validator(mode="after")
    def _one_drive(self) -> Self:
        keys = (*SPEED_UNITS, "by_distance", "by_time")
        given = [k for k in keys if getattr(self, k) is not None]
        if len(given) != 1:
            raise ValueError("give exactly one of mph, kmh, mps (constant), by_distance or by_time")
        for key in ("by_distance", "by_time"):
            rows: list[Row] | None = getattr(self, key)
            if rows is None:
                continue
            if len(rows) < 2 or any(b[0] <= a[0] for a, b in zip(rows, rows[1:], strict=False)):
                raise ValueError(f"{key}: needs two or more rows in increasing first column")
            if any(v < 0 for _, v in rows):
                raise ValueError(f"{key}: speeds must be >= 0")
            if key == "by_distance" and any(v <= 0 for _, v in rows):
                raise ValueError("by_distance: speeds must be > 0 (stops need 'by_time')")
        return self

    def to_speed(self) -> Speed:
        kind: Literal["constant", "by_distance", "by_time"]
        knots: tuple[tuple[float, float], ...]
        constant = [k for k in SPEED_UNITS if getattr(self, k) is not None]
        if constant:
            kind, knots = (
                "constant",
                ((0.0, getattr(self, constant[0]) * SPEED_UNITS[constant[0]]),),
            )
        else:
            kind = "by_distance" if self.by_distance is not None else "by_time"
            rows = self.by_distance if self.by_distance is not None else self.by_time or []
            knots = tuple((a, b * SPEED_UNITS[self.unit]) for a, b in rows)
        return Speed(
            kind=kind,
            knots=knots,
            max_lat_accel_ms2=self.max_lat_accel_ms2,
            max_accel_ms2=self.max_accel_ms2,
            max_brake_ms2=self.max_brake_ms2,
        )


class WeaveTable(_Table):
    """``[[weave]]``: sinusoidal steering from ``start_m`` to ``end_m`` (or ``start_s``..)."""

    start_m: Metres | None = None
    end_m: Metres | None = None
    start_s: Metres | None = None
    end_s: Metres | None = None
    amplitude_ms2: Annotated[Number, Field(ge=0, le=8)]
    period_s: Annotated[Number, Field(ge=0.5)]

    @model_validator(mode="after")
    def _span(self) -> Self:
        pair = (
            (self.start_m, self.end_m) if self.start_m is not None else (self.start_s, self.end_s)
        )
        start, end = pair
        if start is None or end is None:
            raise ValueError("give start_m and end_m, or start_s and end_s")
        if end <= start:
            raise ValueError(f"end: must be after the start ({start}), got {end}")
        return self

    def to_weave(self) -> Weave:
        by: Literal["distance", "time"] = "distance" if self.start_m is not None else "time"
        start, end = (self.start_m, self.end_m) if by == "distance" else (self.start_s, self.end_s)
        assert start is not None and end is not None  # _span checked
        return Weave(start, end, by, self.amplitude_ms2, self.period_s)


class FaultsTable(_Table):
    """``[faults]``: dropped samples, NaN cells, a stuck or dead accelerometer, GPS outages."""

    drop_rate: Annotated[Number, Field(ge=0, le=0.5)] = 0.0
    drop_burst_max: Annotated[StrictInt, Field(ge=1)] = 1
    nan_rate: Annotated[Number, Field(ge=0, le=0.5)] = 0.0
    accel_stuck_at_s: Metres | None = None
    accel_dead_at_s: Metres | None = None
    accel_axis: Literal["acc_vert_ms2", "acc_lat_ms2", "acc_long_ms2"] = "acc_vert_ms2"
    gps_outages: list[Row] = []

    def to_faults(self) -> Faults:
        return Faults(**{**self.model_dump(), "gps_outages": tuple(self.gps_outages)})


class _TruckBase(_Table):
    @model_validator(mode="after")
    def _physical(self) -> Self:
        problems = TruckParams(**self.model_dump()).validate()
        if problems:
            raise ValueError("; ".join(problems))
        return self

    def to_truck(self) -> TruckParams:
        return TruckParams(**self.model_dump())


def _truck_fields() -> dict[str, Any]:
    """Every ``TruckParams`` field, typed by its default (text, whole number or number)."""
    out: dict[str, Any] = {}
    for f in fields(TruckParams):
        default = getattr(TruckParams(), f.name)
        out[f.name] = ({str: Name, int: StrictInt}.get(type(default), Number), default)
    return out


TruckTable = create_model(
    "TruckTable",
    __base__=_TruckBase,
    __doc__="``[truck]``: any field of ``TruckParams``; the others are its defaults.",
    **_truck_fields(),
)


class CalibrationTable(_Table):
    """``[calibration]``: the drive over surveyed stretches for ``edge-agent calibrate``."""

    enabled: Flag = True
    speed_mph: Annotated[Number, Field(ge=1)] = Calibration().speed_mps / MPH
    stretches: list[list[Any]] | None = None
    transition_m: Metres = Calibration().transition_m
    margin_m: Metres = Calibration().margin_m
    weave_amplitude_ms2: Annotated[Number, Field(ge=0, le=4)] = Calibration().weave_amplitude_ms2
    weave_period_s: Annotated[Number, Field(ge=0.5)] = Calibration().weave_period_s

    @field_validator("stretches")
    @classmethod
    def _stretches(cls, rows: list[list[Any]]) -> list[list[Any]]:
        for i, r in enumerate(rows):
            numbers = r[1:]
            if (
                len(r) not in (2, 3)
                or not isinstance(r[0], str)
                or any(isinstance(x, bool) or not isinstance(x, int | float) for x in numbers)
            ):
                raise ValueError(f"[{i}] = {r!r}: give [surface, length_m(, mu)]")
            if r[1] <= 0:
                raise ValueError(f"[{i}] = {r!r}: length must be > 0 m")
            if len(r) == 2 and r[0] not in SURFACE_MU:
                raise ValueError(f"[{i}] = {r!r}: give the mu of surface {r[0]!r}")
        return rows

    def to_calibration(self) -> Calibration:
        stretches = Calibration().stretches
        if self.stretches is not None:
            stretches = tuple(
                (r[0], float(r[1]), float(r[2] if len(r) == 3 else SURFACE_MU[r[0]]))
                for r in self.stretches
            )
        return Calibration(
            enabled=self.enabled,
            speed_mps=self.speed_mph * MPH,
            stretches=stretches,
            transition_m=self.transition_m,
            margin_m=self.margin_m,
            weave_amplitude_ms2=self.weave_amplitude_ms2,
            weave_period_s=self.weave_period_s,
        )


class ScenarioFile(_Table):
    """A whole scenario file (after ``extends`` was merged)."""

    name: Name | None = None
    """defaults to the file's name"""
    description: StrictStr = ""
    seed: Annotated[StrictInt, Field(ge=0)] = 0
    start_time: Time = dt.datetime(2009, 2, 10, 15, 0, tzinfo=dt.UTC)
    road: RoadTable
    surface: Annotated[list[SurfaceTable], BeforeValidator(_one_or_many)] = []
    bump: Annotated[list[BumpTable], BeforeValidator(_one_or_many)] = []
    speed: SpeedTable
    weave: Annotated[list[WeaveTable], BeforeValidator(_one_or_many)] = []
    faults: FaultsTable = FaultsTable()
    truck: TruckTable = TruckTable()
    calibration: CalibrationTable = CalibrationTable()

    @model_validator(mode="after")
    def _no_overlap(self) -> Self:
        stretches = sorted(self.surface, key=lambda s: s.start or 0.0)
        for a, b in zip(stretches, stretches[1:], strict=False):
            assert a.end is not None and b.start is not None  # SurfaceTable checked
            if b.start < a.end:
                raise ValueError(f"surface: stretches {a.name!r} and {b.name!r} overlap")
        return self

    def to_scenario(self, name: str, source: str) -> Scenario:
        surfaces = tuple(sorted((s.to_surface() for s in self.surface), key=lambda s: s.start_m))
        return Scenario(
            name=name,
            description=self.description,
            seed=self.seed,
            start_time=self.start_time.astimezone(dt.UTC),
            road=self.road.to_road(surfaces, tuple(b.to_bump() for b in self.bump)),
            speed=self.speed.to_speed(),
            weaves=tuple(w.to_weave() for w in self.weave),
            faults=self.faults.to_faults(),
            truck=self.truck.to_truck(),
            calibration=self.calibration.to_calibration(),
            source=source,
        )
