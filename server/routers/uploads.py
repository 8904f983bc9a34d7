"""Truck uploads: POST a batch of observations and events (JSON, optionally gzip)."""

from __future__ import annotations

from contextlib import contextmanager
from dataclasses import dataclass
from datetime import UTC, datetime
from typing import Annotated

from fastapi import APIRouter, Depends, Request, Response, status

from domain.upload import UPLOAD_V1_MEDIA_TYPE, UPLOAD_V2_MEDIA_TYPE, UploadAck
from server.auth import BearerCredentials, SessionCookie, authenticate_truck
from server.db import session_scope
from server.deps import get_app_settings
from server.errors import problem_responses
from server.services import body, ingest, upload_formats

router = APIRouter(prefix="/api/v1", tags=["uploads"])


@dataclass(frozen=True)
class RawUpload:
    """A request's body as sent (at most ``max_upload_bytes``), its declared type and
    encoding, and the server's receipt time (taken when the body had arrived)."""

    content_type: str
    content_encoding: str | None
    body: bytes
    received_at: datetime


async def raw_upload(request: Request) -> RawUpload:
    """Read the body on the event loop (≤ max_upload_bytes, else 413); everything else
    (auth, type, gzip, checks, storing) is the endpoint's one worker-thread call."""
    settings = get_app_settings(request)
    # a declared Content-Length over the limit never gets here (BodyLimitMiddleware)
    raw = await body.read_limited(request.stream(), settings.max_upload_bytes)
    return RawUpload(
        content_type=request.headers.get("content-type", "").split(";")[0].strip().lower(),
        content_encoding=request.headers.get("content-encoding"),
        body=raw,
        received_at=datetime.now(UTC),
    )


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
    bearer: BearerCredentials,
    cookie: SessionCookie,
    upload: Annotated[RawUpload, Depends(raw_upload)],
    request: Request,
    response: Response,
) -> UploadAck:
    # One thread-pool call for the request (its dependencies are async): the truck's token
    # (as CurrentTruckId: 401, 403), then the batch (415, 400, 413, 422), then store it.
    settings = get_app_settings(request)
    with contextmanager(session_scope)(request.app.state.session_factory) as session:
        truck_id = authenticate_truck(session, settings, bearer, cookie)
        batch = upload_formats.checked_batch(
            upload.content_type,
            upload.content_encoding,
            upload.body,
            upload.received_at,
            settings.max_upload_bytes,
        )
        ack = ingest.store_batch(
            session, request.app.state.engine, truck_id, batch, upload.received_at
        )
    if ack.duplicate:
        response.status_code = status.HTTP_200_OK
    return ack
