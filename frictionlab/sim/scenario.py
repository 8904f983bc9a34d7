"""Scenario files (TOML or YAML): a road, its surfaces, a drive over it, the truck, faults.

:func:`load_scenario` reads a file or a library name, :func:`scenario_from_toml` a string,
:func:`scenario_from_dict` a dict (tests build small scenarios this way). A file may
``extends = "other"`` (a library name or a path relative to it): its tables are merged
over the other's, key by key; arrays replace arrays. The result is a
:class:`~frictionlab.sim.model.Scenario`.

The file's tables are pydantic models (:mod:`frictionlab.sim.scenario_schema`); every
mistake is a :class:`ScenarioError` naming the file, the table and the key, never a
traceback. The keys are documented in ``docs/simulator.md``.
"""

from __future__ import annotations

import difflib
import tomllib
from collections.abc import Mapping
from importlib import resources
from pathlib import Path
from typing import Any, get_args

import yaml
from pydantic import BaseModel, ValidationError
from pydantic_core import ErrorDetails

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
from frictionlab.sim.scenario_schema import ScenarioFile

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
_TABLES = ("road", "speed", "faults", "truck", "calibration")
_ARRAYS = ("surface", "bump", "weave")


def scenario_from_dict(data: Mapping[str, Any], *, source: str = "<dict>") -> Scenario:
    """Validate a decoded scenario (``ScenarioFile``); errors name ``source`` and the key."""
    if not isinstance(data, Mapping):
        raise ScenarioError(f"{source}: expected a table of keys, got {type(data).__name__}")
    try:
        file = ScenarioFile.model_validate(data)
    except ValidationError as exc:
        raise _scenario_error(exc, source) from None
    name = file.name or (None if source.startswith("<") else Path(source).stem.lstrip("_"))
    if not name:
        raise ScenarioError(f"{source}: name: is required")
    return file.to_scenario(name, source)


def _scenario_error(exc: ValidationError, source: str, most: int = 5) -> ScenarioError:
    """One line per mistake (at most ``most``): ``file: [table] key: what is wrong``."""
    errors = exc.errors(include_url=False)
    lines = [f"{source}: {_where(e['loc'])}{_what(e)}" for e in errors[:most]]
    if len(errors) > most:
        lines.append(f"{source}: ... and {len(errors) - most} more")
    return ScenarioError("\n".join(lines))


def _where(loc: tuple[int | str, ...]) -> str:
    """``("surface", 1, "end_m")`` -> ``[[surface]] #2 end_m: `` (the file's own words)."""
    head, rest = "", list(loc)
    if rest and rest[0] in _ARRAYS and len(rest) > 1 and isinstance(rest[1], int):
        head, rest = f"[[{rest[0]}]] #{rest[1] + 1} ", rest[2:]
    elif rest and rest[0] in (*_TABLES, *_ARRAYS):
        head, rest = f"[{rest[0]}] ", rest[1:]
    key = "".join(f"[{p}]" if isinstance(p, int) else f".{p}" for p in rest).lstrip(".")
    return f"{head}{key}: " if key else head


def _what(error: ErrorDetails) -> str:
    if error["type"] == "extra_forbidden":
        key, known = str(error["loc"][-1]), _keys_at(error["loc"][:-1])
        swapped = [k for k in known if sorted(k) == sorted(key)]  # "mhp" is "mph", not "mps"
        close = swapped or difflib.get_close_matches(key, known, n=1)
        return "unknown key" + (f" (did you mean {close[0]!r}?)" if close else "")
    if error["type"] == "value_error":
        return str(error["msg"]).removeprefix("Value error, ")
    got = error.get("input")
    if error["type"] == "missing" or isinstance(got, Mapping | list):
        return error["msg"]
    return f"{error['msg']}, got {got!r}"


def _keys_at(loc: tuple[int | str, ...]) -> list[str]:
    """The keys the table at ``loc`` knows (for a misspelt key's hint)."""
    model: type[BaseModel] = ScenarioFile
    for part in loc:
        if isinstance(part, str):
            found = _model_in(model.model_fields[part].annotation)
            if found is None:
                return []
            model = found
    return sorted(model.model_fields)


def _model_in(annotation: Any) -> type[BaseModel] | None:
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return annotation
    for arg in get_args(annotation):
        found = _model_in(arg)
        if found is not None:
            return found
    return None
