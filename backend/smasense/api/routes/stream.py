"""``GET /api/stream/history``: the live session's recent samples, decimated for a long window.

(The URL keeps its first name; in the code these are the session's ``recent`` samples, a ring.)"""

from fastapi import APIRouter, Query

from smasense import limits
from smasense.api.deps import SessionDep
from smasense.decimate import minmax, to_rows, window

router = APIRouter(prefix="/api/stream", tags=["stream"])


@router.get("/history")
def history(
    session: SessionDep,
    t0: float | None = Query(None, ge=-limits.MAX_ABS_T_S, le=limits.MAX_ABS_T_S, description="session time, s"),
    t1: float | None = Query(None, ge=-limits.MAX_ABS_T_S, le=limits.MAX_ABS_T_S, description="session time, s"),
    max_points: int = Query(2000, ge=2, le=limits.MAX_POINTS, description="min/max per time bucket: peaks survive"),
) -> dict:
    """Samples of the live session (``t`` in seconds since it started, ``run_id`` the recording run or
    null), from its in-memory ring of recent samples (``recent_s`` of the loop, set at start-up)."""
    ring = session.recent
    arrays = minmax(window(ring.arrays(), t0, t1), max_points)
    return {
        "session_id": session.id,
        "columns": list(ring.fields),
        "held_rows": len(ring),
        "capacity_rows": ring.capacity,
        "rows": to_rows(arrays, ring.fields),
    }
