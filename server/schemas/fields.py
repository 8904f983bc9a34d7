"""Bounded field types for ids, paging and times in requests (path, query and body alike).

An id beyond its column's integer range can name no row; refusing it here answers 422
naming the field, where the database would fail the whole statement (a 500). The text,
number and time types come from ``domain.fields`` (shared with the truck's wire format).
"""

from __future__ import annotations

from typing import Annotated

from pydantic import Field, Strict

from domain.fields import TIME_MAX, TIME_MIN, Flag, Number, Text, Time

INT4_MAX = 2**31 - 1
INT8_MAX = 2**63 - 1

Id = Annotated[int, Field(ge=1, le=INT4_MAX)]
"""An ``integer`` (int4) primary or foreign key: trucks, users, routes, segments."""
BigId = Annotated[int, Field(ge=1, le=INT8_MAX)]
"""A ``bigint`` (int8) key: runs, slippery spots, road pieces."""
Offset = Annotated[int, Field(ge=0, le=INT8_MAX)]
"""Rows to skip when paging."""
IdIn = Annotated[Id, Strict()]
BigIdIn = Annotated[BigId, Strict()]
"""The same in a JSON body, where a number is a number (``"5"`` is refused); path and
query values are text by nature, so ``Id`` and ``BigId`` read them from digits."""
QueryNumber = Annotated[float, Field(allow_inf_nan=False)]
"""A finite number given in a query string."""

__all__ = [
    "INT4_MAX",
    "INT8_MAX",
    "TIME_MAX",
    "TIME_MIN",
    "BigId",
    "BigIdIn",
    "Flag",
    "Id",
    "IdIn",
    "Number",
    "Offset",
    "QueryNumber",
    "Text",
    "Time",
]
