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
                            # (with [[limbs]]: one camera over two limbs, tags = [101, ..., 109],
                            #  base = 105, limbs = ["limb0", "limb1"]; or a camera per [[limbs]] entry)

[force_plate]               # optional: answers "F?" with newtons
port = "/dev/ttyACM1"
```
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass
from pathlib import Path

from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from smasense.geometry import ChainError, TagChain
from smasense.layout import ONE_COIL, Actuator, Layout, LayoutError, Limb
from smasense.rig.hardware.bend import BendStream, serial_source
from smasense.rig.hardware.camera import AprilTagCamera, CameraView, ImageSource, OpenCVSource, devices
from smasense.rig.hardware.psu import PROFILES, ScpiPowerSupply
from smasense.rig.hardware.rig import HardwareRig
from smasense.rig.hardware.sensors import LineSensor, force_plate, thermocouple
from smasense.rig.hardware.transports import SerialTransport, VisaTransport
from smasense.safety import DEFAULT_CURRENT_FLOOR_A, MAX_NOMINAL_OHM, nominal_problem


class _Strict(BaseModel):
    # no NaN or infinity anywhere in a rig file: zero_deg = nan would make every angle NaN
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)


MAX_FILE_BYTES = 1 << 20          # a rig file is a page of TOML; /dev/zero is not one
APRILTAG_36H11_IDS = 587          # the family's ids are 0..586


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
    source: int | str = Field(0, description="a camera index (0, 1, ...), a video file or a stream URL")
    images: list[str] | None = Field(None, description="image files instead of a camera (offline checks)")
    tags: list[int] = Field(..., min_length=3, max_length=64)
    theta_sign: int = Field(1, description="1 or -1")
    zero_deg: float = Field(0.0, ge=-360, le=360)
    max_age_s: float = Field(0.2, gt=0, le=5)
    base: int | None = Field(None, description="the tag two limbs share, on a chain over both")
    limbs: list[str] | None = Field(None, min_length=1, max_length=2,
                                    description="the limbs the chain spans, in its order (a top-level [camera] "
                                    "beside [[limbs]])")

    def chain(self, limbs: list[str] | None = None) -> TagChain:
        """The chain this camera reads, over ``limbs`` (default: its own ``limbs``, or one unnamed limb)."""
        names = limbs or self.limbs or [""]
        try:
            return TagChain(tuple(self.tags), tuple(names), base=self.base)
        except ChainError as exc:
            raise ValueError(str(exc)) from None

    @model_validator(mode="after")
    def _sense(self) -> "CameraSpec":
        if isinstance(self.source, int) and self.source < 0:
            raise ValueError(f"camera source {self.source}: a camera index is 0 or more")
        if isinstance(self.source, str) and not self.source.strip():
            raise ValueError("camera source: an empty name")
        if self.theta_sign not in (1, -1):
            raise ValueError(f"theta_sign {self.theta_sign}: 1 or -1 (0 would hold theta at 0)")
        if len(set(self.tags)) != len(self.tags):
            raise ValueError(f"tags {self.tags}: each tag once, in order along the limb")
        if any(not 0 <= t < APRILTAG_36H11_IDS for t in self.tags):
            raise ValueError(f"tags {self.tags}: AprilTag 36h11 ids are 0..{APRILTAG_36H11_IDS - 1}")
        if self.limbs is not None:        # else the chain's limbs are the file's (RigParts.cameras)
            self.chain()
        return self


class BendSpec(_Strict):
    """A bend sensor's bridge streaming one line per reading (rig/hardware/bend.py)."""

    port: str
    baudrate: int = 115200
    max_age_s: float = Field(0.1, gt=0, le=5, description="a reading older than this is no reading")


class EmulatorSpec(_Strict):
    url: str = Field(..., pattern=r"^http://127\.0\.0\.1:\d+$", description="smasense emulate's control API")


class BoardSpec(_Strict):
    """A board running smasense's firmware (docs/firmware.md) that drives the coils: [board] with
    [[actuators]] on its channels and [[limbs]]."""

    port: str
    baudrate: int = 115200
    supply_V: float = Field(..., gt=0, le=60, description="the gates' supply voltage, V")
    cap: float = Field(1.0, gt=0, le=1, description="the duty cap set at ARM (it cannot rise while armed)")
    T_trip_C: float = Field(150.0, ge=40, le=200, description="each channel's on-board temperature trip, degC")
    silence_ms: int = Field(250, ge=10, le=500, description="host silence before every channel is floored, ms")
    stream_hz: int = Field(100, ge=50, le=200, description="the board's sample rate")
    plate_limb: str | None = Field(None, description="the limb whose force plate is the board's load cell")
    counts_per_N: int | None = Field(None, ge=1, description="the load cell's scale; given: tared at connect")
    channels: int | None = Field(None, ge=1, le=8, description="the channel count the handshake must answer")
    version: str | None = Field(None, description="the firmware version the handshake must answer")


class SupplySpec(_Strict):
    """One SCPI instrument that several actuators may share, a channel each."""

    resource: str
    backend: str = "@py"
    profile: str = Field("rigol_dp800", pattern="^(" + "|".join(PROFILES) + ")$")
    V_max: float = Field(..., gt=0, le=60)
    current_limit_A: float = Field(2.0, gt=0, le=20)
    timeout_ms: int = Field(500, ge=10, le=10_000)


class ActuatorSpec(_Strict):
    name: str = Field(..., pattern=r"^[A-Za-z][A-Za-z0-9_]{0,31}$")
    limb: str
    side: int = Field(1, description="+1 bends the limb toward positive theta, -1 the other way")
    supply: str | None = Field(None, description="a [supplies.<name>] entry (not on a [board] rig)")
    channel: int = Field(1, ge=0, le=8, description="its supply's channel (1..), or its board's channel (0..)")
    thermocouple: SerialSpec | None = Field(None, description="its thermocouple (on a [board] rig: the board's)")


class LimbSpec(_Strict):
    name: str = Field(..., pattern=r"^[A-Za-z][A-Za-z0-9_]{0,31}$")
    camera: CameraSpec | None = None
    force_plate: SerialSpec | None = None
    bend_sensor: BendSpec | None = None


class RigSpec(_Strict):
    """A one-coil rig ([psu], [thermocouple], [camera], [force_plate]) or one with several actuators
    ([supplies.<name>], [[actuators]], [[limbs]])."""

    name: str = "hardware rig"
    R_nominal_ohm: float = Field(1.8, gt=0, le=MAX_NOMINAL_OHM, description="the coil's resistance at room "
                                 "temperature, ohm; the current floor's voltage before the first trusted reading")
    A_s_C: float = Field(88.0, ge=0, le=200, description="the alloy's austenite start, stress-free, degC, from "
                         "its datasheet (Dynalloy HT Flexinol 88-90, LT 68): a thermocouple reading far below it "
                         "while the resistance shows the wire transformed is a fault (docs/reliability.md)")
    thermocouple_lag_s: float = Field(0.0, ge=0, le=60, description="the thermocouple junction's time constant "
                                      "behind the wire, s (its datasheet or a step response): the supervisor's "
                                      "default lead_s; 0, unknown: the paper's law as written")
    psu: PsuSpec | None = None
    thermocouple: SerialSpec | None = None
    camera: CameraSpec | None = None
    force_plate: SerialSpec | None = None
    bend_sensor: BendSpec | None = None
    supplies: dict[str, SupplySpec] | None = None
    actuators: list[ActuatorSpec] | None = None
    limbs: list[LimbSpec] | None = None
    board: BoardSpec | None = None
    emulator: EmulatorSpec | None = None

    @model_validator(mode="after")
    def _one_form(self) -> "RigSpec":
        if self.board is not None:
            return self._board_form()
        several = self.actuators is not None or self.limbs is not None or self.supplies is not None
        if several and (self.psu or self.thermocouple or self.force_plate or self.bend_sensor):
            raise ValueError("a rig with [[actuators]] names its instruments per actuator and limb, "
                             "not in [psu], [thermocouple], [force_plate] or [bend_sensor] (a top-level "
                             "[camera] is one camera over the limbs it names)")
        if not several and self.camera is not None and self.camera.limbs is not None:
            raise ValueError("camera.limbs: a [psu] rig has one limb; limbs name a chain's on a rig with [[limbs]]")
        self._one_limb_chain()
        if several and not (self.actuators and self.limbs and self.supplies):
            raise ValueError("a rig with several actuators needs [supplies.<name>], [[actuators]] and [[limbs]]")
        if not several and (self.psu is None or self.thermocouple is None):
            raise ValueError("a rig needs [psu] and [thermocouple] (or, with several actuators, [supplies], "
                             "[[actuators]] and [[limbs]])")
        parts = self.parts()
        for a in parts.actuators:
            if a.supply not in parts.supplies:
                raise ValueError(f"actuator {a.name}: no [supplies.{a.supply}]")
            if a.thermocouple is None:
                raise ValueError(f"actuator {a.name}: no thermocouple")
            if a.channel < 1:
                raise ValueError(f"actuator {a.name}: supply channels count from 1")
        used = [(a.supply or "", a.channel) for a in parts.actuators]
        if len(set(used)) != len(used):
            raise ValueError("two actuators on one supply channel")
        shared = {s for s, _ in used if sum(1 for x, _ in used if x == s) > 1}
        if any(parts.supplies[s].profile == "generic" for s in shared):
            raise ValueError("actuators sharing a supply need a profile whose commands name the channel "
                             "(rigol_dp800, keysight_e36xx); the generic one has none")
        self._instruments_once(parts)
        problem = self.nominal_problem()
        if problem:
            raise ValueError(problem)
        return self

    def _board_form(self) -> "RigSpec":
        b = self.board
        assert b is not None
        if self.psu or self.thermocouple or self.supplies or self.force_plate or self.bend_sensor:
            raise ValueError("a [board] rig names its coils in [[actuators]] (a board channel each) and its "
                             "sensors in [[limbs]] (or one [camera] over them): not [psu], [thermocouple], "
                             "[supplies], [force_plate]")
        if not (self.actuators and self.limbs):
            raise ValueError("a [board] rig needs [[actuators]] and [[limbs]]")
        for a in self.actuators:
            if a.supply is not None or a.thermocouple is not None:
                raise ValueError(f"actuator {a.name}: on a [board] rig its supply and thermocouple are the board's")
            if a.channel > 3:
                raise ValueError(f"actuator {a.name}: board channels are 0..3")
        channels = [a.channel for a in self.actuators]
        if len(set(channels)) != len(channels):
            raise ValueError("two actuators on one board channel")
        limbs = {limb.name for limb in self.limbs}
        if b.plate_limb is not None and b.plate_limb not in limbs:
            raise ValueError(f"board.plate_limb {b.plate_limb!r} is not one of the limbs {sorted(limbs)}")
        if any(limb.force_plate for limb in self.limbs if limb.name == b.plate_limb):
            raise ValueError(f"limb {b.plate_limb}: its plate is the board's load cell, not a [force_plate]")
        self._instruments_once(self.parts())
        problem = nominal_problem(self.R_nominal_ohm, b.supply_V * b.cap ** 0.5, DEFAULT_CURRENT_FLOOR_A)
        if problem:
            raise ValueError(problem)
        return self

    def parts(self) -> "RigParts":
        """The rig as supplies, actuators and limbs, whichever form the file used: the ``[psu]`` form is
        one actuator (``coil``) on one limb (``limb``), the one-coil layout's names."""
        if self.board is not None and self.actuators is not None and self.limbs is not None:
            return RigParts({}, self.actuators, self.limbs, one_coil=False, camera=self.camera)
        if self.supplies is not None and self.actuators is not None and self.limbs is not None:
            return RigParts(self.supplies, self.actuators, self.limbs, one_coil=False, camera=self.camera)
        if self.psu is None or self.thermocouple is None:
            raise ValueError("a rig needs [psu] and [thermocouple], or [supplies], [[actuators]] and [[limbs]]")
        p = self.psu
        supply = SupplySpec(resource=p.resource, backend=p.backend, profile=p.profile, V_max=p.V_max,
                            current_limit_A=p.current_limit_A, timeout_ms=p.timeout_ms)
        (coil,), (limb,) = ONE_COIL.actuators, ONE_COIL.limbs
        return RigParts({"psu": supply},
                        [ActuatorSpec(name=coil.name, limb=limb.name, supply="psu", channel=p.channel,
                                      thermocouple=self.thermocouple)],
                        [LimbSpec(name=limb.name, camera=self.camera, force_plate=self.force_plate,
                                  bend_sensor=self.bend_sensor)], one_coil=True)

    def nominal_problem(self, current_floor_A: float = DEFAULT_CURRENT_FLOOR_A) -> str | None:
        """Why the file's nominal resistance cannot be its wire's at this current floor, for any of its
        supplies (None: it can be); :func:`smasense.safety.nominal_problem`."""
        V_maxes = [s.V_max for s in self.parts().supplies.values()]
        if self.board is not None:
            V_maxes = [self.board.supply_V * self.board.cap ** 0.5]
        return next((p for V_max in V_maxes if (p := nominal_problem(self.R_nominal_ohm, V_max, current_floor_A))),
                    None)

    def _one_limb_chain(self) -> None:
        if self.camera is not None and self.board is None and self.actuators is None:
            try:                          # the [psu] form: one limb, its base (if named) at an end
                self.camera.chain()
            except ValueError as exc:
                raise ValueError(f"camera: {exc}") from None

    def _instruments_once(self, parts: "RigParts") -> None:
        """Each instrument behind one entry: a serial port read by two sensors would leave one of them
        never measured, and one supply behind two [supplies] entries would be commanded twice."""
        resources = [s.resource for s in parts.supplies.values()]
        if len(set(resources)) != len(resources):
            dup = next(r for r in resources if resources.count(r) > 1)
            raise ValueError(f"two [supplies] entries name one instrument {dup!r}: give it one entry and "
                             "its channels to the actuators")
        named = {limb.name for limb in parts.limbs}
        empty = [limb.name for limb in parts.limbs if not any(a.limb == limb.name for a in parts.actuators)]
        if empty and all(a.limb in named for a in parts.actuators):    # else the layout says which limb is missing
            raise ValueError(f"limb {empty[0]!r} has no actuators")
        # the [psu] form names its sensors bare (thermocouple, force_plate, camera), as its file does
        own = (lambda kind, who: kind) if parts.one_coil else (lambda kind, who: f"{who}: {kind}")
        ports = [(own("thermocouple", f"actuator {a.name}"), a.thermocouple.port) for a in parts.actuators
                 if a.thermocouple is not None]
        for limb in parts.limbs:
            ports += [(own("force_plate", f"limb {limb.name}"), limb.force_plate.port)] if limb.force_plate else []
            ports += [(own("bend_sensor", f"limb {limb.name}"), limb.bend_sensor.port)] if limb.bend_sensor else []
        cameras = [("camera" if parts.one_coil else f"limb {limb.name}", limb.camera)
                   for limb in parts.limbs if limb.camera]
        if parts.camera is not None and not parts.one_coil:
            chained = parts.chain_limbs()
            if len(chained) > 2:
                raise ValueError(f"[camera] over {chained}: a chain spans one limb or two; name them in camera.limbs")
            unknown = [n for n in chained if n not in named]
            if unknown:
                raise ValueError(f"camera.limbs: {unknown[0]!r} is not one of the limbs {sorted(named)}")
            both = [limb.name for limb in parts.limbs if limb.camera and limb.name in chained]
            if both:
                raise ValueError(f"limb {both[0]}: on the [camera] chain and with a camera of its own; give it one")
            try:
                parts.camera.chain(chained)
            except ValueError as exc:
                raise ValueError(f"camera: {exc}") from None
            cameras.append(("[camera]", parts.camera))
        seen: dict[str, str] = {}
        for who, port in ports:
            if port in seen:
                raise ValueError(f"{who} and {seen[port]} read one port {port!r}: each sensor needs its own")
            seen[port] = who
        sources: dict[str, str] = {}
        for who, cam in cameras:
            key = str(cam.source) if not cam.images else ""
            if key and key in sources:
                raise ValueError(f"{who} and {sources[key]} open one camera {cam.source!r}")
            sources[key] = who

    def layout(self) -> Layout:
        """The rig's actuators and limbs (LayoutError on a bad one, e.g. an actuator on no limb)."""
        parts = self.parts()
        acts = tuple(Actuator(a.name, a.limb, a.side) for a in parts.actuators)
        return Layout(acts, tuple(Limb(limb.name, tuple(a.name for a in acts if a.limb == limb.name))
                                  for limb in parts.limbs))


@dataclass(frozen=True)
class RigParts:
    """A rig file read as one form: its supplies by name, its actuators and its limbs."""

    supplies: dict[str, SupplySpec]
    actuators: list[ActuatorSpec]
    limbs: list[LimbSpec]
    one_coil: bool                    # written in the [psu] form (one coil, every name bare)
    camera: CameraSpec | None = None  # beside [[limbs]]: one camera over the limbs it names

    def chain_limbs(self) -> list[str]:
        """The limbs the one camera's chain spans (its ``limbs``, or every limb of the file)."""
        if self.camera is None:
            return []
        return list(self.camera.limbs or [limb.name for limb in self.limbs])

    def cameras(self) -> dict[str, tuple[CameraSpec, TagChain]]:
        """Per limb with a camera: its camera's spec and the chain it reads (one chain may serve two limbs)."""
        out = {limb.name: (limb.camera, limb.camera.chain()) for limb in self.limbs if limb.camera}
        if self.camera is not None:
            chain = self.camera.chain(self.chain_limbs())
            out |= dict.fromkeys(chain.limbs, (self.camera, chain))
        return out


class RigDescriptionError(ValueError):
    pass


def _read_bounded(path: Path) -> str:
    """The file's text, refused past ``MAX_FILE_BYTES`` (read no further: ``/dev/zero`` never ends)."""
    if not path.is_file():
        raise RigDescriptionError(f"{path}: not a regular file")
    with path.open("rb") as f:
        data = f.read(MAX_FILE_BYTES + 1)
    if len(data) > MAX_FILE_BYTES:
        raise RigDescriptionError(f"{path}: over {MAX_FILE_BYTES // 1024} KiB; a rig file is a page of TOML")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise RigDescriptionError(f"{path}: not UTF-8 text (byte {exc.start})") from None


def load_spec(path: str | Path) -> RigSpec:
    path = Path(path)
    try:
        spec = RigSpec(**tomllib.loads(_read_bounded(path)))
        spec.layout()
        return spec
    except RecursionError:
        raise RigDescriptionError(f"{path}: nested too deeply to be a rig file") from None
    except (tomllib.TOMLDecodeError, OSError, LayoutError) as exc:
        raise RigDescriptionError(f"{path}: {exc}") from None
    except ValidationError as exc:
        err = exc.errors()[0]
        where = ".".join(map(str, err["loc"]))
        msg = err["msg"].removeprefix("Value error, ")
        raise RigDescriptionError(f"{path}: {where + ': ' if where else ''}{msg}") from None


def _visa_backend(backend: str, base: Path) -> str:
    if backend.endswith("@sim") and not Path(backend[:-4]).is_absolute():
        return str(base / backend[:-4]) + "@sim"
    return backend


def _cameras(parts: RigParts, base: Path) -> dict[str, tuple[AprilTagCamera | CameraView, float]]:
    """Per limb with a camera: what the rig reads its angle from, and the oldest frame it takes (s). One camera
    over two limbs is opened once, each limb reading its own view of it."""
    built: dict[int, AprilTagCamera] = {}
    out: dict[str, tuple[AprilTagCamera | CameraView, float]] = {}
    for limb, (spec, chain) in parts.cameras().items():
        if id(spec) not in built:
            source = ImageSource([str(base / p) for p in spec.images]) if spec.images else OpenCVSource(spec.source)
            built[id(spec)] = AprilTagCamera(source, chain, theta_sign=spec.theta_sign, zero_deg=spec.zero_deg)
        cam = built[id(spec)]
        out[limb] = (cam if len(chain.limbs) == 1 else cam.for_limb(limb), spec.max_age_s)
    return out


def _instruments(parts: RigParts, base: Path) -> tuple[dict[str, ScpiPowerSupply], dict[str, LineSensor]]:
    """Per actuator its supply channel (the channels of one supply share its transport) and its thermocouple."""
    transports = {name: VisaTransport(s.resource, backend=_visa_backend(s.backend, base), timeout_ms=s.timeout_ms)
                  for name, s in parts.supplies.items()}
    supplies, tcs = {}, {}
    for a in parts.actuators:
        assert a.supply is not None and a.thermocouple is not None       # the supplies' form (_one_form)
        s = parts.supplies[a.supply]
        supplies[a.name] = ScpiPowerSupply(transports[a.supply], profile=s.profile, channel=a.channel,
                                           V_range=(0.0, s.V_max), I_range=(0.0, s.current_limit_A))
        tcs[a.name] = thermocouple(SerialTransport(a.thermocouple.port, baudrate=a.thermocouple.baudrate,
                                                   timeout_s=a.thermocouple.timeout_s), a.thermocouple.query or "T?")
    return supplies, tcs


def _plate(spec: SerialSpec) -> LineSensor:
    return force_plate(SerialTransport(spec.port, baudrate=spec.baudrate, timeout_s=spec.timeout_s), spec.query or "F?")


def _bend(spec: BendSpec, name: str = "") -> BendStream:
    return BendStream(lambda: serial_source(spec.port, spec.baudrate), name=f"bend sensor {name}".strip(),
                      max_age_s=spec.max_age_s)


def build_board_rig(spec: RigSpec, *, base_dir: Path | None = None):
    """A [board] rig: its coils on the board's channels over its serial port, per limb a camera and a bend
    sensor when given (the board's load cell is ``plate_limb``'s force plate)."""
    from smasense.rig.base import WallClock
    from smasense.rig.hardware.board import BoardRig, SerialLink

    base = base_dir or Path.cwd()
    b = spec.board
    assert b is not None and spec.actuators is not None and spec.limbs is not None
    layout = spec.layout()
    cameras = _cameras(spec.parts(), base)
    bends = {limb.name: _bend(limb.bend_sensor, "" if len(spec.limbs) == 1 else limb.name)
             for limb in spec.limbs if limb.bend_sensor}
    cols = {limb.name: (layout.column("theta", limb.name), layout.column("bend", limb.name)) for limb in spec.limbs}

    def limb_values() -> dict:
        out: dict[str, float | None] = {}
        for limb, (c_theta, c_bend) in cols.items():
            cam = cameras.get(limb)
            out[c_theta] = cam[0].read_latest(cam[1]) if cam else None
            out[c_bend] = bends[limb].read_latest() if limb in bends else None
        return out

    expect = {k: v for k, v in (("channels", b.channels), ("version", b.version)) if v is not None}
    rig = BoardRig(layout, SerialLink(b.port, b.baudrate), channels={a.name: a.channel for a in spec.actuators},
                   supply_V=b.supply_V, clock=WallClock(), cap=b.cap, T_trip_C=b.T_trip_C, silence_ms=b.silence_ms,
                   stream_hz=b.stream_hz, R_nominal_ohm=spec.R_nominal_ohm, A_s_C=spec.A_s_C,
                   thermocouple_lag_s=spec.thermocouple_lag_s, name=spec.name, plate_limb=b.plate_limb,
                   limb_values=limb_values, has_bend=len(bends) == len(spec.limbs),
                   load_cell_counts_per_N=b.counts_per_N, expect=expect,
                   instruments=(*devices(c for c, _ in cameras.values()), *bends.values()))
    if spec.emulator is not None:
        from smasense.rig.hardware.emulated import EmulatorControls

        rig.sim = EmulatorControls(spec.emulator.url)
    return rig


def build_hardware_rig(spec: RigSpec, *, base_dir: Path | None = None) -> HardwareRig:
    """The rig a file describes, from one reading of it (:meth:`RigSpec.parts`): per actuator a supply
    channel and a thermocouple, per limb a camera, a force plate and a bend sensor, each when given."""
    base = base_dir or Path.cwd()
    parts = spec.parts()
    supplies, tcs = _instruments(parts, base)
    current_limit_A = min(s.current_limit_A for s in parts.supplies.values())
    cameras = _cameras(parts, base)
    controls = None
    if spec.emulator is not None:             # instruments that are smasense emulate's: it offers SimControls
        from smasense.rig.hardware.emulated import EmulatorControls

        controls = EmulatorControls(spec.emulator.url)
    rig = HardwareRig(
        spec.layout(),
        supplies,
        tcs,
        {limb: cam for limb, (cam, _) in cameras.items()},
        {limb.name: _plate(limb.force_plate) for limb in parts.limbs if limb.force_plate},
        name=spec.name,
        R_nominal_ohm=spec.R_nominal_ohm,
        A_s_C=spec.A_s_C,
        thermocouple_lag_s=spec.thermocouple_lag_s,
        current_limit_A=current_limit_A,
        camera_max_age_s={limb: age for limb, (_, age) in cameras.items()},
        bends={limb.name: _bend(limb.bend_sensor, "" if len(parts.limbs) == 1 else limb.name)
               for limb in parts.limbs if limb.bend_sensor},
    )
    if controls is not None:
        rig.sim = controls
    return rig
