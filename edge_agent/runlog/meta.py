"""``meta.json``: facts about the truck and the recording (run-log-v1.md)."""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from domain.vocabulary import ApplicatorKind
from edge_agent.runlog.errors import RunLogError

FORMAT = "friction-log/1"
"""The value of ``meta.json``'s ``format`` key for this version of the run log."""

REQUIRED_KEYS = (
    "format",
    "truck_id",
    "sample_rate_hz",
    "wheel_to_applicator_m",
    "vertical_load_n",
    "slip_angle_deg",
    "applicator",
)
APPLICATOR_KEYS = ("kind", "delay_s")


@dataclass(frozen=True)
class ApplicatorMeta:
    """The applicator: its kind and mean hardware delay from command to material down."""

    kind: ApplicatorKind
    delay_s: float
    extra: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class RunMeta:
    """Contents of ``meta.json``. Unknown keys are kept in ``extra`` and written back."""

    truck_id: str
    sample_rate_hz: float
    wheel_to_applicator_m: float
    vertical_load_n: float
    """Static vertical load the pneumatic servo holds on the friction wheel, N."""
    slip_angle_deg: float
    applicator: ApplicatorMeta
    extra: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return {
            "format": FORMAT,
            "truck_id": self.truck_id,
            "sample_rate_hz": self.sample_rate_hz,
            "wheel_to_applicator_m": self.wheel_to_applicator_m,
            "vertical_load_n": self.vertical_load_n,
            "slip_angle_deg": self.slip_angle_deg,
            "applicator": {
                "kind": str(self.applicator.kind),
                "delay_s": self.applicator.delay_s,
                **self.applicator.extra,
            },
            **self.extra,
        }

    @classmethod
    def from_dict(cls, data: Any, source: Path | str = "meta.json") -> RunMeta:
        """Validate a decoded ``meta.json``; errors name ``source`` and the key."""
        if not isinstance(data, dict):
            raise RunLogError(source, f"expected a JSON object, got {type(data).__name__}")
        for key in REQUIRED_KEYS:
            if key not in data:
                raise RunLogError(source, f"missing required key '{key}'")
        if data["format"] != FORMAT:
            raise RunLogError(source, f"'format' is {data['format']!r}, expected {FORMAT!r}")
        app = data["applicator"]
        if not isinstance(app, dict):
            raise RunLogError(source, "'applicator' must be an object with 'kind' and 'delay_s'")
        for key in APPLICATOR_KEYS:
            if key not in app:
                raise RunLogError(source, f"missing required key 'applicator.{key}'")
        try:
            kind = ApplicatorKind(app["kind"])
        except ValueError:
            allowed = ", ".join(k.value for k in ApplicatorKind)
            raise RunLogError(
                source, f"'applicator.kind' is {app['kind']!r}, expected one of: {allowed}"
            ) from None
        truck_id = data["truck_id"]
        if not isinstance(truck_id, str) or not truck_id:
            raise RunLogError(source, f"'truck_id' must be a non-empty string, got {truck_id!r}")
        known = set(REQUIRED_KEYS)
        return cls(
            truck_id=truck_id,
            sample_rate_hz=_number(data, "sample_rate_hz", source, minimum="positive"),
            wheel_to_applicator_m=_number(data, "wheel_to_applicator_m", source),
            vertical_load_n=_number(data, "vertical_load_n", source, minimum="positive"),
            slip_angle_deg=_number(data, "slip_angle_deg", source, minimum="any"),
            applicator=ApplicatorMeta(
                kind=kind,
                delay_s=_number(app, "delay_s", source, prefix="applicator."),
                extra={k: v for k, v in app.items() if k not in APPLICATOR_KEYS},
            ),
            extra={k: v for k, v in data.items() if k not in known},
        )


def _number(
    data: dict[str, Any],
    key: str,
    source: Path | str,
    *,
    minimum: Literal["positive", "nonnegative", "any"] = "nonnegative",
    prefix: str = "",
) -> float:
    v = data[key]
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
        raise RunLogError(source, f"'{prefix}{key}' must be a finite number, got {v!r}")
    if minimum == "positive" and v <= 0:
        raise RunLogError(source, f"'{prefix}{key}' must be > 0, got {v!r}")
    if minimum == "nonnegative" and v < 0:
        raise RunLogError(source, f"'{prefix}{key}' must be >= 0, got {v!r}")
    return float(v)


def read_meta(path: Path | str) -> RunMeta:
    """Read and validate ``meta.json``."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise RunLogError(p, "file not found") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise RunLogError(p, f"cannot read: {exc}") from None
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise RunLogError(p, f"invalid JSON: {exc.msg} (column {exc.colno})", exc.lineno) from None
    return RunMeta.from_dict(data, p)


def write_meta(path: Path | str, meta: RunMeta) -> None:
    """Write ``meta.json`` (indented, keys in the spec's order, then the unknown ones)."""
    Path(path).write_text(json.dumps(meta.to_dict(), indent=2) + "\n", encoding="utf-8")
