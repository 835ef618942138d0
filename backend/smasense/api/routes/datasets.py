"""Dataset import: ``POST /api/datasets`` (multipart field ``file``)."""

from typing import Annotated, Literal

from fastapi import APIRouter, File, Form, UploadFile, status

import json

from ...datasets import DatasetError, import_dataset
from ..deps import StorageDep, Writer

router = APIRouter(tags=["datasets"])


@router.post("/api/datasets", status_code=status.HTTP_201_CREATED, dependencies=Writer)
async def import_file(storage: StorageDep, file: Annotated[UploadFile, File(description="CSV, Parquet or ezloophw log")],
                      format: Annotated[Literal["csv", "parquet", "ezloophw"] | None, Form()] = None,
                      mapping: Annotated[str | None, Form(description="ezloophw: JSON {actuator, temperature, tags}")] = None) -> dict:
    data = await file.read()
    parsed = None
    if mapping is not None:
        try:
            parsed = json.loads(mapping)
        except json.JSONDecodeError as exc:
            raise DatasetError(f"mapping is not JSON: {exc}") from None
    return import_dataset(storage, data, file.filename or "upload", fmt=format, mapping=parsed)
