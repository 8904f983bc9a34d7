"""``upload-batch/2`` on the server: check the observation columns and format their binary
COPY rows with numpy, one vectorised pass per column (no Python object per observation).

The format is ``domain.upload`` (``OBSERVATION_COLUMNS_V2``, ``BatchHeaderV2``); the bounds
are ``ObservationIn``'s, so both formats refuse the same values, with problems that name
the column and the index (``observations.lat[3]``). The rows are byte for byte what
``copy_format.observation_rows`` makes of the same batch in ``upload-batch/1``, so the
content digest is the same whichever format a truck used.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from datetime import datetime, timedelta
from typing import Any

import numpy as np
import orjson
from pydantic import ValidationError
from pydantic_core import PydanticCustomError

from domain.upload import (
    EARLIEST_TIME,
    MAX_FUTURE_S,
    MAX_RECORDS_PER_BATCH,
    NUMBER_COLUMNS,
    OBSERVATION_COLUMNS_V2,
    BatchHeaderV2,
    ColumnSpec,
    check_record_times,
    check_span,
    from_unix_us,
    unix_us,
)
from domain.vocabulary import ApplicatorReason, QualityFlag
from server.errors import FieldProblem, InvalidInputError, invalid_from_validation
from server.services.copy_format import (
    EWKB_POINT_4326,
    NULL_FIELD,
    PG_EPOCH,
    ObservationRows,
    Position,
    PreparedBatch,
    content_digest,
    flag_and_reason,
    varchar,
    varchar_array,
)

_PG_EPOCH_US = unix_us(PG_EPOCH)
_EARLIEST_US = unix_us(EARLIEST_TIME)
_NUMBERS = frozenset({int, float})
_REASONS = tuple(r.value for r in ApplicatorReason)
_QUALITY = frozenset(q.value for q in QualityFlag)


class ColumnError(Exception):
    """One thing wrong with a column (``index`` None: the column as a whole)."""

    def __init__(
        self, column: str, index: int | None, kind: str, message: str, item: int | None = None
    ) -> None:
        where = f"observations.{column}" if column else "observations"
        where += "" if index is None else f"[{index}]"
        where += "" if item is None else f"[{item}]"
        super().__init__(f"{where}: {message}")
        self.problem = FieldProblem(field=where, index=index, message=message, type=kind)


def _first_bad_type(values: list[Any], allowed: frozenset[type]) -> int:
    return next(i for i, v in enumerate(values) if type(v) not in allowed)


def _types_ok(column: str, values: list[Any], allowed: frozenset[type], what: str) -> None:
    """Every value's exact type in ``allowed`` (``True`` is no number, ``"45.0"`` neither)."""
    if not set(map(type, values)) <= allowed:
        i = _first_bad_type(values, allowed)
        kind = "missing" if values[i] is None else f"{what}_type"
        raise ColumnError(column, i, kind, f"Input should be a valid {what}")


def _bounds_ok(spec: ColumnSpec, x: np.ndarray, present: np.ndarray) -> None:
    checks = (
        ("ge", spec.ge, "greater_than_equal", "greater than or equal to", np.less),
        ("le", spec.le, "less_than_equal", "less than or equal to", np.greater),
        ("lt", spec.lt, "less_than", "less than", np.greater_equal),
    )
    for _, bound, kind, words, breaks in checks:
        if bound is None:
            continue
        bad = present & breaks(x, bound, where=present, out=np.zeros_like(present))
        if bad.any():
            raise ColumnError(
                spec.name, int(bad.argmax()), kind, f"Input should be {words} {bound}"
            )


def _numbers(spec: ColumnSpec, values: list[Any]) -> tuple[np.ndarray, np.ndarray]:
    """A float column (``null`` is NaN) and its mask of given values, bounds checked."""
    allowed = _NUMBERS if spec.required else _NUMBERS | {type(None)}
    _types_ok(spec.name, values, allowed, "number")
    try:
        x = np.array(values, dtype=np.float64)
    except OverflowError:  # an integer beyond float range
        i = next(i for i, v in enumerate(values) if isinstance(v, int) and abs(v) > 2**1023)
        raise ColumnError(
            spec.name, i, "finite_number", "Input should be a finite number"
        ) from None
    present = (
        np.array([v is not None for v in values]) if not spec.required else np.ones(len(x), bool)
    )
    if not np.isfinite(x[present]).all():
        i = int((present & ~np.isfinite(x)).argmax())
        raise ColumnError(spec.name, i, "finite_number", "Input should be a finite number")
    _bounds_ok(spec, x, present)
    return x, present


def _times_us(
    spec: ColumnSpec, values: list[Any], latest_us: int | None, received_at: datetime | None
) -> tuple[np.ndarray, np.ndarray]:
    """An int64 µs column and its mask of given values, each time plausible (as v1)."""
    allowed = frozenset({int}) if spec.required else frozenset({int, type(None)})
    _types_ok(spec.name, values, allowed, "integer")
    present = np.array([v is not None for v in values]) if not spec.required else None
    try:
        t = np.array([0 if v is None else v for v in values] if present is not None else values,
                     dtype=np.int64)  # fmt: skip
    except OverflowError:
        i = next(i for i, v in enumerate(values) if v is not None and abs(v) >= 2**63)
        raise ColumnError(spec.name, i, "time_too_late", "time is out of range") from None
    mask = present if present is not None else np.ones(len(t), bool)
    bad = mask & ((t < _EARLIEST_US) | (t > latest_us if latest_us is not None else False))
    if bad.any():
        i = int(bad.argmax())
        when = from_unix_us(int(t[i])) if abs(t[i]) < 2**52 else None
        if when is None:
            raise ColumnError(spec.name, i, "time_too_late", "time is out of range")
        kind = "time_too_early" if t[i] < _EARLIEST_US else "time_in_future"
        message = (
            f"time {when.isoformat()} is before {EARLIEST_TIME.isoformat()}: "
            "the device clock is not set"
            if kind == "time_too_early"
            else f"time {when.isoformat()} is more than {MAX_FUTURE_S} s after the server's "
            f"receipt time {received_at.isoformat() if received_at else '?'}: "
            "the truck's clock is wrong"
        )
        raise ColumnError(spec.name, i, kind, message)
    return t, mask


def _increasing(t_us: np.ndarray) -> None:
    steps = np.diff(t_us)
    if (steps <= 0).any():
        i = int((steps <= 0).argmax()) + 1
        kind = "duplicate" if steps[i - 1] == 0 else "unsorted"
        raise ColumnError(
            "t_us",
            i,
            f"{kind}_time",
            f"{kind} time {int(t_us[i])} µs (previous {int(t_us[i - 1])}); "
            "device times must strictly increase",
        )


def _categories(spec: ColumnSpec, values: list[Any], vocabulary: Sequence[str]) -> np.ndarray:
    """Index of each value in ``vocabulary`` (an enum column)."""
    _types_ok(spec.name, values, frozenset({str}), "string")
    lookup = {v: i for i, v in enumerate(vocabulary)}
    codes = np.array([lookup.get(v, -1) for v in values], dtype=np.int64)
    if (codes < 0).any():
        expected = ", ".join(repr(v) for v in vocabulary)
        raise ColumnError(
            spec.name, int((codes < 0).argmax()), "enum", f"Input should be {expected}"
        )
    return codes


def _quality(values: list[Any]) -> tuple[list[tuple[str, ...]], np.ndarray]:
    """The distinct flag sets (in the order sent) and each observation's index into them."""
    _types_ok("quality", values, frozenset({list}), "list")
    try:
        keys = [tuple(q) for q in values]
        distinct = list(dict.fromkeys(keys))
    except TypeError:  # an unhashable element: find it below
        distinct, keys = [], []
    for key in distinct or [tuple(q) for q in values]:
        if len(key) > len(QualityFlag) or not all(type(f) is str and f in _QUALITY for f in key):
            i = next(j for j, q in enumerate(values) if tuple(q) == key)
            k = next((j for j, f in enumerate(key) if type(f) is not str or f not in _QUALITY), 0)
            if len(key) > len(QualityFlag):
                raise ColumnError("quality", i, "too_long", "too many quality flags")
            expected = ", ".join(repr(q.value) for q in QualityFlag)
            raise ColumnError("quality", i, "enum", f"Input should be {expected}", item=k)
    index = {key: j for j, key in enumerate(distinct)}
    return distinct, np.array([index[k] for k in keys], dtype=np.int64)


@dataclass(frozen=True)
class _Group:
    """Rows ``rows`` of one COPY field hold ``data`` (one row of bytes each, or one for all)."""

    rows: np.ndarray
    data: np.ndarray


def _fixed(dtype: np.dtype, values: dict[str, Any], rows: np.ndarray) -> np.ndarray:
    out = np.empty(len(rows), dtype=dtype)
    for name, v in values.items():
        out[name] = v
    return out.view(np.uint8).reshape(len(rows), dtype.itemsize)


def _constant(blob: bytes, rows: np.ndarray) -> _Group:
    return _Group(rows, np.frombuffer(blob, dtype=np.uint8).reshape(1, -1))


def _pack(n: int, fields: Sequence[Sequence[_Group]]) -> tuple[bytes, list[int]]:
    """Each row's fields' bytes, rows one after the other, and where each row ends: every
    piece's source in one pool of all the groups' bytes, then one gather (the source of
    each output byte from one ``repeat``), so no Python work per row or per field."""
    width = np.empty((n, len(fields)), dtype=np.int64)
    source = np.empty((n, len(fields)), dtype=np.int64)
    pool, offset = [], 0
    for j, groups in enumerate(fields):
        for g in groups:
            size = g.data.shape[1]
            width[g.rows, j] = size
            one_for_all = len(g.data) == 1
            source[g.rows, j] = offset if one_for_all else offset + size * np.arange(len(g.rows))
            pool.append(g.data.reshape(-1))
            offset += g.data.size
    w = width.reshape(-1)
    end = np.cumsum(w)
    total = int(end[-1]) if n else 0
    at = np.repeat(source.reshape(-1) - (end - w), w) + np.arange(total)
    return np.concatenate(pool)[at].tobytes(), end[len(fields) - 1 :: len(fields)].tolist()


def _split(data: bytes, ends: list[int]) -> list[bytes]:
    """``data`` cut at ``ends`` (one piece per row)."""
    return [data[a:b] for a, b in zip([0, *ends[:-1]], ends, strict=True)]


_TS = np.dtype([("len", ">i4"), ("v", ">i8")])
_F4 = np.dtype([("len", ">i4"), ("v", ">f4")])
_POINT = np.dtype(
    [("len", ">i4"), ("order", "u1"), ("type", "<u4"), ("srid", "<u4"), ("x", "<f8"), ("y", "<f8")]
)


def _nullable(dtype: np.dtype, x: np.ndarray, present: np.ndarray, size: int) -> list[_Group]:
    rows = np.flatnonzero(present)
    data = _fixed(dtype, {"len": size, "v": x[rows]}, rows)
    nulls = np.flatnonzero(~present)
    return [_Group(rows, data), _constant(NULL_FIELD, nulls)]


@dataclass(frozen=True)
class Columns:
    """Checked observation columns of one batch."""

    t_us: np.ndarray
    fix_us: np.ndarray
    fix_present: np.ndarray
    numbers: dict[str, tuple[np.ndarray, np.ndarray]]
    on: np.ndarray
    reason: np.ndarray
    quality: list[tuple[str, ...]]
    quality_code: np.ndarray

    def __len__(self) -> int:
        return len(self.t_us)

    def body_fields(self, calibration_id: str | None) -> list[list[_Group]]:
        """COPY fields t … calibration_id (``copy_format.OBSERVATION_COLUMNS`` order)."""
        everyone = np.arange(len(self))
        lat, _ = self.numbers["lat"]
        lon, _ = self.numbers["lon"]
        point = _fixed(
            _POINT,
            {"len": 25, "order": 1, "type": EWKB_POINT_4326, "srid": 4326, "x": lon, "y": lat},
            everyone,
        )
        flag = self.on.astype(np.int64) * len(_REASONS) + self.reason
        flags = [
            _constant(flag_and_reason(bool(c // len(_REASONS)), _REASONS[c % len(_REASONS)]),
                      np.flatnonzero(flag == c))
            for c in np.unique(flag)
        ]  # fmt: skip
        quality = [
            _constant(varchar_array(q), np.flatnonzero(self.quality_code == j))
            for j, q in enumerate(self.quality)
        ]
        pg_t = self.t_us - _PG_EPOCH_US
        return [
            [_Group(everyone, _fixed(_TS, {"len": 8, "v": pg_t}, everyone))],
            _nullable(_TS, self.fix_us - _PG_EPOCH_US, self.fix_present, 8),
            [_Group(everyone, point)],
            [_Group(everyone, _fixed(_F4, {"len": 4, "v": self.numbers["mu"][0]}, everyone))],
            _nullable(_F4, *self.numbers["speed_mps"], 4),
            _nullable(_F4, *self.numbers["heading_deg"], 4),
            flags,
            quality,
            [_constant(varchar(calibration_id), everyone)],
        ]

    def optional_field(self, name: str) -> list[bytes]:
        """An optional float column (``alt_m``, ``spread_rate_kg_per_lane_km``) as one
        COPY field per row (``NULL_FIELD`` where not given)."""
        x, present = self.numbers[name]
        out = [NULL_FIELD] * len(self)
        rows = np.flatnonzero(present)
        packed = _fixed(_F4, {"len": 4, "v": x[rows]}, rows).tobytes()
        width = _F4.itemsize
        for k, i in enumerate(rows.tolist()):
            out[i] = packed[k * width : (k + 1) * width]
        return out

    def newest_position(self, received_at: datetime, tolerance_s: float) -> Position | None:
        """The newest observation by position time (fix, else device), as v1's rule."""
        pt = np.where(self.fix_present, self.fix_us, self.t_us)
        horizon = unix_us(received_at) + int(tolerance_s * 1e6)
        usable = np.flatnonzero(pt <= horizon)
        if not len(usable):
            return None
        i = int(usable[np.argmax(pt[usable])])

        def value(name: str) -> float | None:
            x, present = self.numbers[name]
            return float(x[i]) if present[i] else None

        return Position(
            time=from_unix_us(int(pt[i])),
            lon=float(self.numbers["lon"][0][i]),
            lat=float(self.numbers["lat"][0][i]),
            mu=float(self.numbers["mu"][0][i]),
            speed_mps=value("speed_mps"),
            heading_deg=value("heading_deg"),
            applicator_on=bool(self.on[i]),
            applicator_reason=_REASONS[int(self.reason[i])],
        )


def check_columns(raw: Any, received_at: datetime | None) -> Columns:
    """The checked columns of ``observations`` (a parsed JSON value), or ``ColumnError``."""
    if not isinstance(raw, dict):
        raise ColumnError("", None, "dict_type", "observations should be an object of arrays")
    unknown = [k for k in raw if k not in OBSERVATION_COLUMNS_V2]
    if unknown:
        raise ColumnError(
            str(unknown[0]), None, "extra_forbidden", "Extra inputs are not permitted"
        )
    for spec in OBSERVATION_COLUMNS_V2.values():
        values = raw.get(spec.name)
        if values is None and spec.required:
            raise ColumnError(spec.name, None, "missing", "Field required")
        if values is not None and not isinstance(values, list):
            raise ColumnError(spec.name, None, "list_type", "Input should be a valid array")
    n = len(raw["t_us"])
    if n > MAX_RECORDS_PER_BATCH:
        raise ColumnError("t_us", None, "too_long", f"at most {MAX_RECORDS_PER_BATCH} observations")
    for name, values in raw.items():
        if values is not None and len(values) != n:
            raise ColumnError(
                name, None, "length_mismatch", f"{len(values)} values, but t_us has {n}"
            )
    latest_us = None
    if received_at is not None:
        latest_us = unix_us(received_at) + int(MAX_FUTURE_S * 1e6)
    specs = OBSERVATION_COLUMNS_V2
    t_us, _ = _times_us(specs["t_us"], raw["t_us"], latest_us, received_at)
    _increasing(t_us)
    fix = raw.get("fix_time_us")
    fix_us, fix_present = (
        _times_us(specs["fix_time_us"], fix, latest_us, received_at)
        if fix is not None
        else (np.zeros(n, np.int64), np.zeros(n, bool))
    )
    numbers = {}
    for name in NUMBER_COLUMNS:
        values = raw.get(name)
        numbers[name] = (
            _numbers(specs[name], values)
            if values is not None
            else (np.full(n, np.nan), np.zeros(n, bool))
        )
    on_values = raw.get("applicator_on")
    if on_values is not None:
        _types_ok("applicator_on", on_values, frozenset({bool}), "boolean")
    on = np.array(on_values, dtype=bool) if on_values is not None else np.zeros(n, bool)
    reasons = raw.get("applicator_reason")
    reason = (
        _categories(specs["applicator_reason"], reasons, _REASONS)
        if reasons is not None
        else np.zeros(n, np.int64) + _REASONS.index(ApplicatorReason.NONE.value)
    )
    flags = raw.get("quality")
    no_flags: list[tuple[str, ...]] = [()]
    quality, quality_code = (
        _quality(flags) if flags is not None else (no_flags, np.zeros(n, np.int64))
    )
    return Columns(t_us, fix_us, fix_present, numbers, on, reason, quality, quality_code)


def _problem_from_custom(err: PydanticCustomError) -> FieldProblem:
    ctx = err.context or {}
    field = (
        f"{ctx.get('field')}[{ctx.get('index')}].{ctx.get('attr')}"
        if ctx.get("field")
        else "(body)"
    )
    return FieldProblem(field=field, index=ctx.get("index"), message=err.message(), type=err.type)


def _invalid(problem: FieldProblem) -> InvalidInputError:
    return InvalidInputError(f"1 invalid field(s): {problem.field}", [problem])


def parse_v2(raw: bytes, received_at: datetime, tolerance_s: float) -> PreparedBatch:
    """Parse, check and format an ``upload-batch/2`` body; ``InvalidInputError`` (422) names
    the first problem (field and index), as for v1."""
    try:
        doc = orjson.loads(raw)
    except orjson.JSONDecodeError as exc:
        raise _invalid(
            FieldProblem(field="(body)", message=f"Invalid JSON: {exc}", type="json_invalid")
        ) from None
    if not isinstance(doc, dict):
        raise _invalid(
            FieldProblem(field="(body)", message="Input should be an object", type="model_type")
        )
    observations = doc.pop("observations", None)
    try:
        header = BatchHeaderV2.model_validate(doc)
        columns = check_columns(observations, received_at) if observations is not None else None
        latest = received_at + timedelta(seconds=MAX_FUTURE_S)
        check_record_times("events", header.events, received_at, latest)
        if columns is None and not header.events:
            raise _invalid(
                FieldProblem(
                    field="(body)",
                    message="the batch has no observations and no events",
                    type="empty_batch",
                )
            )
        firsts = [e.t for e in header.events[:1]]
        lasts = [e.t for e in header.events[-1:]]
        if columns is not None and len(columns):
            firsts.append(from_unix_us(int(columns.t_us[0])))
            lasts.append(from_unix_us(int(columns.t_us[-1])))
        if not firsts:
            raise _invalid(
                FieldProblem(
                    field="(body)",
                    message="the batch has no observations and no events",
                    type="empty_batch",
                )
            )
        check_span(firsts, lasts)
    except ValidationError as exc:
        raise invalid_from_validation(exc) from None
    except ColumnError as exc:
        raise _invalid(exc.problem) from None
    except PydanticCustomError as exc:
        raise _invalid(_problem_from_custom(exc)) from None
    return _prepare(header, columns, received_at, tolerance_s)


def _prepare(
    header: BatchHeaderV2, columns: Columns | None, received_at: datetime, tolerance_s: float
) -> PreparedBatch:
    """The batch's digest now, its COPY stream when the run id is known."""
    if columns is not None and not len(columns):
        columns = None
    times = [e.t for e in header.events]
    months: list[tuple[int, int]] = []
    rows = ObservationRows([], [], [])
    if columns is not None:
        ends = [from_unix_us(int(columns.t_us[i])) for i in (0, -1)]
        times += ends
        months = sorted({(t.year, t.month) for t in ends})
        data, row_ends = _pack(len(columns), columns.body_fields(header.calibration_id))
        rows = ObservationRows(
            bodies=_split(data, row_ends),
            altitudes=columns.optional_field("alt_m"),
            rates=columns.optional_field("spread_rate_kg_per_lane_km"),
        )
    cols = columns

    def observation_times() -> list[datetime]:
        if cols is None:
            return []
        return [from_unix_us(int(t)) for t in cols.t_us]

    return PreparedBatch(
        batch_id=header.batch_id,
        run_id=header.run_id,
        calibration_id=header.calibration_id,
        observation_count=len(cols) if cols is not None else 0,
        events=header.events,
        first_t=min(times),
        last_t=max(times),
        months=months,
        digest=content_digest(
            header.batch_id,
            header.run_id,
            header.calibration_id,
            rows.digest_bytes(),
            header.events,
        ),
        newest_position=cols.newest_position(received_at, tolerance_s) if cols else None,
        copy_rows=rows.copy_data,
        observation_times=observation_times,
    )
