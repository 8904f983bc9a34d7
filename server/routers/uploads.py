"""Truck uploads: POST a batch of observations and events (JSON, optionally gzip)."""

from __future__ import annotations

from dataclasses import dataclass
from datetime import UTC, datetime
from typing import Annotated

from fastapi import APIRouter, Depends, Request, Response, status
from pydantic import ValidationError

from domain.upload import UploadAck, UploadBatch
from server.auth import CurrentTruckId
from server.deps import SessionDep, SettingsDep
from server.errors import (
    UnsupportedMediaTypeError,
    invalid_from_validation,
    problem_responses,
)
from server.services import body, ingest

router = APIRouter(prefix="/api/v1", tags=["uploads"])


@dataclass(frozen=True)
class ReceivedUpload:
    """A validated batch and the server's receipt time (taken when the body arrived)."""

    batch: UploadBatch
    received_at: datetime


async def received_upload(request: Request, settings: SettingsDep) -> ReceivedUpload:
    """Read (≤ max_upload_bytes, before and after gzip), then validate the batch."""
    limit = settings.max_upload_bytes
    content_type = request.headers.get("content-type", "").split(";")[0].strip().lower()
    if content_type != "application/json":
        raise UnsupportedMediaTypeError(f"Content-Type {content_type!r}: send application/json")
    # a declared Content-Length over the limit never gets here (BodyLimitMiddleware)
    raw = await body.read_limited(request.stream(), limit)
    received_at = datetime.now(UTC)
    raw = body.decode(raw, request.headers.get("content-encoding"), limit)
    try:
        batch = UploadBatch.model_validate_json(raw, context={"received_at": received_at})
    except ValidationError as exc:
        raise invalid_from_validation(exc) from None
    return ReceivedUpload(batch, received_at)


_REQUEST_BODY = {
    "required": True,
    "description": "An upload batch (`domain.upload.UploadBatch`). May be gzip-compressed "
    "with `Content-Encoding: gzip`; at most `max_upload_bytes` compressed and decompressed.",
    "content": {"application/json": {"schema": {"$ref": "#/components/schemas/UploadBatch"}}},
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
