"""The instruments ``smasense emulate`` serves for the rig's sensor kinds, one factory per kind (the kind's
``emulator`` in :mod:`smasense.rig.hardware.kinds`), each fed from the simulator's column of its quantity.

A factory takes the emulated bench, the names of the entries of its level (the layout's actuators or limbs,
in order: a stand-in's seed follows its place) and the names another stand-in already covers (the board's
firmware reads the thermocouples and the first limb's load cell itself), and returns its instruments keyed
by the entry each goes on. A key that is no entry's name spans entries: the camera over two limbs, keyed
``chain``, goes in the rig file's own ``[camera]`` table.

Every instrument says the rig-file entry the host reads it by (:meth:`StandIn.entry`), how much it has
served (``served``: queries answered, lines or frames sent), and takes its faults by name.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable, Collection, Protocol, Sequence

from smasense.emulate import Faultable
from smasense.emulate.camera import MjpegCamera
from smasense.emulate.limb import EmulatedBench
from smasense.emulate.serial_dev import PtyDevice, StreamingPtyDevice
from smasense.geometry import GROUP_CHAIN, TagChain
from smasense.layout import Layout

MIDDLE = (70.0, 200.0)  # a chain that bends both ways starts at mid-height
SPANNING = "chain"      # the key of the one camera over two limbs


class StandIn(Faultable, Protocol):
    faults: Any

    def start(self) -> Any: ...

    def close(self) -> None: ...

    def entry(self) -> dict[str, Any]: ...

    def served(self) -> int: ...

    def where(self) -> str: ...


@dataclass(frozen=True)
class Bench:
    """What a factory builds from: the emulated bench, its seeds (``seeded(offset)``, None: unseeded) and the
    camera's frame rate (None: 30 fps over one limb, 15 over two)."""

    bench: EmulatedBench
    seeded: Callable[[int], int | None]
    camera_fps: float | None = None

    def column(self, base: str, name: str) -> Callable[[], float | None]:
        return self.bench.value(self.bench.layout.column(base, name))


def emulated_chain(layout: Layout) -> TagChain:
    """The chain the emulator's camera renders: the group's (101-109, the base 105) over a layout's two limbs,
    its first limb's half (101-105) on a layout of one."""
    names = tuple(limb.name for limb in layout.limbs)
    if len(names) == 2:
        return TagChain(GROUP_CHAIN.tags, names, base=GROUP_CHAIN.base)
    if len(names) == 1:
        return TagChain(GROUP_CHAIN.segments()[GROUP_CHAIN.limbs[0]], names)
    raise ValueError(f"the emulator's camera spans one limb or two, not {len(names)}")


def thermocouples(b: Bench, names: Sequence[str], covered: Collection[str] = ()) -> dict[str, StandIn]:
    """A coil's thermocouple amplifier: ``T?`` -> degC, ``OPEN`` for no junction."""
    return {a: PtyDevice(f"thermocouple {a}", b"T?", b.column("T", a), "{:.2f}", "OPEN", b.seeded(k))
            for k, a in enumerate(names) if a not in covered}


def force_plates(b: Bench, names: Sequence[str], covered: Collection[str] = ()) -> dict[str, StandIn]:
    """A limb's force plate: ``F?`` -> N."""
    return {limb: PtyDevice(f"force plate {limb}", b"F?", b.column("F_ext", limb), "{:.4f}", "ERR", b.seeded(50 + j))
            for j, limb in enumerate(names) if limb not in covered}


def bend_sensors(b: Bench, names: Sequence[str], covered: Collection[str] = ()) -> dict[str, StandIn]:
    """A limb's bend sensor: a bridge streaming one angle line per reading at 100 Hz."""
    return {limb: StreamingPtyDevice(f"bend sensor {limb}", b.column("bend", limb), "{:.3f}", 100.0, b.seeded(70 + j))
            for j, limb in enumerate(names) if limb not in covered}


def cameras(b: Bench, names: Sequence[str], covered: Collection[str] = ()) -> dict[str, StandIn]:
    """One camera over the layout's limbs (:func:`emulated_chain`): keyed by the limb over one, ``chain``
    (spanning both) over two. A limb whose bending goes either way starts its chain at mid-height."""
    layout = b.bench.layout
    if covered:
        raise ValueError("the camera spans the limbs: no stand-in covers part of it")
    chain = emulated_chain(layout)
    assert tuple(names) == chain.limbs, (names, chain.limbs)
    both_ways = any(a.side < 0 for a in layout.actuators)
    one = len(chain.limbs) == 1
    fps = b.camera_fps if b.camera_fps is not None else 30.0 if one else 15.0
    camera = MjpegCamera({limb: b.bench.theta_deg(limb) for limb in chain.limbs}, chain, fps=fps,
                         seed=b.seeded(90), origin=MIDDLE if both_ways and one else None)
    return {chain.limbs[0] if one else SPANNING: camera}
