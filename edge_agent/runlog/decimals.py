"""The fast path of the ``sensors.csv`` reader: rows of plain decimal numbers.

The recorder writes every cell as ``-?digits.digits`` (:data:`~edge_agent.runlog.sensors.
ROW_FORMAT`), or ``nan`` for a missing reading. Such text is parsed here without a
general float parser: a cell with its ``.`` and ``-`` removed is an integer ``m``
(numpy's C integer reader) and its value is ``±m / 10**k``, ``k`` its digits after the
point. For ``m < 2**53`` and ``k <= 22`` both ``m`` and ``10**k`` are exact doubles, so
the one IEEE division gives the double nearest to the decimal, which is what a
correctly rounding parser (``float()``, numpy's ``loadtxt``) returns: the same bits,
``-0.0`` included.

Anything else (an empty cell, ``NaN``, an exponent, a ``+``, spaces, CR line ends, a row
with another number of cells, a cell with other decimals than its column's first) makes
:func:`parse_plain_decimals` return ``None``, and the caller falls back to its careful
parsers, which accept what the spec allows and name the line of what it does not.
"""

from __future__ import annotations

import warnings

import numpy as np
from numpy.typing import NDArray

_PLAIN = b"0123456789-.,\nan"
_COMMA, _NEWLINE, _DOT, _MINUS, _N, _A = b",\n.-na"
_NEWLINE_TO_COMMA = bytes.maketrans(b"\n", b",")
_MAX_EXACT = 2**53
"""Integers below this are exact doubles."""
_MAX_CELL = 18
"""Longest cell taken: at most 18 digits, so no integer overflows int64 (longer cells
go the careful way)."""
_POW10 = np.array([float(10**k) for k in range(_MAX_CELL + 1)])
"""10**0 ... 10**18, each an exact double (5**18 < 2**53)."""


def parse_plain_decimals(chunk: bytes, ncols: int) -> NDArray[np.float64] | None:
    """``chunk`` (whole lines, each ending in ``\\n``) as a ``(rows, ncols)`` array, or
    ``None`` unless every row has ``ncols`` cells and every cell is ``nan`` or a number
    ``-?d*.d+`` (``-?d+`` in a column of integers) with as many decimals as the column's
    first number."""
    if not chunk.endswith(b"\n") or chunk.translate(None, _PLAIN):
        return None
    u = np.frombuffer(chunk, dtype=np.uint8)
    ends = np.flatnonzero((u == _COMMA) | (u == _NEWLINE))  # the byte after each cell
    n_cells = ends.size
    if n_cells == 0 or n_cells % ncols:
        return None
    seps = u[ends].reshape(-1, ncols)
    if not ((seps[:, -1] == _NEWLINE).all() and (seps[:, :-1] == _COMMA).all()):
        return None
    lengths = np.diff(ends, prepend=-1) - 1
    if lengths.max() > _MAX_CELL:
        return None
    starts = ends - lengths
    negative = u[starts] == _MINUS
    if chunk.count(b"-") != np.count_nonzero(negative):  # a minus sign only in front
        return None
    missing = _nan_cells(chunk, u, starts, lengths)
    if missing is None:
        return None
    decimals = _decimals(chunk, u, ends, lengths, missing, ncols)
    if decimals is None:
        return None
    digits = chunk.translate(_NEWLINE_TO_COMMA, b".-")[:-1]
    if missing.any():
        digits = digits.replace(b"nan", b"0")
    with warnings.catch_warnings():
        warnings.simplefilter("error", DeprecationWarning)  # numpy: "could not be read to its end"
        try:
            m = np.fromstring(digits, dtype=np.int64, sep=",")
        except (ValueError, DeprecationWarning):  # a cell without a digit
            return None
    if m.size != n_cells or m.max() >= _MAX_EXACT:
        return None
    values = m / _POW10[decimals]
    values *= np.where(negative, -1.0, 1.0)  # exact, -0.0 included; twice as fast as where=
    values[missing] = np.nan
    return values.reshape(-1, ncols)


def _nan_cells(
    chunk: bytes, u: NDArray[np.uint8], starts: NDArray[np.intp], lengths: NDArray[np.intp]
) -> NDArray[np.bool_] | None:
    """Which cells are exactly ``nan``; None if an ``n`` or ``a`` stands anywhere else."""
    n_count = chunk.count(b"n")
    if n_count == 0:
        return np.zeros(starts.size, dtype=bool)
    nan = (lengths == 3) & (u[starts] == _N)
    nan[nan] = (u[starts[nan] + 1] == _A) & (u[starts[nan] + 2] == _N)
    k = np.count_nonzero(nan)
    if n_count != 2 * k or chunk.count(b"a") != k:
        return None
    return nan


def _decimals(
    chunk: bytes,
    u: NDArray[np.uint8],
    ends: NDArray[np.intp],
    lengths: NDArray[np.intp],
    missing: NDArray[np.bool_],
    ncols: int,
) -> NDArray[np.intp] | None:
    """Digits after the point in each cell: its column's, as in the column's first number
    (0 without a point); None unless every number has exactly that many."""
    per_column = _column_decimals(chunk, ncols)
    if per_column is None:
        return None
    k = np.tile(per_column, ends.size // ncols)
    pointed = k > 0
    if missing.any():
        pointed &= ~missing
    if chunk.count(b".") != np.count_nonzero(pointed):
        return None
    # each cell that needs a point has one k digits before its end: with the count, no
    # cell has two and the others have none
    at = np.where(pointed, ends - k - 1, 0)
    if not np.where(pointed, (lengths > k) & (u[at] == _DOT), True).all():
        return None
    return k


def _column_decimals(chunk: bytes, ncols: int, rows: int = 100) -> NDArray[np.intp] | None:
    """Digits after the point in each column's first number within the first ``rows``
    rows (0 for a column of ``nan`` there); None for a row of another width."""
    found: list[int | None] = [None] * ncols
    start = 0
    for _ in range(rows):
        end = chunk.find(b"\n", start)
        if end < 0:
            break
        cells = chunk[start:end].split(b",")
        if len(cells) != ncols:
            return None
        for i, cell in enumerate(cells):
            if found[i] is None and cell != b"nan":
                point = cell.find(b".")
                found[i] = 0 if point < 0 else len(cell) - point - 1
        if None not in found:
            break
        start = end + 1
    return np.array([0 if k is None else k for k in found], dtype=np.intp)
