"""Dataset import: ``POST /api/datasets`` (multipart field ``file``).

A plain ``def``: FastAPI runs it on a worker thread, so parsing a large file never holds the event
loop (the emergency stop included). The body is bounded by the server's ``max_upload_mb`` before it
is read (api/access.py); the filename is kept as a label only, never used as a path.
"""

import json
from typing import Annotated, Literal

from fastapi import APIRouter, File, Form, Request, UploadFile, status

from smasense.api.deps import StorageDep, Writer
from smasense.datasets.imports import import_dataset
from smasense.errors import DatasetError

router = APIRouter(tags=["datasets"])

CHUNK = 1 << 20


@router.post("/api/datasets", status_code=status.HTTP_201_CREATED, dependencies=Writer)
def import_file(storage: StorageDep, request: Request,
                file: Annotated[UploadFile, File(description="CSV, Parquet or ezloophw log")],
                format: Annotated[Literal["csv", "parquet", "ezloophw"] | None, Form()] = None,
                mapping: Annotated[str | None, Form(description="ezloophw: JSON {actuator, temperature, tags}")] = None) -> dict:
    limit = int(request.app.state.settings.max_upload_mb * 2**20)
    parts, size = [], 0
    while chunk := file.file.read(CHUNK):        # spooled by the form parser; read here, off the event loop
        size += len(chunk)
        if size > limit:
            raise DatasetError(f"file over {limit} bytes")
        parts.append(chunk)
    parsed = None
    if mapping is not None:
        try:
            parsed = json.loads(mapping)
        except json.JSONDecodeError as exc:
            raise DatasetError(f"mapping is not JSON: {exc}") from None
    name = (file.filename or "upload").replace("\\", "/").rsplit("/", 1)[-1][:200]
    return import_dataset(storage, b"".join(parts), name, fmt=format, mapping=parsed)
