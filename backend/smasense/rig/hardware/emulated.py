"""SimControls for a hardware rig whose instruments are ``smasense emulate``'s: the scenario, pushes
and simulator faults go to the emulator's control API (a rig description with ``[emulator] url``)."""

from __future__ import annotations

import json
import urllib.error
import urllib.request
from types import EllipsisType

from smasense.errors import ParamError
from smasense.rig.base import DeviceNotConnectedError


class EmulatorControls:
    """The controls of the emulator at ``url``, for a rig of any layout: the scenario and pushes name a
    limb, simulator faults an actuator or limb (None: the only one)."""

    def __init__(self, url: str, timeout_s: float = 2.0) -> None:
        self.url, self.timeout_s = url.rstrip("/"), timeout_s

    def _call(self, method: str, path: str, body: dict | None = None) -> dict:
        data = None if body is None else json.dumps(body).encode()
        req = urllib.request.Request(self.url + path, data=data, method=method,
                                     headers={"Content-Type": "application/json"})
        try:
            with urllib.request.urlopen(req, timeout=self.timeout_s) as resp:
                return json.loads(resp.read())
        except urllib.error.HTTPError as exc:
            body = json.loads(exc.read() or b"{}")
            if body.get("field"):                  # the emulator named the field: so does the error
                raise ParamError(body["field"], body.get("message") or body.get("detail", "")) from None
            raise ValueError(body.get("detail", str(exc))) from None
        except (urllib.error.URLError, OSError) as exc:
            raise DeviceNotConnectedError(f"emulator at {self.url} not reachable: {exc}") from None

    def scenario(self) -> dict:
        state = self._call("GET", "/state")
        return {**state["scenario"], "speed": state["speed"], "emulator": self.url,
                "instrument_faults": state["faults"]}

    def set_scenario(self, *, plate_mm: float | None | EllipsisType = ..., T_amb_C: float | None = None,
                     noise: bool | None = None, limb: str | None = None, side: int = 1,
                     plate_at_mm: float | None | EllipsisType = ...) -> dict:
        body: dict = {"T_amb_C": T_amb_C, "noise": noise}
        if limb is not None:
            body |= {"limb": limb, "side": side}
        if not isinstance(plate_at_mm, EllipsisType):
            body["plate_at_mm"] = plate_at_mm
        if not isinstance(plate_mm, EllipsisType):
            body["plate_mm"] = plate_mm
        return self._call("PUT", "/scenario", body)

    def push(self, force_N: float, duration_s: float, limb: str | None = None, at_mm: float | None = None) -> None:
        self._call("POST", "/push", {"force_N": force_N, "duration_s": duration_s, **({"limb": limb} if limb else {}),
                                     **({"at_mm": at_mm} if at_mm is not None else {})})

    def press(self, depth_mm: float, duration_s: float, stiffness_N_per_mm: float = 0.8, limb: str | None = None,
              side: int = 1, at_mm: float | None = None) -> None:
        self._call("POST", "/push", {"depth_mm": depth_mm, "duration_s": duration_s,
                                     "stiffness_N_per_mm": stiffness_N_per_mm,
                                     **({"limb": limb, "side": side} if limb else {}),
                                     **({"at_mm": at_mm} if at_mm is not None else {})})

    def set_faults(self, actuator: str | None = None, limb: str | None = None, **changes) -> dict:
        named = {k: v for k, v in (("actuator", actuator), ("limb", limb)) if v is not None}
        return self._call("PUT", "/faults", {"sim": changes | named})["sim"]
