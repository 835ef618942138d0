from fastapi import APIRouter, Request

from smasense import __version__
from smasense.api.deps import SessionDep, SettingsDep
from smasense.api.schemas import Health

router = APIRouter(tags=["health"])


@router.get("/api/health", response_model=Health)
def health(session: SessionDep, settings: SettingsDep, request: Request) -> Health:
    db = settings.db_url.split(":", 1)[0]
    fox = getattr(request.app.state, "foxglove", None)
    return Health(status="ok", session_id=session.id, rig=session.description.kind, db=db, version=__version__,
                  foxglove_url=f"ws://{fox.host}:{fox.port}" if fox else None)
