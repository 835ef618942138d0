"""Rig description files (TOML): which instruments, on which ports, within which limits.

```toml
name = "bench A"
R_nominal_ohm = 1.8

[psu]                       # any SCPI supply reachable by PyVISA
resource = "TCPIP0::192.168.1.20::INSTR"
backend = "@py"             # or "psu.yaml@sim" (pyvisa-sim)
profile = "rigol_dp800"     # or "generic", "keysight_e36xx"
channel = 1
V_max = 3.0
current_limit_A = 2.0

[thermocouple]              # a microcontroller answering "T?" with degC
port = "/dev/ttyACM0"
baudrate = 115200

[camera]                    # AprilTag 36h11 chain along the limb
source = 0                  # camera index, video file or stream URL
tags = [0, 1, 2, 3, 4]
theta_sign = 1
zero_deg = 0.0

[force_plate]               # optional: answers "F?" with newtons
port = "/dev/ttyACM1"
```
"""

from __future__ import annotations

import tomllib
from pathlib import Path

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from smasense.rig.hardware.camera import AprilTagCamera, ImageSource, OpenCVSource
from smasense.rig.hardware.psu import PROFILES, ScpiPowerSupply
from smasense.rig.hardware.rig import HardwareRig
from smasense.rig.hardware.sensors import force_plate, thermocouple
from smasense.rig.hardware.transports import SerialTransport, VisaTransport


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


class PsuSpec(_Strict):
    resource: str
    backend: str = "@py"
    profile: str = Field("generic", pattern="^(" + "|".join(PROFILES) + ")$")
    channel: int = Field(1, ge=1, le=8)
    V_max: float = Field(..., gt=0, le=60)
    current_limit_A: float = Field(2.0, gt=0, le=20)
    timeout_ms: int = Field(500, ge=10, le=10_000)


class SerialSpec(_Strict):
    port: str
    baudrate: int = 115200
    query: str | None = None
    timeout_s: float = Field(0.5, gt=0, le=10)


class CameraSpec(_Strict):
    source: int | str = 0
    images: list[str] | None = Field(None, description="image files instead of a camera (offline checks)")
    tags: list[int] = Field(..., min_length=3)
    theta_sign: int = Field(1, ge=-1, le=1)
    zero_deg: float = 0.0
    max_age_s: float = Field(0.2, gt=0, le=5)


class EmulatorSpec(_Strict):
    url: str = Field(..., pattern=r"^http://127\.0\.0\.1:\d+$", description="smasense emulate's control API")


class RigSpec(_Strict):
    name: str = "hardware rig"
    R_nominal_ohm: float = Field(1.8, gt=0)
    psu: PsuSpec
    thermocouple: SerialSpec
    camera: CameraSpec | None = None
    force_plate: SerialSpec | None = None
    emulator: EmulatorSpec | None = None


class RigDescriptionError(ValueError):
    pass


def load_spec(path: str | Path) -> RigSpec:
    path = Path(path)
    try:
        return RigSpec(**tomllib.loads(path.read_text()))
    except (tomllib.TOMLDecodeError, OSError) as exc:
        raise RigDescriptionError(f"{path}: {exc}") from None
    except ValidationError as exc:
        err = exc.errors()[0]
        raise RigDescriptionError(f"{path}: {'.'.join(map(str, err['loc']))}: {err['msg']}") from None


def build_hardware_rig(spec: RigSpec, *, base_dir: Path | None = None) -> HardwareRig:
    base = base_dir or Path.cwd()
    backend = spec.psu.backend
    if backend.endswith("@sim") and not Path(backend[:-4]).is_absolute():
        backend = str(base / backend[:-4]) + "@sim"
    psu = ScpiPowerSupply(VisaTransport(spec.psu.resource, backend=backend, timeout_ms=spec.psu.timeout_ms),
                          profile=spec.psu.profile, channel=spec.psu.channel, V_range=(0.0, spec.psu.V_max),
                          I_range=(0.0, spec.psu.current_limit_A))
    tc = thermocouple(SerialTransport(spec.thermocouple.port, baudrate=spec.thermocouple.baudrate,
                                      timeout_s=spec.thermocouple.timeout_s), spec.thermocouple.query or "T?")
    camera = None
    if spec.camera:
        source = (ImageSource([str(base / p) for p in spec.camera.images]) if spec.camera.images
                  else OpenCVSource(spec.camera.source))
        camera = AprilTagCamera(source, spec.camera.tags, theta_sign=spec.camera.theta_sign, zero_deg=spec.camera.zero_deg)
    plate = None
    if spec.force_plate:
        plate = force_plate(SerialTransport(spec.force_plate.port, baudrate=spec.force_plate.baudrate,
                                            timeout_s=spec.force_plate.timeout_s), spec.force_plate.query or "F?")
    rig = HardwareRig(psu, tc, camera, plate, name=spec.name, R_nominal_ohm=spec.R_nominal_ohm,
                      current_limit_A=spec.psu.current_limit_A,
                      camera_max_age_s=spec.camera.max_age_s if spec.camera else 0.2)
    if spec.emulator is not None:             # instruments that are smasense emulate's: it offers SimControls
        from smasense.rig.hardware.emulated import EmulatorControls

        rig.sim = EmulatorControls(spec.emulator.url)
    return rig
