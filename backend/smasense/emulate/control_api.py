"""The emulator's own JSON API on loopback: the scenario (plate, ambient, pushes) and faults, switchable
while it runs. What the server's ``rig.sim`` (:class:`~smasense.rig.hardware.emulated.EmulatorControls`)
and the tests talk to.

- ``GET /state``: scenario, faults, instrument counters
- ``PUT /scenario`` ``{"plate_mm": 30, "T_amb_C": 24, "noise": true, "limb"?, "side"?}``
- ``POST /push`` ``{"force_N": 0.2, "duration_s": 1.5, "limb"?}`` or ``{"depth_mm": 2, "duration_s": 3}``
- ``PUT /faults`` ``{"psu": {"drop"|"refuse"|"mute": bool},
  "thermocouple": {"fwd": {"garbled"|"partial"|"silent"|"open": bool}}, "force_plate": {limb: {...}},
  "bend_sensor": {limb: {...}}, "camera": {limb: {"freeze"|"drop"|"lose_tag": bool}},
  "sim": {simulator sensor faults}}``; where the rig has one instrument of a kind, its faults may be given
  without its name (``"thermocouple": {"silent": true}``)
"""

from __future__ import annotations

import json
import logging
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from typing import Protocol

from smasense.emulate.loopback import LoopbackServer
from smasense.errors import ParamError

log = logging.getLogger(__name__)


class Controllable(Protocol):
    """What the control API drives (the :class:`~smasense.emulate.emulator.Emulator`); each call may raise
    ValueError or TypeError for a bad body, which becomes a 422."""

    def state(self) -> dict: ...
    def set_scenario(self, **changes) -> dict: ...
    def push(self, **kw) -> dict: ...
    def set_faults(self, body: dict) -> dict: ...


class ControlServer:
    def __init__(self, emulator: Controllable, port: int = 0) -> None:
        em = emulator

        class Handler(BaseHTTPRequestHandler):
            def log_message(self, *args) -> None:
                pass

            def _reply(self, code: int, body: dict) -> None:
                data = json.dumps(body).encode()
                self.send_response(code)
                self.send_header("Content-Type", "application/json")
                self.send_header("Content-Length", str(len(data)))
                self.end_headers()
                self.wfile.write(data)

            def _body(self) -> dict:
                n = int(self.headers.get("Content-Length") or 0)
                if n > 65536:
                    raise ValueError("body too large")
                data = json.loads(self.rfile.read(n) or b"{}")
                if not isinstance(data, dict):
                    raise ValueError("a JSON object is expected")
                return data

            def do_GET(self) -> None:
                if self.path == "/state":
                    return self._reply(200, em.state())
                self._reply(404, {"detail": f"no {self.path}"})

            def do_PUT(self) -> None:
                self._change()

            def do_POST(self) -> None:
                self._change()

            def _change(self) -> None:
                try:
                    body = self._body()
                    if self.command == "PUT" and self.path == "/scenario":
                        return self._reply(200, em.set_scenario(**body))
                    if self.command == "POST" and self.path == "/push":
                        return self._reply(200, em.push(**body))
                    if self.command == "PUT" and self.path == "/faults":
                        return self._reply(200, em.set_faults(body))
                    self._reply(404, {"detail": f"no {self.command} {self.path}"})
                except ParamError as exc:          # the field it names travels with it
                    self._reply(422, {"detail": str(exc), "field": exc.field, "message": exc.message})
                except (ValueError, TypeError) as exc:
                    self._reply(422, {"detail": str(exc)})

        self._loop = LoopbackServer(ThreadingHTTPServer, Handler, "emulate-control", port)
        self.port = self._loop.port

    @property
    def url(self) -> str:
        return f"http://127.0.0.1:{self.port}"

    def start(self) -> "ControlServer":
        self._loop.start()
        return self

    def close(self) -> None:
        self._loop.close()
