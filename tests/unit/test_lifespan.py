"""The app's start-up and shutdown do their blocking work (migrations, connecting the rig, joins and
flushes) off the event loop: the server keeps answering while a rig is slow to connect or to close."""

from __future__ import annotations

import asyncio
import threading

from smasense.api import app as app_module
from smasense.api.app import create_app
from smasense.config import Settings
from smasense.rig.base import SimClock
from smasense.rig.sim import SimulatedRig

HOLD_S = 10.0          # how long the slow rig holds, unless released: far beyond any check below


class SlowRig(SimulatedRig):
    """Connecting and closing each wait for the test (at most HOLD_S)."""

    def __init__(self) -> None:
        super().__init__(seed=1, clock=SimClock(1.0))
        self.closing, self.release_close, self.closed = threading.Event(), threading.Event(), threading.Event()

    def close(self) -> None:
        self.closing.set()
        self.release_close.wait(HOLD_S)
        super().close()
        self.closed.set()


async def test_shutdown_leaves_the_event_loop_free_while_the_rig_closes(tmp_path):
    rig = SlowRig()
    app = create_app(Settings(db_url=f"sqlite:///{tmp_path / 'a.db'}"), rig=rig)
    lifespan = app.router.lifespan_context(app)
    await lifespan.__aenter__()
    shutdown = asyncio.create_task(lifespan.__aexit__(None, None, None))
    try:
        # this coroutine resumes while the rig is inside close(): had the shutdown blocked the loop, it
        # would resume only after the close returned (HOLD_S later), with the shutdown done
        assert await asyncio.to_thread(rig.closing.wait, HOLD_S)
        assert not rig.closed.is_set(), (
            "the rig had closed before this coroutine could run: the shutdown blocked the loop"
        )
    finally:
        rig.release_close.set()
        await asyncio.wait_for(shutdown, 30)


async def test_startup_leaves_the_event_loop_free_while_the_rig_connects(tmp_path, monkeypatch):
    connecting, release, built = threading.Event(), threading.Event(), threading.Event()

    def slow_build_rig(settings):
        connecting.set()
        release.wait(HOLD_S)
        built.set()
        return SimulatedRig(seed=1, clock=SimClock(1.0))

    monkeypatch.setattr(app_module, "build_rig", slow_build_rig)
    app = create_app(Settings(db_url=f"sqlite:///{tmp_path / 'b.db'}"))
    lifespan = app.router.lifespan_context(app)
    startup = asyncio.create_task(lifespan.__aenter__())
    try:
        assert await asyncio.to_thread(connecting.wait, HOLD_S)
        assert not built.is_set(), "the rig was built before this coroutine could run: the start-up blocked the loop"
    finally:
        release.set()
        await asyncio.wait_for(startup, 30)
        await lifespan.__aexit__(None, None, None)
