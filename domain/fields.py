"""Field types for everything a client sends: text PostgreSQL can store, strict finite
numbers, ISO 8601 times within a sane range. Defined once; the upload wire format
(``domain.upload``) and the server's request schemas (``server.schemas``) use them.

Why each exists:

* ``Text``: PostgreSQL refuses the NUL character (``\\x00``) in text and JSONB, so a NUL
  must be a 422 naming the field, never a 500 from the database.
* ``Number`` / ``Flag``: strict (``"45.0"`` and ``true`` are not numbers, ``1`` is not a
  bool) and finite (no NaN or Infinity, which JSON does not have and PostgreSQL JSONB
  refuses).
* ``Time``: timezone-aware ISO 8601 only (not Unix seconds such as ``0.5``), between
  ``TIME_MIN`` and ``TIME_MAX`` so that arithmetic on it (a default window of 24 h before
  it) cannot overflow.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from datetime import UTC, datetime
from typing import Annotated, Any

from pydantic import (
    AfterValidator,
    AwareDatetime,
    BeforeValidator,
    Field,
    GetCoreSchemaHandler,
    GetJsonSchemaHandler,
    Strict,
)
from pydantic.json_schema import JsonSchemaValue
from pydantic_core import PydanticCustomError, core_schema

NUL_FREE_PATTERN = r"^[^\x00]*$"
"""JSON Schema (ECMA 262) pattern of a string without NUL characters."""

TIME_MIN = datetime(1970, 1, 1, tzinfo=UTC)
TIME_MAX = datetime(2100, 1, 1, tzinfo=UTC)
"""Times a client may send anywhere (queries, bodies); uploads are bounded more tightly."""


def _no_nul(value: str) -> str:
    if "\x00" in value:
        raise PydanticCustomError(
            "string_nul", "text must not contain the NUL character (\\x00)", {}
        )
    return value


@dataclass(frozen=True)
class NulFree:
    """Annotation: the string (or str subtype) holds no NUL; the JSON Schema says so."""

    def __get_pydantic_core_schema__(
        self, source: Any, handler: GetCoreSchemaHandler
    ) -> core_schema.CoreSchema:
        return core_schema.no_info_after_validator_function(_no_nul, handler(source))

    def __get_pydantic_json_schema__(
        self, schema: core_schema.CoreSchema, handler: GetJsonSchemaHandler
    ) -> JsonSchemaValue:
        out = handler(schema)
        out.setdefault("pattern", NUL_FREE_PATTERN)
        return out


@dataclass(frozen=True)
class NotNull:
    """Annotation on ``X | None`` fields of a patch (default ``None`` = "unchanged"): the
    field may be left out but not sent as ``null``; the JSON Schema is ``X``'s."""

    def __get_pydantic_core_schema__(
        self, source: Any, handler: GetCoreSchemaHandler
    ) -> core_schema.CoreSchema:
        schema = handler(source)
        return schema["schema"] if schema["type"] == "nullable" else schema


Text = Annotated[str, NulFree()]
"""Any text a client sends (names, ids, descriptions, parameter keys and values)."""


Number = Annotated[float, Strict(), Field(allow_inf_nan=False)]
"""A finite JSON number (an integer is fine; a string or a bool is not)."""
Flag = Annotated[bool, Strict()]
"""``true`` or ``false`` (not ``1``, not ``"yes"``)."""

_NUMERIC = re.compile(r"^\s*[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?\s*$")


def _iso_only(value: Any) -> Any:
    """Refuse Unix seconds (pydantic would read ``"0.5"`` as 1970-01-01T00:00:00.5)."""
    if isinstance(value, bool | int | float) or (isinstance(value, str) and _NUMERIC.match(value)):
        raise PydanticCustomError(
            "time_iso8601",
            "give an ISO 8601 time with a time zone, e.g. 2026-01-05T06:00:00Z (not {value})",
            {"value": value},
        )
    return value


def _in_range(value: datetime) -> datetime:
    if not TIME_MIN <= value <= TIME_MAX:
        raise PydanticCustomError(
            "time_range",
            "time {time} is outside {lo} .. {hi}",
            {"time": value.isoformat(), "lo": TIME_MIN.isoformat(), "hi": TIME_MAX.isoformat()},
        )
    return value


Time = Annotated[AwareDatetime, BeforeValidator(_iso_only), AfterValidator(_in_range)]
"""A timezone-aware ISO 8601 time between ``TIME_MIN`` and ``TIME_MAX``."""
