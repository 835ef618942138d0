"""``/ws/stream``: hello, then batched samples and events (DESIGN.md)."""

from __future__ import annotations

import asyncio
import json
import logging

from fastapi import APIRouter, WebSocket, WebSocketDisconnect

from ..columns import COLUMNS, UNITS

log = logging.getLogger(__name__)
router = APIRouter()


@router.websocket("/ws/stream")
async def stream(ws: WebSocket) -> None:
    session = ws.app.state.session
    broadcaster = ws.app.state.broadcaster
    await ws.accept()
    viewer = broadcaster.add_viewer()
    await ws.send_text(json.dumps({"type": "hello", "session_id": session.id, "columns": list(COLUMNS),
                                   "units": UNITS, "rate_hz": session.rate_hz,
                                   "run_id": session.active_run.id if session.active_run else None}))
    receiver = asyncio.create_task(_receive(ws, viewer))
    try:
        while not receiver.done():
            waiter = asyncio.create_task(viewer.wakeup.wait())
            done, _ = await asyncio.wait({waiter, receiver}, return_when=asyncio.FIRST_COMPLETED)
            if waiter not in done:
                waiter.cancel()
                break
            for message in viewer.take():
                await ws.send_text(json.dumps(message, allow_nan=False, default=float))
    except (WebSocketDisconnect, RuntimeError, ValueError) as exc:
        log.debug("viewer %d left: %s", viewer.id, exc)
    finally:
        broadcaster.remove_viewer(viewer)
        receiver.cancel()


async def _receive(ws: WebSocket, viewer) -> None:
    """Client messages: ``{"type": "subscribe", "max_hz": n, "timing": bool}``; anything else is answered with an error."""
    try:
        while True:
            text = await ws.receive_text()
            try:
                msg = json.loads(text)
                if msg.get("type") != "subscribe":
                    raise ValueError("unknown message type")
                max_hz = msg.get("max_hz")
                if max_hz is not None and not (isinstance(max_hz, (int, float)) and max_hz > 0):
                    raise ValueError("max_hz must be a positive number or null")
                viewer.max_hz = float(max_hz) if max_hz else None
                viewer.timing = bool(msg.get("timing", False))
            except (ValueError, AttributeError) as exc:
                viewer.offer({"type": "event", "event": "error", "reason": f"bad client message: {exc}"})
    except WebSocketDisconnect:
        return
