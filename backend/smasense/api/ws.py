"""``/ws/stream``: hello, then batched samples and events (docs/contracts.md).

A connection whose ``Origin`` is neither this server's own nor on ``allowed_origins`` is refused
(a page on another site cannot watch the rig through a lab member's browser). Clients that send
no Origin (scripts, not browsers) are accepted. With ``token_for_viewing`` the token is needed
here too, as ``?token=`` or a Bearer header (that scheme only). Client messages only shape this viewer's own stream,
so they need no token.
"""

from __future__ import annotations

import asyncio
import logging

from fastapi import APIRouter, WebSocket, WebSocketDisconnect, status

from smasense.api.access import bearer_matches, origin_allowed, token_matches
from smasense.columns import CONTACT_LEVELS
from smasense.live.broadcast import encode

log = logging.getLogger(__name__)
router = APIRouter()


def ws_origin_allowed(ws: WebSocket) -> bool:
    return origin_allowed(ws.headers.get("origin"), ws.headers.get("host", ""), ws.app.state.settings.allowed_origins)


def viewing_allowed(ws: WebSocket) -> bool:
    settings = ws.app.state.settings
    if settings.api_token is None or not settings.token_for_viewing:
        return True
    given = ws.query_params.get("token")
    if given is not None:
        return token_matches(given, settings.api_token)
    return bearer_matches(ws.headers.get("authorization", ""), settings.api_token)


@router.websocket("/ws/stream")
async def stream(ws: WebSocket) -> None:
    if not ws_origin_allowed(ws) or not viewing_allowed(ws):
        log.warning("websocket refused: origin %r", ws.headers.get("origin"))
        await ws.close(code=status.WS_1008_POLICY_VIOLATION)
        return
    session = ws.app.state.session
    broadcaster = ws.app.state.broadcaster
    await ws.accept()
    viewer = broadcaster.add_viewer()
    layout = session.description.layout
    await ws.send_text(encode({"type": "hello", "session_id": session.id, "columns": list(layout.columns()),
                               "units": layout.units(), "layout": layout.public(), "rate_hz": session.rate_hz,
                               "contact_levels": list(CONTACT_LEVELS),
                               "run_id": session.runs.active.id if session.runs.active else None,
                               # a viewer arriving during a fault (a stalled loop sends no samples) is told at once
                               "fault": session.interlock.fault, "output": session.interlock.state.value}))
    receiver = asyncio.create_task(_receive(ws, viewer))
    try:
        while not receiver.done():
            waiter = asyncio.create_task(viewer.wakeup.wait())
            done, _ = await asyncio.wait({waiter, receiver}, return_when=asyncio.FIRST_COMPLETED)
            if waiter not in done:
                waiter.cancel()
                break
            for frame in viewer.take():
                await ws.send_text(frame)
    except (WebSocketDisconnect, RuntimeError, OSError) as exc:
        log.debug("viewer %d left: %s", viewer.id, exc)
    finally:
        broadcaster.remove_viewer(viewer)
        receiver.cancel()


async def _receive(ws: WebSocket, viewer) -> None:
    """Client messages: ``{"type": "subscribe", "max_hz": n, "timing": bool}``; anything else is answered with an error."""  # noqa: E501
    import json

    try:
        while True:
            text = await ws.receive_text()
            try:
                msg = json.loads(text)
                if not isinstance(msg, dict) or msg.get("type") != "subscribe":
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
