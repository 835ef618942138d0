"""Dataset import: ``POST /api/datasets`` (multipart field ``file``)."""

from typing import Annotated, Literal

from fastapi import APIRouter, File, Form, UploadFile, status

from ...datasets import import_dataset
from ..deps import StorageDep, Writer

router = APIRouter(tags=["datasets"])


@router.post("/api/datasets", status_code=status.HTTP_201_CREATED, dependencies=Writer)
async def import_file(storage: StorageDep, file: Annotated[UploadFile, File(description="CSV or Parquet")],
                      format: Annotated[Literal["csv", "parquet"] | None, Form()] = None) -> dict:
    data = await file.read()
    return import_dataset(storage, data, file.filename or "upload", fmt=format)
