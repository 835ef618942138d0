"""Typed dependencies: the session, storage and settings live on ``app.state``, built by the factory."""

from __future__ import annotations

from typing import Annotated

from fastapi import Depends, HTTPException, Path, Request, status

from smasense import limits
from smasense.api.access import bearer_matches
from smasense.config import Settings
from smasense.live.session import Session
from smasense.storage import Storage


def get_session(request: Request) -> Session:
    return request.app.state.session


def get_storage(request: Request) -> Storage:
    return request.app.state.storage


def get_settings(request: Request) -> Settings:
    return request.app.state.settings


def require_token(request: Request) -> None:
    """When SMASENSE_API_TOKEN is set, state-changing requests need ``Authorization: Bearer <token>``."""
    token = request.app.state.settings.api_token
    if token is None:
        return
    if not bearer_matches(request.headers.get("authorization", ""), token):
        raise HTTPException(status.HTTP_401_UNAUTHORIZED, "missing or wrong bearer token",
                            headers={"WWW-Authenticate": "Bearer"})


SessionDep = Annotated[Session, Depends(get_session)]
StorageDep = Annotated[Storage, Depends(get_storage)]
SettingsDep = Annotated[Settings, Depends(get_settings)]
Writer = [Depends(require_token)]

# database ids: positive 63-bit integers (SQLite and PostgreSQL BIGINT); anything else is a 422, not a 500
Id = Annotated[int, Path(ge=1, le=limits.RUN_ID_MAX)]
