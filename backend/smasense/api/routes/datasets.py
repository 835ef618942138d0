"""Dataset import: ``POST /api/datasets`` (multipart field ``file``).

A plain ``def``: FastAPI runs it on a worker thread, and the file is parsed in the import worker
process (``datasets/worker.py``), so a large or hostile file holds neither the event loop nor the
control loop and its watchdog. The body is bounded by the server's ``max_upload_mb`` before it is
read (api/access.py) and copied to a temporary file a MiB at a time; the filename is kept as a label
only, never used as a path.
"""

import json
import tempfile
from pathlib import Path
from typing import Annotated, Literal

from fastapi import APIRouter, File, Form, Request, UploadFile, status

from smasense.api.deps import StorageDep, Writer
from smasense.datasets.imports import import_dataset
from smasense.errors import DatasetError

router = APIRouter(tags=["datasets"])

CHUNK = 1 << 20


@router.post("/api/datasets", status_code=status.HTTP_201_CREATED, dependencies=Writer)
def import_file(
    storage: StorageDep,
    request: Request,
    file: Annotated[UploadFile, File(description="CSV, Parquet or ezloophw log")],
    format: Annotated[Literal["csv", "parquet", "ezloophw"] | None, Form()] = None,
    mapping: Annotated[str | None, Form(description="ezloophw: JSON {actuator, temperature, tags}")] = None,
) -> dict:
    limit = int(request.app.state.settings.max_upload_mb * 2**20)
    parsed = None
    if mapping is not None:
        try:
            parsed = json.loads(mapping)
        except (json.JSONDecodeError, RecursionError) as exc:
            raise DatasetError(f"mapping is not JSON: {exc}") from None
    name = (file.filename or "upload").replace("\\", "/").rsplit("/", 1)[-1][:200]
    with tempfile.NamedTemporaryFile(prefix="smasense-upload-") as tmp:
        size = 0
        while chunk := file.file.read(CHUNK):    # spooled by the form parser; copied here a MiB at a time
            size += len(chunk)
            if size > limit:
                raise DatasetError(f"file over {limit} bytes")
            tmp.write(chunk)
        tmp.flush()
        return import_dataset(storage, Path(tmp.name), name, fmt=format, mapping=parsed)
