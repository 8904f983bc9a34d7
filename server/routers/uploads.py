"""Truck uploads: POST a batch of observations and events (JSON, optionally gzip)."""

from __future__ import annotations

from dataclasses import dataclass
from datetime import UTC, datetime
from typing import Annotated

from fastapi import APIRouter, Depends, Request, Response, status
from pydantic import ValidationError

from domain.upload import (
    UPLOAD_V1_MEDIA_TYPE,
    UPLOAD_V2_MEDIA_TYPE,
    UploadAck,
    UploadBatch,
)
from server.auth import CurrentTruckId
from server.deps import SessionDep, SettingsDep
from server.errors import (
    UnsupportedMediaTypeError,
    invalid_from_validation,
    problem_responses,
)
from server.services import body, columnar, ingest
from server.services.copy_format import PreparedBatch, prepare_v1

router = APIRouter(prefix="/api/v1", tags=["uploads"])

ACCEPT_POST = f"{UPLOAD_V2_MEDIA_TYPE}, {UPLOAD_V1_MEDIA_TYPE}"
"""The upload formats this server takes (sent with a 415, RFC 9110 Accept-Post)."""


@dataclass(frozen=True)
class ReceivedUpload:
    """A checked batch and the server's receipt time (taken when the body arrived)."""

    batch: PreparedBatch
    received_at: datetime


def _parse(media_type: str, raw: bytes, received_at: datetime) -> PreparedBatch:
    tolerance_s = ingest.POSITION_CLOCK_TOLERANCE_S
    if media_type == UPLOAD_V2_MEDIA_TYPE:
        return columnar.parse_v2(raw, received_at, tolerance_s)
    try:
        batch = UploadBatch.model_validate_json(raw, context={"received_at": received_at})
    except ValidationError as exc:
        raise invalid_from_validation(exc) from None
    return prepare_v1(batch, received_at, tolerance_s)


async def received_upload(request: Request, settings: SettingsDep) -> ReceivedUpload:
    """Read (≤ max_upload_bytes, before and after gzip), then check the batch (either format)."""
    limit = settings.max_upload_bytes
    content_type = request.headers.get("content-type", "").split(";")[0].strip().lower()
    if content_type not in (UPLOAD_V1_MEDIA_TYPE, UPLOAD_V2_MEDIA_TYPE):
        raise UnsupportedMediaTypeError(
            f"Content-Type {content_type!r}: send {UPLOAD_V2_MEDIA_TYPE} (upload-batch/2) "
            f"or {UPLOAD_V1_MEDIA_TYPE} (upload-batch/1)",
            accept_post=ACCEPT_POST,
        )
    # a declared Content-Length over the limit never gets here (BodyLimitMiddleware)
    raw = await body.read_limited(request.stream(), limit)
    received_at = datetime.now(UTC)
    raw = body.decode(raw, request.headers.get("content-encoding"), limit)
    return ReceivedUpload(_parse(content_type, raw, received_at), received_at)


_REQUEST_BODY = {
    "required": True,
    "description": "An upload batch: `upload-batch/1` (`domain.upload.UploadBatch`, one "
    "object per record) or `upload-batch/2` (`domain.upload.UploadBatchV2`, the observations "
    "as one array per field), told apart by Content-Type. May be gzip-compressed with "
    "`Content-Encoding: gzip`; at most `max_upload_bytes` compressed and decompressed.",
    "content": {
        UPLOAD_V1_MEDIA_TYPE: {"schema": {"$ref": "#/components/schemas/UploadBatch"}},
        UPLOAD_V2_MEDIA_TYPE: {"schema": {"$ref": "#/components/schemas/UploadBatchV2"}},
    },
}
_ENCODING_HEADER = {
    "name": "Content-Encoding",
    "in": "header",
    "required": False,
    "schema": {"type": "string", "enum": ["identity", "gzip"]},
}


@router.post(
    "/uploads",
    response_model=UploadAck,
    status_code=status.HTTP_201_CREATED,
    summary="Upload a batch of observations and events from a truck",
    description="Idempotent by `batch_id`: a retry of a stored batch answers 200 with "
    "`duplicate: true` and stores nothing; the same id with other content is 409. A batch "
    "is stored whole in one transaction or not at all. Only a truck token may upload, "
    "and only into its own truck's runs.",
    responses={
        200: {"model": UploadAck, "description": "A retry: the batch was already stored"},
        **problem_responses(400, 401, 403, 409, 413, 415, 422),
    },
    openapi_extra={"requestBody": _REQUEST_BODY, "parameters": [_ENCODING_HEADER]},
)
def post_upload(
    truck_id: CurrentTruckId,
    upload: Annotated[ReceivedUpload, Depends(received_upload)],
    request: Request,
    response: Response,
    session: SessionDep,
) -> UploadAck:
    engine = request.app.state.engine
    ack = ingest.store_batch(session, engine, truck_id, upload.batch, upload.received_at)
    if ack.duplicate:
        response.status_code = status.HTTP_200_OK
    return ack
