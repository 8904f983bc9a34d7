"""Scenario files (TOML or YAML): a road, its surfaces, a drive over it, the truck, faults.

:func:`load_scenario` reads a file or a library name, :func:`scenario_from_toml` a string,
:func:`scenario_from_dict` a dict (tests build small scenarios this way). A file may
``extends = "other"`` (a library name or a path relative to it): its tables are merged
over the other's, key by key; arrays replace arrays. The result is a
:class:`~frictionlab.sim.model.Scenario`.

Every mistake is a :class:`ScenarioError` naming the file and the key, never a traceback.
The keys are documented in ``docs/simulator.md``.
"""

from __future__ import annotations

import datetime as dt
import difflib
import math
import tomllib
from collections.abc import Mapping
from dataclasses import fields, replace
from importlib import resources
from pathlib import Path
from typing import Any, Literal

import yaml

from edge_agent.gps.geo import destination
from frictionlab.sim.model import (
    FOOT,
    ISO_8608_GD0,
    KMH,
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

__all__ = [
    "FOOT",
    "ISO_8608_GD0",
    "KMH",
    "MPH",
    "SPEED_UNITS",
    "SURFACE_MU",
    "Bump",
    "Calibration",
    "Faults",
    "Road",
    "Scenario",
    "ScenarioError",
    "Speed",
    "Surface",
    "Weave",
    "library_names",
    "library_path",
    "load_scenario",
    "scenario_from_dict",
    "scenario_from_toml",
    "scenario_library",
]

LIBRARY = "frictionlab.scenarios"


class ScenarioError(ValueError):
    """A scenario file or dict is wrong: the message names the file and the key."""


# -- loading ---------------------------------------------------------------------------------
def library_names() -> list[str]:
    """Scenario names shipped in ``frictionlab/scenarios`` (files starting ``_`` are bases)."""
    root = resources.files(LIBRARY)
    return sorted(
        p.name.rsplit(".", 1)[0]
        for p in root.iterdir()
        if p.name.endswith(".toml") and not p.name.startswith("_")
    )


def scenario_library() -> list[Path]:
    """Paths of the scenario files shipped in the library, by name."""
    return [library_path(name) for name in library_names()]


def library_path(name: str) -> Path:
    return Path(str(resources.files(LIBRARY).joinpath(f"{name}.toml")))


def load_scenario(ref: str | Path) -> Scenario:
    """Load a scenario from a path (``.toml``, ``.yaml``, ``.yml``) or a library name."""
    path = _resolve(ref, None)
    return scenario_from_dict(_load_merged(path, ()), source=str(path))


def scenario_from_toml(text: str, *, source: str = "<string>") -> Scenario:
    """Build a scenario from TOML text (``extends`` names library scenarios)."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{source}: invalid TOML: {exc}") from None
    return scenario_from_dict(_apply_extends(data, None, (), source), source=source)


def _resolve(ref: str | Path, base_dir: Path | None) -> Path:
    p = Path(ref)
    candidates = [p] if p.is_absolute() else []
    if not p.is_absolute():
        if base_dir is not None:
            candidates.append(base_dir / p)
        candidates.append(p)
    if p.suffix == "" and "/" not in str(ref):
        candidates.append(library_path(str(ref)))
        candidates.append(library_path("_" + str(ref)))
    for c in candidates:
        if c.is_file():
            return c
    if p.suffix == "" and "/" not in str(ref):
        names = ", ".join(library_names())
        raise ScenarioError(f"no scenario file or library scenario {str(ref)!r} (library: {names})")
    raise ScenarioError(f"{ref}: scenario file not found")


def _read_file(path: Path) -> dict[str, Any]:
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ScenarioError(f"{path}: cannot read: {exc}") from None
    if path.suffix in (".yaml", ".yml"):
        try:
            data = yaml.safe_load(text)
        except yaml.YAMLError as exc:
            raise ScenarioError(f"{path}: invalid YAML: {exc}") from None
    else:
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise ScenarioError(f"{path}: invalid TOML: {exc}") from None
    if not isinstance(data, dict):
        raise ScenarioError(f"{path}: expected a table of keys at the top level")
    return data


def _load_merged(path: Path, seen: tuple[Path, ...]) -> dict[str, Any]:
    data = _read_file(path)
    return _apply_extends(data, path.parent, (*seen, path.resolve()), str(path))


def _apply_extends(
    data: dict[str, Any], base_dir: Path | None, seen: tuple[Path, ...], source: str
) -> dict[str, Any]:
    ref = data.pop("extends", None)
    if ref is None:
        return data
    if not isinstance(ref, str):
        raise ScenarioError(f"{source}: 'extends' must be a scenario name or path")
    base_path = _resolve(ref, base_dir)
    if base_path.resolve() in seen:
        raise ScenarioError(f"{source}: 'extends' loops back to {base_path}")
    base = _load_merged(base_path, seen)
    return _merge(base, data)


def _merge(base: dict[str, Any], over: Mapping[str, Any]) -> dict[str, Any]:
    out = dict(base)
    for k, v in over.items():
        if isinstance(v, Mapping) and isinstance(out.get(k), Mapping):
            out[k] = _merge(dict(out[k]), v)
        else:
            out[k] = v
    return out


# -- validation ------------------------------------------------------------------------------
TOP_KEYS = (
    "name",
    "description",
    "seed",
    "start_time",
    "road",
    "surface",
    "bump",
    "speed",
    "weave",
    "faults",
    "truck",
    "calibration",
)
ROAD_KEYS = (
    "points",
    "start",
    "heading_deg",
    "length_m",
    "elevation_m",
    "roughness",
    "roughness_gd0",
    "default_surface",
    "default_mu",
    "curve_smoothing_m",
)
SURFACE_KEYS = (
    "name",
    "mu",
    "start_m",
    "start_ft",
    "end_m",
    "end_ft",
    "length_m",
    "length_ft",
    "transition_m",
    "transition_ft",
)
BUMP_KEYS = ("at_m", "at_ft", "height_m", "length_m")
SPEED_KEYS = (
    "mph",
    "kmh",
    "mps",
    "unit",
    "by_distance",
    "by_time",
    "max_lat_accel_ms2",
    "max_accel_ms2",
    "max_brake_ms2",
)
WEAVE_KEYS = ("start_m", "end_m", "start_s", "end_s", "amplitude_ms2", "period_s")
CALIBRATION_KEYS = (
    "enabled",
    "speed_mph",
    "stretches",
    "transition_m",
    "margin_m",
    "weave_amplitude_ms2",
    "weave_period_s",
)


class _Table:
    """A dict being read: typed getters that name the key, and a check for unknown keys."""

    def __init__(self, data: Any, where: str, source: str, allowed: tuple[str, ...] = ()) -> None:
        if not isinstance(data, Mapping):
            raise ScenarioError(f"{source}: {where}must be a table, got {type(data).__name__}")
        self.data, self.where, self.source = dict(data), where, source
        self.used: set[str] = set()
        if allowed:  # a misspelt key is named before it can cause a stranger error
            self.used = set(allowed)
            self.done()
            self.used = set()

    def fail(self, key: str, msg: str) -> ScenarioError:
        where = f"{self.where}{key}: " if key else self.where
        return ScenarioError(f"{self.source}: {where}{msg}")

    def has(self, key: str) -> bool:
        return key in self.data

    def raw(self, key: str, default: Any = None) -> Any:
        self.used.add(key)
        return self.data.get(key, default)

    def num(
        self,
        key: str,
        default: float | None = None,
        *,
        lo: float | None = None,
        hi: float | None = None,
    ) -> float:
        v = self.raw(key, default)
        if v is None:
            raise self.fail(key, "is required")
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            raise self.fail(key, f"must be a number, got {v!r}")
        if lo is not None and v < lo:
            raise self.fail(key, f"must be >= {lo}, got {v!r}")
        if hi is not None and v > hi:
            raise self.fail(key, f"must be <= {hi}, got {v!r}")
        return float(v)

    def opt_num(self, key: str, *, lo: float | None = None) -> float | None:
        return None if self.raw(key) is None else self.num(key, lo=lo)

    def text(self, key: str, default: str | None = None) -> str:
        v = self.raw(key, default)
        if not isinstance(v, str) or not v:
            raise self.fail(key, f"must be a non-empty string, got {v!r}")
        return v

    def rows(self, key: str, width: tuple[int, ...]) -> list[list[Any]]:
        v = self.raw(key, [])
        if not isinstance(v, list) or any(
            not isinstance(r, list) or len(r) not in width for r in v
        ):
            n = " or ".join(str(w) for w in width)
            raise self.fail(key, f"must be a list of [{n} values] rows")
        return v

    def tables(self, key: str, allowed: tuple[str, ...]) -> list[_Table]:
        v = self.raw(key, [])
        if isinstance(v, Mapping):
            v = [v]
        if not isinstance(v, list):
            raise self.fail(key, "must be an array of tables ([[...]])")
        return [
            _Table(item, f"[[{key}]] #{i + 1} ", self.source, allowed) for i, item in enumerate(v)
        ]

    def sub(self, key: str, allowed: tuple[str, ...]) -> _Table:
        return _Table(self.raw(key, {}), f"[{key}] ", self.source, allowed)

    def done(self) -> None:
        unknown = sorted(set(self.data) - self.used)
        if unknown:
            key = unknown[0]
            close = difflib.get_close_matches(key, sorted(self.used), n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise self.fail(key, f"unknown key{hint}")


def scenario_from_dict(data: Mapping[str, Any], *, source: str = "<dict>") -> Scenario:
    """Validate a decoded scenario (see the module docs); errors name ``source`` and the key."""
    top = _Table(data, "", source, TOP_KEYS)
    name = top.text("name", None if source.startswith("<") else Path(source).stem.lstrip("_"))
    road = _road(top.sub("road", ROAD_KEYS), top)
    speed = _speed(top.sub("speed", SPEED_KEYS))
    truck = _truck(top.sub("truck", tuple(f.name for f in fields(TruckParams))))
    scen = Scenario(
        name=name,
        description=str(top.raw("description", "")),
        seed=int(top.num("seed", 0, lo=0)),
        start_time=_time(top, "start_time"),
        road=road,
        speed=speed,
        weaves=tuple(_weave(t) for t in top.tables("weave", WEAVE_KEYS)),
        faults=_faults(top.sub("faults", tuple(f.name for f in fields(Faults)))),
        truck=truck,
        calibration=_calibration(top.sub("calibration", CALIBRATION_KEYS)),
        source=source,
    )
    top.done()
    return scen


def _time(top: _Table, key: str) -> dt.datetime:
    v = top.raw(key, "2009-02-10T15:00:00Z")
    if isinstance(v, dt.datetime):
        t = v
    elif isinstance(v, str):
        try:
            t = dt.datetime.fromisoformat(v.replace("Z", "+00:00"))
        except ValueError:
            raise top.fail(key, f"must be an ISO 8601 UTC time, got {v!r}") from None
    else:
        raise top.fail(key, f"must be an ISO 8601 UTC time, got {v!r}")
    if t.tzinfo is None:
        raise top.fail(key, "needs a time zone (e.g. 2009-02-10T15:00:00Z)")
    return t.astimezone(dt.UTC)


def _road(t: _Table, top: _Table) -> Road:
    if t.has("points"):
        rows = t.rows("points", (2, 3))
        elev = t.num("elevation_m", 280.0)
        points = tuple(
            (_lat(t, r[0]), _lon(t, r[1]), float(r[2]) if len(r) == 3 else elev) for r in rows
        )
        if len(points) < 2:
            raise t.fail("points", "needs at least two [lat, lon(, elevation_m)] rows")
    else:
        start = t.raw("start")
        if not isinstance(start, list) or len(start) != 2:
            raise t.fail("start", "give 'points' (a polyline) or 'start' = [lat, lon]")
        lat0, lon0 = _lat(t, start[0]), _lon(t, start[1])
        length = t.num("length_m", lo=1.0)
        heading = t.num("heading_deg", 90.0)
        elev = t.num("elevation_m", 280.0)
        lat1, lon1 = destination(lat0, lon0, heading, length)
        points = ((lat0, lon0, elev), (float(lat1), float(lon1), elev))
    if t.has("roughness_gd0"):
        gd0 = t.num("roughness_gd0", lo=0.0)
    else:
        cls = t.text("roughness", "B").upper()
        if cls not in ISO_8608_GD0:
            raise t.fail("roughness", f"ISO 8608 class must be one of A-E, got {cls!r}")
        gd0 = ISO_8608_GD0[cls]
    default_surface = t.text("default_surface", "dry_asphalt")
    default_mu = t.num("default_mu", SURFACE_MU.get(default_surface), lo=0.0, hi=1.5)
    surfaces = tuple(_surface(s) for s in top.tables("surface", SURFACE_KEYS))
    surfaces = tuple(sorted(surfaces, key=lambda s: s.start_m))
    for a, b in zip(surfaces, surfaces[1:], strict=False):
        if b.start_m < a.end_m:
            raise top.fail("surface", f"stretches {a.name!r} and {b.name!r} overlap")
    road = Road(
        points=points,
        roughness_gd0=gd0,
        default_surface=default_surface,
        default_mu=default_mu,
        surfaces=surfaces,
        bumps=tuple(_bump(b) for b in top.tables("bump", BUMP_KEYS)),
        curve_smoothing_m=t.num("curve_smoothing_m", 15.0, lo=0.0),
    )
    t.done()
    return road


def _lat(t: _Table, v: Any) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float) or not -90 <= v <= 90:
        raise t.fail("points", f"latitude must be in [-90, 90] degrees, got {v!r}")
    return float(v)


def _lon(t: _Table, v: Any) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float) or not -180 <= v <= 180:
        raise t.fail("points", f"longitude must be in [-180, 180] degrees, got {v!r}")
    return float(v)


def _length(t: _Table, key: str, default: float | None = None) -> float:
    """A distance given in metres (``key``) or feet (``key`` with ``_ft`` for ``_m``)."""
    ft_key = key.removesuffix("_m") + "_ft"
    if t.has(ft_key):
        return t.num(ft_key, lo=0.0) * FOOT
    return t.num(key, default, lo=0.0)


def _surface(t: _Table) -> Surface:
    name = t.text("name")
    start = _length(t, "start_m")
    if t.has("length_m") or t.has("length_ft"):
        end = start + _length(t, "length_m")
    else:
        end = _length(t, "end_m")
    if end <= start:
        raise t.fail("end_m", f"must be after start_m ({start} m), got {end} m")
    mu_default = SURFACE_MU.get(name)
    if mu_default is None and not t.has("mu"):
        known = ", ".join(SURFACE_MU)
        raise t.fail("mu", f"is required for surface {name!r} (known surfaces: {known})")
    s = Surface(
        name=name,
        start_m=start,
        end_m=end,
        mu=t.num("mu", mu_default, lo=0.0, hi=1.5),
        transition_m=_length(t, "transition_m", 3.0),
    )
    t.done()
    return s


def _bump(t: _Table) -> Bump:
    b = Bump(
        at_m=_length(t, "at_m"),
        height_m=t.num("height_m", lo=-0.2, hi=0.2),
        length_m=t.num("length_m", 0.5, lo=0.05),
    )
    t.done()
    return b


def _speed(t: _Table) -> Speed:
    """``mph``/``kmh``/``mps`` = constant, or ``by_distance``/``by_time`` rows in ``unit``."""
    constant = [key for key in SPEED_UNITS if t.has(key)]
    profiles = [key for key in ("by_distance", "by_time") if t.has(key)]
    if len(constant) + len(profiles) != 1:
        raise t.fail("", "give exactly one of mph, kmh, mps (constant), by_distance or by_time")
    kind: Literal["constant", "by_distance", "by_time"]
    knots: tuple[tuple[float, float], ...]
    if constant:
        key = constant[0]
        kind, knots = "constant", ((0.0, t.num(key, lo=0.1) * SPEED_UNITS[key]),)
    else:
        unit = t.text("unit", "mph")
        if unit not in SPEED_UNITS:
            raise t.fail("unit", f"must be one of {', '.join(SPEED_UNITS)}, got {unit!r}")
        k = SPEED_UNITS[unit]
        key = profiles[0]
        kind = "by_distance" if key == "by_distance" else "by_time"
        rows = t.rows(key, (2,))
        try:
            knots = tuple((float(a), float(b) * k) for a, b in rows)
        except (TypeError, ValueError):
            raise t.fail(key, "rows must be [number, number]") from None
        if len(knots) < 2 or any(b[0] <= a[0] for a, b in zip(knots, knots[1:], strict=False)):
            raise t.fail(key, "needs two or more rows in increasing first column")
        if any(v < 0 for _, v in knots):
            raise t.fail(key, "speeds must be >= 0")
        if kind == "by_distance" and any(v <= 0 for _, v in knots):
            raise t.fail(key, "speeds must be > 0 (stops need 'by_time')")
    s = Speed(
        kind=kind,
        knots=knots,
        max_lat_accel_ms2=t.num("max_lat_accel_ms2", 3.0, lo=0.1),
        max_accel_ms2=t.num("max_accel_ms2", 1.5, lo=0.1),
        max_brake_ms2=t.num("max_brake_ms2", 2.5, lo=0.1),
    )
    t.done()
    return s


def _weave(t: _Table) -> Weave:
    by: Literal["distance", "time"] = "distance" if t.has("start_m") else "time"
    if by == "distance":
        start, end = t.num("start_m", lo=0.0), t.num("end_m", lo=0.0)
    else:
        start, end = t.num("start_s", lo=0.0), t.num("end_s", lo=0.0)
    if end <= start:
        raise t.fail("end", "must be after start")
    w = Weave(
        start=start,
        end=end,
        by=by,
        amplitude_ms2=t.num("amplitude_ms2", lo=0.0, hi=8.0),
        period_s=t.num("period_s", lo=0.5),
    )
    t.done()
    return w


def _faults(t: _Table) -> Faults:
    axes = ("acc_vert_ms2", "acc_lat_ms2", "acc_long_ms2")
    axis = t.text("accel_axis", "acc_vert_ms2")
    if axis not in axes:
        raise t.fail("accel_axis", f"must be one of {', '.join(axes)}, got {axis!r}")
    outages = tuple((float(a), float(b)) for a, b in t.rows("gps_outages", (2,)))
    f = Faults(
        drop_rate=t.num("drop_rate", 0.0, lo=0.0, hi=0.5),
        drop_burst_max=int(t.num("drop_burst_max", 1, lo=1)),
        nan_rate=t.num("nan_rate", 0.0, lo=0.0, hi=0.5),
        accel_stuck_at_s=t.opt_num("accel_stuck_at_s", lo=0.0),
        accel_dead_at_s=t.opt_num("accel_dead_at_s", lo=0.0),
        accel_axis=axis,
        gps_outages=outages,
    )
    t.done()
    return f


def _truck(t: _Table) -> TruckParams:
    defaults = TruckParams()
    changes: dict[str, Any] = {}
    for f in fields(TruckParams):
        if not t.has(f.name):
            continue
        d = getattr(defaults, f.name)
        if isinstance(d, str):
            changes[f.name] = t.text(f.name)
        elif isinstance(d, int) and not isinstance(d, bool):
            v = t.num(f.name)
            if v != int(v):
                raise t.fail(f.name, f"must be a whole number, got {v!r}")
            changes[f.name] = int(v)
        else:
            changes[f.name] = t.num(f.name)
    t.done()
    truck = replace(defaults, **changes)
    problems = truck.validate()
    if problems:
        raise ScenarioError(f"{t.source}: [truck] {problems[0]}")
    return truck


def _calibration(t: _Table) -> Calibration:
    d = Calibration()
    enabled = t.raw("enabled", True)
    if not isinstance(enabled, bool):
        raise t.fail("enabled", "must be true or false")
    stretches = d.stretches
    if t.has("stretches"):
        rows = t.rows("stretches", (2, 3))
        out = []
        for r in rows:
            name, length = r[0], r[1]
            mu = r[2] if len(r) == 3 else SURFACE_MU.get(str(name))
            if not isinstance(name, str) or mu is None:
                raise t.fail("stretches", f"row {r!r}: give [surface, length_m(, mu)]")
            if not isinstance(length, int | float) or length <= 0:
                raise t.fail("stretches", f"row {r!r}: length must be > 0 m")
            out.append((name, float(length), float(mu)))
        stretches = tuple(out)
    c = Calibration(
        enabled=enabled,
        speed_mps=t.num("speed_mph", d.speed_mps / MPH, lo=1.0) * MPH,
        stretches=stretches,
        transition_m=t.num("transition_m", d.transition_m, lo=0.0),
        margin_m=t.num("margin_m", d.margin_m, lo=0.0),
        weave_amplitude_ms2=t.num("weave_amplitude_ms2", d.weave_amplitude_ms2, lo=0.0, hi=4.0),
        weave_period_s=t.num("weave_period_s", d.weave_period_s, lo=0.5),
    )
    t.done()
    return c
