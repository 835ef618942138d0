from fastapi import APIRouter

from ... import __version__
from ..deps import SessionDep, SettingsDep
from ..schemas import Health

router = APIRouter(tags=["health"])


@router.get("/api/health", response_model=Health)
def health(session: SessionDep, settings: SettingsDep) -> Health:
    db = settings.db_url.split(":", 1)[0]
    return Health(status="ok", session_id=session.id, rig=session.description.kind, db=db, version=__version__)
