"""The registry of rig kinds: what a rig file may name, each kind declared once, in its driver's module.

A kind is a rig-file key with the schema of its entry, the constructor that turns an entry into the
instrument (or, for what drives the coils, into the rig), and the stand-in ``smasense emulate`` serves for
it. Three levels:

- ``driver``: what drives the coils, one per file: ``[psu]`` (one coil on an SCPI supply), ``[supplies.<name>]``
  (SCPI supplies, a channel per actuator) or ``[board]`` (smasense's firmware on a microcontroller);
- ``actuator``: an entry of each ``[[actuators]]`` (its ``thermocouple``);
- ``limb``: an entry of each ``[[limbs]]`` (its ``camera``, ``force_plate``, ``bend_sensor``).

:mod:`smasense.rig.hardware.description` builds its schema from the registry (an ``[[actuators]]`` or
``[[limbs]]`` entry takes every kind of its level) and builds a rig by one loop over the kinds the file
names. Adding a kind is a module that declares it (:func:`register`, listed in :data:`KIND_MODULES`) and its
section in docs/hardware.md; a sensor of a new quantity also needs the column it fills (``slot``: the rig's
argument it is handed in). Constructors and stand-ins are named ``"module:attribute"``, resolved when used:
the emulator sits above the rig, and a kind's module need not import what builds it.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict

Level = Literal["driver", "actuator", "limb"]

# the modules that declare the kinds, imported once when the registry is first read
KIND_MODULES = (
    "smasense.rig.hardware.psu",
    "smasense.rig.hardware.board",
    "smasense.rig.hardware.sensors",
    "smasense.rig.hardware.camera",
    "smasense.rig.hardware.bend",
)


class Entry(BaseModel):
    """A rig file's entry: strict (an unknown key is a typo), and no NaN or infinity anywhere (zero_deg = nan
    would make every angle NaN)."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)

    def address(self) -> tuple[str, str] | None:
        """What opening this instrument takes, as a message says it (``("read one port", "/dev/ttyACM0")``):
        two entries with one address are refused. None: nothing another entry could share."""
        port = getattr(self, "port", None)
        return None if port is None else ("read one port", str(port))


@dataclass(frozen=True)
class Kind:
    key: str                  # its key in the rig file
    level: Level
    spec: type[Entry]         # the schema of its entry
    build: str                # "module:function": driver (spec, base_dir) -> Rig; sensor (entry, base_dir, label)
    emulator: str             # what smasense emulate serves for it: a driver's "module:Class"; a sensor's
                              # "module:function" making its stand-ins (smasense.emulate.stand_ins)
    summary: str              # one line, as docs/hardware.md lists it
    slot: str = ""            # a sensor's: the rig's argument it is handed in (cameras, plates, bends, thermocouples)
    many: bool = False        # a driver's entries by name ([supplies.<name>]), not one table
    config_errors: str = ""   # a driver's "module:Exception" for a bench unlike its file (the server refuses to start)
    check: str = ""           # a driver's "module:function" (spec) raising ValueError where its form is wrong
    voltages: str = ""        # a driver's "module:function" (spec) -> the most each coil may be driven at, V

    def constructor(self):
        return resolve(self.build)

    def stand_in(self):
        return resolve(self.emulator)


_KINDS: dict[str, Kind] = {}
_loaded = False


def register(kind: Kind) -> Kind:
    """Declare ``kind`` (a module's top level does, once)."""
    if kind.key in _KINDS and _KINDS[kind.key] != kind:
        raise ValueError(f"rig kind {kind.key!r} is declared twice")
    if kind.level != "driver" and not kind.slot:
        raise ValueError(f"rig kind {kind.key!r}: a sensor names the rig's argument it fills (slot)")
    if kind.level == "driver" and not (kind.check and kind.voltages):
        raise ValueError(f"rig kind {kind.key!r}: a driver checks its form and states its voltages")
    _KINDS[kind.key] = kind
    return kind


def kinds(level: Level | None = None) -> list[Kind]:
    """Every declared kind (of ``level``), in the order their modules declare them."""
    global _loaded
    if not _loaded:
        for module in KIND_MODULES:
            importlib.import_module(module)
        _loaded = True
    return [k for k in _KINDS.values() if level is None or k.level == level]


def resolve(name: str) -> Any:
    module, _, attr = name.partition(":")
    return getattr(importlib.import_module(module), attr)
