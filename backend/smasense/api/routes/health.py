from fastapi import APIRouter

from smasense import __version__
from smasense.api.deps import SessionDep, SettingsDep
from smasense.api.schemas import Health

router = APIRouter(tags=["health"])


@router.get("/api/health", response_model=Health)
def health(session: SessionDep, settings: SettingsDep) -> Health:
    db = settings.db_url.split(":", 1)[0]
    return Health(status="ok", session_id=session.id, rig=session.description.kind, db=db, version=__version__)
