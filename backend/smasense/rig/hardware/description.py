"""Rig description files (TOML): which instruments, on which ports, within which limits.

What a file may name is the registry's (:mod:`smasense.rig.hardware.kinds`): one driver of the coils, and the
sensors of each ``[[actuators]]`` and ``[[limbs]]`` entry (or, for one coil, at the top level), each kind's
schema and constructor declared in its driver's module. This module reads the file through them: the form's
rules that hold for every kind, then the driver's own (its ``check``), and builds the rig with the driver's
constructor, handing it the sensors built by one loop over the kinds the file names.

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
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from pydantic import Field, ValidationError, create_model, model_validator

from smasense.layout import ONE_COIL, Actuator, Layout, LayoutError, Limb
from smasense.rig.hardware.camera import devices
from smasense.rig.hardware.kinds import Entry, Kind, Level, kinds, resolve
from smasense.safety import DEFAULT_CURRENT_FLOOR_A, MAX_NOMINAL_OHM, nominal_problem

MAX_FILE_BYTES = 1 << 20          # a rig file is a page of TOML; /dev/zero is not one
NAME = r"^[A-Za-z][A-Za-z0-9_]{0,31}$"


class EmulatorSpec(Entry):
    url: str = Field(..., pattern=r"^http://127\.0\.0\.1:\d+$", description="smasense emulate's control API")


class _Named(Entry):
    def entry(self, key: str) -> Any:
        """This entry's sensor of kind ``key`` (None: none given)."""
        return getattr(self, key, None)


class ActuatorBase(_Named):
    name: str = Field(..., pattern=NAME)
    limb: str
    side: int = Field(1, description="+1 bends the limb toward positive theta, -1 the other way")
    supply: str | None = Field(None, description="a [supplies.<name>] entry (not on a [board] rig)")
    channel: int = Field(1, ge=0, le=8, description="its supply's channel (1..), or its board's channel (0..)")


class LimbBase(_Named):
    name: str = Field(..., pattern=NAME)


def _with_kinds(base: type[Entry], levels: tuple[Level, ...], name: str) -> type[Entry]:
    """``base`` with an optional field for every registered kind of ``levels`` (a driver's entries by name
    when it takes several)."""
    fields: dict[str, Any] = {}
    for level in levels:
        for k in kinds(level):
            spec: Any = dict[str, k.spec] if k.many else k.spec    # type: ignore[name-defined]
            fields[k.key] = (spec | None, Field(None, description=k.summary))
    return create_model(name, __base__=base, **fields)


if TYPE_CHECKING:
    ActuatorSpec = ActuatorBase
    LimbSpec = LimbBase
else:
    ActuatorSpec = _with_kinds(ActuatorBase, ("actuator",), "ActuatorSpec")
    LimbSpec = _with_kinds(LimbBase, ("limb",), "LimbSpec")


def _spans(k: Kind) -> bool:
    """A limb kind whose one entry may span several limbs (a camera over a chain: its ``limbs``)."""
    return "limbs" in k.spec.model_fields


class RigBase(_Named):
    """A one-coil rig (a driver, and its sensors at the top level: [psu], [thermocouple], [camera],
    [force_plate]) or one with several actuators (a driver, [[actuators]], [[limbs]])."""

    name: str = "hardware rig"
    R_nominal_ohm: float = Field(1.8, gt=0, le=MAX_NOMINAL_OHM, description="the coil's resistance at room "
                                 "temperature, ohm; the current floor's voltage before the first trusted reading")
    A_s_C: float = Field(88.0, ge=0, le=200, description="the alloy's austenite start, stress-free, degC, from "
                         "its datasheet (Dynalloy HT Flexinol 88-90, LT 68): a thermocouple reading far below it "
                         "while the resistance shows the wire transformed is a fault (docs/reliability.md)")
    thermocouple_lag_s: float = Field(0.0, ge=0, le=60, description="the thermocouple junction's time constant "
                                      "behind the wire, s (its datasheet or a step response): the supervisor's "
                                      "default lead_s; 0, unknown: the paper's law as written")
    actuators: list[ActuatorSpec] | None = None
    limbs: list[LimbSpec] | None = None
    emulator: EmulatorSpec | None = None

    @property
    def several(self) -> bool:
        """Written with [[actuators]] and [[limbs]] (else: one coil, its sensors at the top level)."""
        return self.actuators is not None or self.limbs is not None

    def driver(self) -> Kind:
        """The one kind that drives the coils ([psu], [supplies.<name>], [board])."""
        named = [k for k in kinds("driver") if self.entry(k.key) is not None]
        if len(named) != 1:
            one_of = ", ".join(f"[{k.key}]" for k in kinds("driver"))
            raise ValueError(f"a rig needs one driver of its coils, one of {one_of}"
                             + (f"; this file names {', '.join(f'[{k.key}]' for k in named)}" if named else
                                " (for one coil: [psu] and [thermocouple]; for several: [supplies.<name>] or "
                                "[board], with [[actuators]] and [[limbs]])"))
        return named[0]

    @model_validator(mode="after")
    def _checked(self) -> "RigBase":
        driver = self.driver()
        top = [k for k in (*kinds("actuator"), *kinds("limb")) if self.entry(k.key) is not None]
        if self.several:
            loose = [k.key for k in top if not _spans(k)]
            if loose:
                raise ValueError("a rig with [[actuators]] names its instruments per actuator and limb, not in "
                                 + ", ".join(f"[{key}]" for key in loose) + " (a top-level "
                                 + " or ".join(f"[{k.key}]" for k in kinds("limb") if _spans(k))
                                 + " is one instrument over the limbs it names)")
        else:
            for k in top:
                if _spans(k) and self.entry(k.key).limbs is not None:
                    raise ValueError(f"{k.key}.limbs: a rig of one coil has one limb; limbs name a chain's on a rig "
                                     "with [[limbs]]")
        resolve(driver.check)(self)
        self._instruments_once(self.parts())
        problem = self.nominal_problem()
        if problem:
            raise ValueError(problem)
        return self

    def parts(self) -> "RigParts":
        """The rig as actuators and limbs, whichever form the file used: one coil is one actuator (``coil``) on
        one limb (``limb``), the one-coil layout's names, its sensors the file's top-level ones."""
        if self.several:
            spanning = {k.key: self.entry(k.key) for k in kinds("limb") if _spans(k) and self.entry(k.key)}
            return RigParts(list(self.actuators or []), list(self.limbs or []), one_coil=False, spanning=spanning)
        (coil,), (limb,) = ONE_COIL.actuators, ONE_COIL.limbs
        actuator = ActuatorSpec(name=coil.name, limb=limb.name,
                                **{k.key: self.entry(k.key) for k in kinds("actuator")})
        return RigParts([actuator], [LimbSpec(name=limb.name, **{k.key: self.entry(k.key) for k in kinds("limb")})],
                        one_coil=True)

    def nominal_problem(self, current_floor_A: float = DEFAULT_CURRENT_FLOOR_A) -> str | None:
        """Why the file's nominal resistance cannot be its wire's at this current floor, for any voltage its
        driver may apply (None: it can be); :func:`smasense.safety.nominal_problem`."""
        V_maxes = resolve(self.driver().voltages)(self)
        return next((p for V_max in V_maxes if (p := nominal_problem(self.R_nominal_ohm, V_max, current_floor_A))),
                    None)

    def _instruments_once(self, parts: "RigParts") -> None:
        """Each instrument behind one entry: a serial port read by two sensors would leave one of them never
        measured, one camera opened twice fights itself. A limb on a spanning entry (one camera over two limbs)
        has none of that kind of its own."""
        named = {limb.name for limb in parts.limbs}
        empty = [limb.name for limb in parts.limbs if not any(a.limb == limb.name for a in parts.actuators)]
        if empty and all(a.limb in named for a in parts.actuators):    # else the layout says which limb is missing
            raise ValueError(f"limb {empty[0]!r} has no actuators")
        for key, entry in parts.spanning.items():
            chained = parts.spanned(key)
            if len(chained) > 2:
                raise ValueError(f"[{key}] over {chained}: it spans one limb or two; name them in {key}.limbs")
            unknown = [n for n in chained if n not in named]
            if unknown:
                raise ValueError(f"{key}.limbs: {unknown[0]!r} is not one of the limbs {sorted(named)}")
            both = [limb.name for limb in parts.limbs if limb.entry(key) is not None and limb.name in chained]
            if both:
                raise ValueError(f"limb {both[0]}: on the [{key}] chain and with a {key} of its own; give it one")
            try:
                entry.chain(chained)
            except ValueError as exc:
                raise ValueError(f"{key}: {exc}") from None
        for who, entry in parts.entries(spanning=False):   # a limb's own chain: one limb, its base at an end
            if hasattr(entry, "chain"):
                try:
                    entry.chain()
                except ValueError as exc:
                    raise ValueError(f"{who}: {exc}") from None
        seen: dict[tuple[str, str], str] = {}
        driver = self.driver().key
        for who, entry in [(f"[{driver}]", self.entry(driver)), *parts.entries()]:
            if not hasattr(entry, "address") or (where := entry.address()) is None:
                continue
            if where in seen:
                verb, address = where
                raise ValueError(f"{who} and {seen[where]} {verb} {address!r}: each needs its own")
            seen[where] = who

    def layout(self) -> Layout:
        """The rig's actuators and limbs (LayoutError on a bad one, e.g. an actuator on no limb)."""
        parts = self.parts()
        acts = tuple(Actuator(a.name, a.limb, a.side) for a in parts.actuators)
        return Layout(acts, tuple(Limb(limb.name, tuple(a.name for a in acts if a.limb == limb.name))
                                  for limb in parts.limbs))


if TYPE_CHECKING:
    RigSpec = RigBase
else:
    RigSpec = _with_kinds(RigBase, ("driver", "actuator", "limb"), "RigSpec")


@dataclass(frozen=True)
class RigParts:
    """A rig file read as one form: its actuators and its limbs, and the entries that span limbs."""

    actuators: list[Any]              # ActuatorSpec
    limbs: list[Any]                  # LimbSpec
    one_coil: bool                    # written in the one-coil form (every name bare)
    spanning: dict[str, Any] = field(default_factory=dict)   # beside [[limbs]]: one instrument over several

    def spanned(self, key: str) -> list[str]:
        """The limbs the spanning entry ``key`` covers (its ``limbs``, or every limb of the file)."""
        entry = self.spanning.get(key)
        if entry is None:
            return []
        return list(entry.limbs or [limb.name for limb in self.limbs])

    def entries(self, spanning: bool = True) -> list[tuple[str, Entry]]:
        """Every sensor entry with who it belongs to, as messages name it (``spanning``: with the entries that
        span limbs)."""
        own = (lambda kind, who: kind) if self.one_coil else (lambda kind, who: f"{who}: {kind}")
        out = [(own(k.key, f"actuator {a.name}"), a.entry(k.key)) for a in self.actuators for k in kinds("actuator")]
        out += [(own(k.key, f"limb {limb.name}"), limb.entry(k.key)) for limb in self.limbs for k in kinds("limb")]
        out += [(f"[{key}]", entry) for key, entry in self.spanning.items()] if spanning else []
        return [(who, e) for who, e in out if e is not None]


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


def load_spec(path: str | Path) -> RigBase:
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


@dataclass
class Sensors:
    """The sensors a file names, built: by the rig's argument each kind fills (``slot``), then by actuator or
    limb."""

    by_slot: dict[str, dict[str, Any]]

    def of(self, slot: str) -> dict[str, Any]:
        return self.by_slot.get(slot, {})

    def devices(self) -> list[Any]:
        """The distinct instruments behind them (each started and closed once: one camera, two limbs' views)."""
        return devices(inst for per in self.by_slot.values() for inst in per.values())


def build_sensors(parts: RigParts, base: Path, levels: tuple[Level, ...] = ("actuator", "limb")) -> Sensors:
    """Every sensor of ``levels`` the parts name, by one loop over the registered kinds; an entry spanning two
    limbs is built once and each limb handed its view (``for_limb``)."""
    by_slot: dict[str, dict[str, Any]] = {}
    for level in levels:
        owners = parts.actuators if level == "actuator" else parts.limbs
        several = len(owners) > 1                      # a label names its owner only where there are several
        for k in kinds(level):
            build = k.constructor()
            for owner in owners:
                entry = owner.entry(k.key)
                if entry is not None:
                    by_slot.setdefault(k.slot, {})[owner.name] = build(entry, base, owner.name if several else "")
            if level == "limb" and k.key in parts.spanning:
                entry = parts.spanning[k.key].model_copy(update={"limbs": parts.spanned(k.key)})
                device = build(entry, base, "")
                for limb in entry.limbs:
                    by_slot.setdefault(k.slot, {})[limb] = device.for_limb(limb)
    return Sensors(by_slot)


def build_rig(spec: RigBase, *, base_dir: Path | None = None):
    """The rig the file describes, by its driver's constructor (not yet connected)."""
    return resolve(spec.driver().build)(spec, base_dir=base_dir or Path.cwd())


def emulator_controls(spec: RigBase):
    """``smasense emulate``'s controls, where the file's instruments are its (``[emulator] url``)."""
    if spec.emulator is None:
        return None
    from smasense.rig.hardware.emulated import EmulatorControls

    return EmulatorControls(spec.emulator.url)
