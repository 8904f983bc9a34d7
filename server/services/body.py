"""Read a request body within a size limit, decompressing gzip safely (no gzip bombs)."""

from __future__ import annotations

import zlib
from collections.abc import AsyncIterator

from server.errors import BadRequestError, PayloadTooLargeError, UnsupportedMediaTypeError


async def read_limited(chunks: AsyncIterator[bytes], limit: int) -> bytes:
    """The whole body, or 413 as soon as more than ``limit`` bytes have arrived."""
    parts, total = [], 0
    async for chunk in chunks:
        total += len(chunk)
        if total > limit:
            raise PayloadTooLargeError(f"body exceeds {limit} bytes")
        parts.append(chunk)
    return b"".join(parts)


def gunzip_limited(data: bytes, limit: int) -> bytes:
    """Decompress one gzip member, producing at most ``limit`` bytes (else 413)."""
    inflater = zlib.decompressobj(wbits=16 + zlib.MAX_WBITS)
    try:
        out = inflater.decompress(data, limit + 1)
    except zlib.error as exc:
        raise BadRequestError(f"body is not valid gzip: {exc}") from None
    if len(out) > limit:
        raise PayloadTooLargeError(f"decompressed body exceeds {limit} bytes")
    if not inflater.eof:
        raise BadRequestError("gzip body is truncated")
    if inflater.unused_data:
        raise BadRequestError("gzip body has trailing data (send one gzip member)")
    return out


def decode(data: bytes, content_encoding: str | None, limit: int) -> bytes:
    """The body as sent before ``Content-Encoding`` (identity or gzip)."""
    encoding = (content_encoding or "identity").strip().lower()
    if encoding == "identity":
        return data
    if encoding == "gzip":
        return gunzip_limited(data, limit)
    raise UnsupportedMediaTypeError(f"Content-Encoding {encoding!r}: send identity or gzip")
