"""A rig's layout: its actuators and limbs, and the sample columns they give (docs/contracts.md, "Rigs with
several actuators").

A column that belongs to an actuator (``ACTUATOR_COLUMNS``) or to a limb (``LIMB_COLUMNS``) is written
``<column>.<name>`` when the rig has more than one of that kind, and bare otherwise: a one-coil rig's
columns are exactly :data:`smasense.columns.COLUMNS`, so its files, scripts and models keep working;
the paper's pair gives ``T.fwd``, ``T.rev``, ``theta``, ``F_ext``. Units are the bare column's.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from smasense.columns import COLUMNS, UNITS

ACTUATOR_COLUMNS: tuple[str, ...] = ("u_nom", "u", "V", "i", "R", "T", "F_sma_hat", "T_wire_hat", "T_wire")
LIMB_COLUMNS: tuple[str, ...] = ("theta", "setpoint", "F_ext", "F_sma", "F_hat", "contact", "theta_hat", "bend")
NAME = re.compile(r"[A-Za-z][A-Za-z0-9_]{0,31}")


class LayoutError(ValueError):
    """A layout that cannot be: a bad or repeated name, an actuator on no limb, a side not +-1."""


@dataclass(frozen=True)
class Actuator:
    """One SMA coil: the limb it bends and its side (+1 bends the limb toward positive theta)."""

    name: str
    limb: str
    side: int = 1


@dataclass(frozen=True)
class Limb:
    """One limb: its name, where its angle comes from, and the actuators that bend it (in order)."""

    name: str
    actuators: tuple[str, ...]
    angle: str = "camera"


@dataclass(frozen=True)
class Layout:
    """Actuators and limbs, checked when built: every name legal and used once, every actuator on
    exactly the limb that lists it, sides +1 or -1."""

    actuators: tuple[Actuator, ...]
    limbs: tuple[Limb, ...]

    def __post_init__(self) -> None:
        if not self.actuators or not self.limbs:
            raise LayoutError("a layout needs at least one actuator and one limb")
        names = [a.name for a in self.actuators] + [limb.name for limb in self.limbs]
        for name in names:
            if not NAME.fullmatch(name):
                raise LayoutError(f"{name!r}: a name is a letter, then letters, digits or _ (at most 32)")
        if len(set(names)) != len(names):
            raise LayoutError(f"names must be distinct: {names}")
        limbs = {limb.name: limb for limb in self.limbs}
        for a in self.actuators:
            if a.side not in (1, -1):
                raise LayoutError(f"actuator {a.name}: side must be +1 or -1, not {a.side}")
            if a.limb not in limbs:
                raise LayoutError(f"actuator {a.name}: no limb {a.limb!r}")
        for limb in self.limbs:
            listed = [a.name for a in self.actuators if a.limb == limb.name]
            if list(limb.actuators) != listed:
                raise LayoutError(f"limb {limb.name}: lists {list(limb.actuators)}, the actuators on it are {listed}")

    def sides(self, limb: str) -> frozenset[int]:
        """The sides limb ``limb``'s actuators pull it toward: ``{1}`` (one coil), ``{1, -1}`` (a pair)."""
        return frozenset(a.side for a in self.actuators if a.limb == limb)

    @property
    def single(self) -> bool:
        """One actuator on one limb: every column bare."""
        return len(self.actuators) == 1 and len(self.limbs) == 1

    def column(self, base: str, owner: str | None = None) -> str:
        """The name of ``base`` for actuator or limb ``owner`` (bare when there is one of that kind)."""
        kind = self._kind(base)
        if kind is None:
            return base
        owners = [a.name for a in self.actuators] if kind == "actuator" else [limb.name for limb in self.limbs]
        if len(owners) == 1:
            if owner not in (None, owners[0]):
                raise LayoutError(f"{owner!r} is not this layout's {kind}")
            return base
        if owner not in owners:
            raise LayoutError(f"{base} needs one of the {kind}s {owners}, not {owner!r}")
        return f"{base}.{owner}"

    def columns(self) -> tuple[str, ...]:
        """Every sample column, in the contract's order, each expanded over its actuators or limbs."""
        out: list[str] = []
        for base in COLUMNS:
            kind = self._kind(base)
            if kind is None:
                out.append(base)
            else:
                owners = self.actuators if kind == "actuator" else self.limbs
                out.extend(self.column(base, o.name) for o in owners)
        return tuple(out)

    def units(self) -> dict[str, str]:
        return {c: UNITS[split_column(c)[0]] for c in self.columns()}

    def public(self) -> dict:
        """The layout as ``GET /api/rig`` and a run's record give it."""
        return {"actuators": [{"name": a.name, "limb": a.limb, "side": a.side} for a in self.actuators],
                "limbs": [{"name": limb.name, "actuators": list(limb.actuators), "angle": limb.angle}
                          for limb in self.limbs]}

    @classmethod
    def from_public(cls, doc: dict) -> "Layout":
        """The inverse of :meth:`public` (a stored run's layout); LayoutError on a bad document."""
        try:
            return cls(tuple(Actuator(str(a["name"]), str(a["limb"]), int(a.get("side", 1))) for a in doc["actuators"]),
                       tuple(Limb(str(limb["name"]), tuple(limb["actuators"]), str(limb.get("angle", "camera")))
                             for limb in doc["limbs"]))
        except (KeyError, TypeError, ValueError) as exc:
            if isinstance(exc, LayoutError):
                raise
            raise LayoutError(f"not a layout document ({type(exc).__name__}: {exc})") from None

    @staticmethod
    def _kind(base: str) -> str | None:
        return "actuator" if base in ACTUATOR_COLUMNS else "limb" if base in LIMB_COLUMNS else None


def split_column(name: str) -> tuple[str, str | None]:
    """``"T.limb0_fwd"`` -> ``("T", "limb0_fwd")``; a bare name -> ``(name, None)``."""
    base, _, owner = name.partition(".")
    return base, owner or None


def pair(angle: str = "camera") -> Layout:
    """The paper's limb: coils on both edges, ``fwd`` bending it positive and ``rev`` negative."""
    return Layout((Actuator("fwd", "limb", 1), Actuator("rev", "limb", -1)), (Limb("limb", ("fwd", "rev"), angle),))


def two_limbs(angle: str = "camera") -> Layout:
    """The group's rig (ezloophw): limbs ``limb0`` and ``limb1`` in series, a ``fwd`` and a ``rev`` coil each."""
    acts = tuple(Actuator(f"limb{k}_{d}", f"limb{k}", 1 if d == "fwd" else -1) for k in (0, 1) for d in ("fwd", "rev"))
    return Layout(acts, tuple(Limb(f"limb{k}", (f"limb{k}_fwd", f"limb{k}_rev"), angle) for k in (0, 1)))


ONE_COIL = Layout((Actuator("coil", "limb", 1),), (Limb("limb", ("coil",)),))
BUILT_IN: dict[str, Layout] = {"sim": ONE_COIL, "sim:pair": pair(), "sim:two-limbs": two_limbs()}
