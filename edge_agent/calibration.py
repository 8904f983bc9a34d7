"""Truck calibration: what one labelled run taught the estimator, and its JSON file.

The truck only loads it (``[estimator] calibration`` in truck.toml, ``edge-agent replay
--calibration CAL.json``); the fit lives in the lab, :mod:`frictionlab.fitting`
(``edge-agent calibrate RUN --labels LABELS.csv --out CAL.json``).
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

CALIBRATION_FORMAT = "frictionmap-calibration/1"


class CalibrationError(ValueError):
    """A calibration file or fit that cannot be used; the message says why."""


@dataclass(frozen=True)
class MethodCalibration:
    """Per-method affine correction mu = gain * mu_raw + offset and the noise sigma."""

    gain: float = 1.0
    offset: float = 0.0
    sigma: float = 0.03
    rel_noise: tuple[float, ...] = ()
    """Per detector window: the window mean's noise at the detector's mu_r, relative to it."""


@dataclass(frozen=True)
class Calibration:
    """Everything the estimator takes from calibration.

    ``a``, ``b``: eq. 2.15, mu = -a (force_n + b), a in 1/N, b in N.
    ``lateral_gain``: mu per m/s^2 of lateral acceleration in the force.
    ``xcorr_scale``: the cross-correlation canceller's constant (mu per m/s^2), §2.8.
    ``bqmf_k``: the BQMF bias K in mu units (eq. 2.20).
    """

    a: float
    b: float
    lateral_gain: float = 0.0
    xcorr_scale: float = 0.0
    bqmf_k: float = -1.0
    vibration_rms_ms2: float = 0.0
    """The vertical accelerometer's RMS on the labelled run (0: not fitted)."""
    methods: dict[str, MethodCalibration] = field(default_factory=dict)
    truck_id: str = ""
    source: dict[str, Any] = field(default_factory=dict)

    def method(self, name: str) -> MethodCalibration:
        """The correction of one method (identity when the fit did not cover it)."""
        return self.methods.get(name, MethodCalibration())


def save_calibration(path: Path, cal: Calibration) -> None:
    """Write ``cal`` as JSON (written to a temporary name, then renamed)."""
    doc = {"format": CALIBRATION_FORMAT, **asdict(cal)}
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(doc, indent=2, sort_keys=True) + "\n", encoding="utf-8")
    tmp.replace(path)


def _num(doc: dict[str, Any], key: str, path: Path, default: float | None = None) -> float:
    if key not in doc:
        if default is None:
            raise CalibrationError(f"{path}: missing key {key!r}")
        return default
    value = doc[key]
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise CalibrationError(f"{path}: key {key!r} must be a number, got {value!r}")
    return float(value)


def _rel_noise(doc: dict[str, Any], where: Path) -> tuple[float, ...]:
    value = doc.get("rel_noise", [])
    if not isinstance(value, list) or not all(
        isinstance(v, int | float) and not isinstance(v, bool) and v > 0 for v in value
    ):
        raise CalibrationError(f"{where}: key 'rel_noise' must be a list of positive numbers")
    return tuple(float(v) for v in value)


def load_calibration(path: Path) -> Calibration:
    """Read a calibration JSON; :class:`CalibrationError` names the file and the problem."""
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise CalibrationError(f"{path}: cannot read calibration: {exc.strerror}") from exc
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        raise CalibrationError(f"{path}: line {exc.lineno}: not valid JSON: {exc.msg}") from exc
    if not isinstance(doc, dict):
        raise CalibrationError(f"{path}: expected a JSON object at the top level")
    if doc.get("format") != CALIBRATION_FORMAT:
        raise CalibrationError(
            f"{path}: key 'format' must be {CALIBRATION_FORMAT!r}, got {doc.get('format')!r}"
        )
    methods_doc = doc.get("methods", {})
    if not isinstance(methods_doc, dict):
        raise CalibrationError(f"{path}: key 'methods' must be an object")
    methods: dict[str, MethodCalibration] = {}
    for name, m in methods_doc.items():
        if not isinstance(m, dict):
            raise CalibrationError(f"{path}: methods.{name} must be an object")
        where = Path(f"{path}: methods.{name}")
        methods[name] = MethodCalibration(
            gain=_num(m, "gain", where, 1.0),
            offset=_num(m, "offset", where, 0.0),
            sigma=_num(m, "sigma", where, 0.03),
            rel_noise=_rel_noise(m, where),
        )
    a = _num(doc, "a", path)
    if a == 0.0:
        raise CalibrationError(f"{path}: key 'a' must not be zero")
    return Calibration(
        a=a,
        b=_num(doc, "b", path),
        lateral_gain=_num(doc, "lateral_gain", path, 0.0),
        xcorr_scale=_num(doc, "xcorr_scale", path, 0.0),
        bqmf_k=_num(doc, "bqmf_k", path, -1.0),
        vibration_rms_ms2=_num(doc, "vibration_rms_ms2", path, 0.0),
        methods=methods,
        truck_id=str(doc.get("truck_id", "")),
        source=dict(doc.get("source", {})) if isinstance(doc.get("source"), dict) else {},
    )
