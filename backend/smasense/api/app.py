"""The app factory: builds settings, storage, rig, session and broadcaster in the lifespan.

Tests inject their own ``settings`` or a ready ``rig``; nothing is built at import time.
"""

from __future__ import annotations

import asyncio
import gc
import logging
from contextlib import asynccontextmanager
from pathlib import Path

import plotly
from fastapi import FastAPI, HTTPException, Request, status
from fastapi.encoders import jsonable_encoder
from fastapi.exceptions import RequestValidationError
from fastapi.responses import FileResponse, JSONResponse
from fastapi.staticfiles import StaticFiles

from smasense import __version__
from smasense.api import openapi, ws
from smasense.api.access import BodyLimit, SameOrigin, TrustedHost, ViewingToken
from smasense.api.routes import campaigns as campaign_routes
from smasense.api.routes import datasets, estimators, health, runs, stream, thermal_models, workflow
from smasense.api.routes import jobs as job_routes
from smasense.api.routes import rig as rig_routes
from smasense.api.routes import twin as twin_routes
from smasense.config import Settings
from smasense.control.trip import HardTrip
from smasense.datasets import worker as import_worker
from smasense.errors import HTTP_STATUS, ParamError
from smasense.experiments.campaigns import Campaigns
from smasense.experiments.supervision import restore_supervisor
from smasense.lifecycle import IllegalTransition
from smasense.live.broadcast import Broadcaster
from smasense.live.jobs import Jobs
from smasense.live.session import Session
from smasense.rig.base import Rig
from smasense.rig.factory import build_rig
from smasense.storage import Storage

log = logging.getLogger(__name__)

JSON_BODY_LIMIT = 16 * 2**20        # any request but an upload
_TYPE_TAGS = {"int", "float", "str", "bool", "none", "list", "dict"}

PLOTLY_JS = Path(plotly.__file__).parent / "package_data" / "plotly.min.js"


def create_app(settings: Settings | None = None, *, rig: Rig | None = None) -> FastAPI:
    settings = settings or Settings()

    def open_services(broadcaster: Broadcaster) -> Session:
        """Migrations, the rig's connection, the stored supervisor: blocking I/O, run off the event loop."""
        storage = Storage(settings.db_url)
        interrupted = storage.mark_interrupted(settings.rig_id)
        if interrupted:
            log.warning("runs %s were left running by a previous server: marked interrupted", interrupted)
        session = Session(rig or build_rig(settings), storage, broadcaster, rate_hz=settings.rate_hz,
                          trip=HardTrip(trip_C=settings.trip_temperature_C),
                          current_floor_A=settings.current_floor_A, rig_id=settings.rig_id,
                          watchdog_s=settings.watchdog_s, overrun_limit_s=settings.overrun_limit_s,
                          recent_s=settings.recent_s)
        restore_supervisor(session)
        return session

    def close_services(campaigns: Campaigns, jobs: Jobs, session: Session) -> None:
        """Joins and flushes (the jobs and campaign threads, the loop, the recorder, the rig): off the event loop."""
        jobs.close()
        campaigns.close()
        session.close()
        session.storage.close()
        import_worker.shutdown()

    @asynccontextmanager
    async def lifespan(app: FastAPI):
        broadcaster = Broadcaster(max_hz=settings.stream_max_hz, viewer_queue=settings.viewer_queue_messages)
        session = await asyncio.to_thread(open_services, broadcaster)
        app.state.settings, app.state.storage = settings, session.storage
        app.state.broadcaster, app.state.session = broadcaster, session
        app.state.campaigns = Campaigns(session)
        app.state.jobs = Jobs()
        app.state.foxglove = None
        if settings.foxglove_port is not None:
            from smasense.live.foxglove import FoxgloveLive

            layout = session.description.layout
            app.state.foxglove = FoxgloveLive(settings.foxglove_host, settings.foxglove_port, layout.columns(),
                                              layout.units(), session_id=session.id)
            broadcaster.sinks.append(app.state.foxglove)
            log.info("Foxglove live view on ws://%s:%d (no authentication)", settings.foxglove_host,
                     app.state.foxglove.port)
        broadcaster.start()
        # what start-up built lives as long as the server: out of the collector's reach, so a full
        # collection while a request fits a model walks only the request's objects (bench/README.md)
        gc.freeze()
        session.start()
        log.info("smasense %s: session %s, rig %s, db %s", __version__, session.id,
                 session.description.kind, settings.db_url)
        try:
            yield
        finally:
            try:
                await asyncio.to_thread(close_services, app.state.campaigns, app.state.jobs, session)
            finally:
                await broadcaster.stop()      # after the session: its last events reach the viewers
                if app.state.foxglove is not None:
                    app.state.foxglove.stop()

    app = FastAPI(title="smasense", version=__version__, lifespan=lifespan,
                  description="Self-sensing control and contact detection for SMA soft robots")
    app.include_router(health.router)
    app.include_router(rig_routes.router)
    app.include_router(rig_routes.reflex_router)
    app.include_router(runs.router)
    app.include_router(thermal_models.router)
    app.include_router(campaign_routes.router)
    app.include_router(estimators.router)
    app.include_router(datasets.router)
    app.include_router(workflow.router)
    app.include_router(twin_routes.router)
    app.include_router(job_routes.router)
    app.include_router(stream.router)
    app.include_router(ws.router)
    _errors(app)
    _frontend(app, settings.frontend_dir)
    openapi.install(app)
    app.add_middleware(ViewingToken, settings=settings)
    app.add_middleware(SameOrigin, settings=settings)
    app.add_middleware(BodyLimit, limit=JSON_BODY_LIMIT, upload_limit=int(settings.max_upload_mb * 2**20),
                       upload_paths=("/api/datasets",))
    app.add_middleware(TrustedHost, settings=settings)    # outermost: a foreign Host gets nothing else
    return app


def _errors(app: FastAPI) -> None:
    def handler(code: int):
        async def handle(_request: Request, exc: Exception) -> JSONResponse:
            return JSONResponse({"detail": str(exc)}, status_code=code)
        return handle

    for error, code in HTTP_STATUS.items():
        app.add_exception_handler(error, handler(code))

    @app.exception_handler(RequestValidationError)
    async def invalid_request(_request: Request, exc: RequestValidationError) -> JSONResponse:
        """FastAPI's 422 (``detail``: every error with its ``loc``), plus the first error's ``field``,
        dotted as the request spells it (``history.radii``), as a ParamError names its field."""
        errors = jsonable_encoder(exc.errors())
        first = errors[0] if errors else {}
        loc: list[str] = []
        for part in first.get("loc", ())[1:] if first.get("loc", ("",))[0] in ("body", "query", "path") else ():
            if isinstance(part, int):
                continue                       # a list index: the list is the field
            if not part.isidentifier() or part in _TYPE_TAGS:
                break                          # pydantic's tag of a union member ("constrained-float", ...)
            loc.append(part)
        field = ".".join(loc) or "body"
        return JSONResponse({"detail": errors, "field": field, "message": f"{field}: {first.get('msg', 'invalid')}"},
                            status_code=status.HTTP_422_UNPROCESSABLE_CONTENT)


    @app.exception_handler(ParamError)                       # the body also names the field
    async def param_error(_request: Request, exc: ParamError) -> JSONResponse:
        return JSONResponse({"detail": str(exc), "field": exc.field}, status_code=status.HTTP_422_UNPROCESSABLE_CONTENT)
    app.add_exception_handler(IllegalTransition, handler(status.HTTP_409_CONFLICT))


def _frontend(app: FastAPI, frontend: Path) -> None:
    @app.api_route("/", methods=["GET", "HEAD"], include_in_schema=False)
    def index() -> FileResponse:
        return FileResponse(frontend / "index.html", headers={"Cache-Control": "no-cache"})

    @app.api_route("/vendor/plotly.min.js", methods=["GET", "HEAD"], include_in_schema=False)
    def plotly_js() -> FileResponse:
        if not PLOTLY_JS.exists():
            raise HTTPException(500, "plotly.min.js missing from the installed plotly package")
        return FileResponse(PLOTLY_JS, media_type="application/javascript",
                            headers={"Cache-Control": "public, max-age=86400"})

    app.mount("/static", StaticFiles(directory=frontend), name="static")
