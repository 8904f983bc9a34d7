"""Which upload format a request sent (``Content-Type``), and its checked batch.

``upload-batch/1`` is validated by pydantic (``domain.upload.UploadBatch``),
``upload-batch/2`` by numpy (``columnar.parse_v2``); either becomes a
``copy_format.PreparedBatch`` for ``ingest.store_batch``.
"""

from __future__ import annotations

from datetime import datetime

from pydantic import ValidationError

from domain.upload import UPLOAD_V1_MEDIA_TYPE, UPLOAD_V2_MEDIA_TYPE, UploadBatch
from server.errors import UnsupportedMediaTypeError, invalid_from_validation
from server.services import body, columnar, ingest
from server.services.copy_format import PreparedBatch, prepare_v1

ACCEPT_POST = f"{UPLOAD_V2_MEDIA_TYPE}, {UPLOAD_V1_MEDIA_TYPE}"
"""The upload formats this server takes (sent with a 415, RFC 9110 Accept-Post)."""


def checked_batch(
    content_type: str,
    content_encoding: str | None,
    raw: bytes,
    received_at: datetime,
    limit: int,
) -> PreparedBatch:
    """The batch in either format, checked: 415 (type or encoding), 400 or 413 (gzip,
    ≤ ``limit`` bytes decompressed), 422 (the batch, naming field and index)."""
    if content_type not in (UPLOAD_V1_MEDIA_TYPE, UPLOAD_V2_MEDIA_TYPE):
        raise UnsupportedMediaTypeError(
            f"Content-Type {content_type!r}: send {UPLOAD_V2_MEDIA_TYPE} (upload-batch/2) "
            f"or {UPLOAD_V1_MEDIA_TYPE} (upload-batch/1)",
            accept_post=ACCEPT_POST,
        )
    data = body.decode(raw, content_encoding, limit)
    tolerance_s = ingest.POSITION_CLOCK_TOLERANCE_S
    if content_type == UPLOAD_V2_MEDIA_TYPE:
        return columnar.parse_v2(data, received_at, tolerance_s)
    try:
        batch = UploadBatch.model_validate_json(data, context={"received_at": received_at})
    except ValidationError as exc:
        raise invalid_from_validation(exc) from None
    return prepare_v1(batch, received_at, tolerance_s)
