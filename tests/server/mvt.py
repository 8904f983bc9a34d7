"""A minimal Mapbox Vector Tile reader (protobuf wire format) to check tiles in tests."""

from __future__ import annotations

import struct
from typing import Any


def _varint(buf: bytes, i: int) -> tuple[int, int]:
    shift = result = 0
    while True:
        b = buf[i]
        i += 1
        result |= (b & 0x7F) << shift
        if not b & 0x80:
            return result, i
        shift += 7


def _fields(buf: bytes) -> list[tuple[int, Any]]:
    """(field number, value) pairs: ints for varints, bytes for length-delimited."""
    out, i = [], 0
    while i < len(buf):
        key, i = _varint(buf, i)
        num, wire = key >> 3, key & 7
        if wire == 0:
            v, i = _varint(buf, i)
        elif wire == 2:
            n, i = _varint(buf, i)
            v, i = buf[i : i + n], i + n
        elif wire == 1:
            v, i = buf[i : i + 8], i + 8
        elif wire == 5:
            v, i = buf[i : i + 4], i + 4
        else:
            raise ValueError(f"unsupported wire type {wire}")
        out.append((num, v))
    return out


def _packed(buf: bytes) -> list[int]:
    vals, i = [], 0
    while i < len(buf):
        v, i = _varint(buf, i)
        vals.append(v)
    return vals


def _value(buf: bytes) -> Any:
    ((num, v),) = _fields(buf)
    if num == 1:
        return v.decode()
    if num == 2:
        return struct.unpack("<f", v)[0]
    if num == 3:
        return struct.unpack("<d", v)[0]
    if num in (4, 5):
        return v
    if num == 6:
        return (v >> 1) ^ -(v & 1)
    return bool(v)


def decode(tile: bytes, *, geometry: bool = False) -> dict[str, list[dict[str, Any]]]:
    """Layer name → list of feature property dicts (plus ``_type`` 1/2/3, and with
    ``geometry`` the encoded commands and coordinates as ``_geom``)."""
    layers: dict[str, list[dict[str, Any]]] = {}
    for num, layer_buf in _fields(tile):
        if num != 3:
            continue
        fields = _fields(layer_buf)
        name = next(v.decode() for n, v in fields if n == 1)
        keys = [v.decode() for n, v in fields if n == 3]
        values = [_value(v) for n, v in fields if n == 4]
        feats = []
        for n, fbuf in fields:
            if n != 2:
                continue
            ff = _fields(fbuf)
            tags = next((_packed(v) for k, v in ff if k == 2), [])
            props = {keys[tags[j]]: values[tags[j + 1]] for j in range(0, len(tags), 2)}
            props["_type"] = next((v for k, v in ff if k == 3), 0)
            if geometry:
                props["_geom"] = tuple(next((_packed(v) for k, v in ff if k == 4), []))
            feats.append(props)
        layers[name] = feats
    return layers
