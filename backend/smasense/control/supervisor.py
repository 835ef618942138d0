"""The paper's temperature supervisor: ``u = min(u_nom, gamma u*)``, never below the current floor.

``u* = (T_adj - a1 T - a3)/a2`` with
``T_adj = (1/gamma - a1 (1-gamma)/gamma) T_max - a3 (1-gamma)/gamma``, so that under the affine
model ``T[k+1] <= T_max - a1 (1-gamma)(T_max - T[k])``: the modelled temperature never exceeds T_max.

For a model in volts (the paper's) the law applies to the command itself. For a model in electrical
power the same law bounds the power, ``P <= gamma P*``, and the command is the voltage that delivers
it across the wire's present resistance, ``V = sqrt(gamma P* R)``.

``guard`` says which temperature the law bounds: ``"thermocouple"`` (the paper's) the reading, with the
affine model fitted on it; ``"wire"`` the wire's, estimated tick by tick by the observer of a two-node
model (``wire``: :class:`~smasense.control.thermal.WireEstimate`), with that model's wire node as the
affine model. The same algebra then keeps the modelled *wire* at or below T_max (docs/thermal.md). A
supervisor with a two-node model and ``guard="thermocouple"`` bounds the reading as the paper does and
still estimates the wire, for the record.

``lead_s`` (0 by default: the paper's law as written) compensates the thermocouple's lag: the law
is applied to ``T + lead_s dT/dt`` (rising T only), the temperature the junction will show once it
has caught up with the wire. Without it the wire runs ahead of a lagging junction during fast
heating and the measured peak overshoots T_max by a few degrees whatever the law (docs/reliability.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from smasense.control.thermal import ThermalModel, WireEstimate

GUARDS = ("thermocouple", "wire")


class SupervisorError(ValueError):
    pass


@dataclass(frozen=True)
class Supervisor:
    model: ThermalModel
    T_max_C: float
    gamma: float
    lead_s: float = 0.0
    guard: str = "thermocouple"
    wire: WireEstimate | None = None
    _law: ThermalModel = field(init=False, repr=False, compare=False)
    _T_adj_C: float = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not 0.0 < self.gamma <= 1.0:
            raise SupervisorError(f"gamma = {self.gamma}: must be in (0, 1]")
        if not 0.0 <= self.lead_s <= 60.0:
            raise SupervisorError(f"lead_s = {self.lead_s}: must be in [0, 60] s")
        if not math.isfinite(self.T_max_C):
            raise SupervisorError("T_max must be finite")
        if self.guard not in GUARDS:
            raise SupervisorError(f"guard {self.guard!r}: must be one of {list(GUARDS)}")
        if self.guard == "wire":
            if self.wire is None:
                raise SupervisorError("guarding the wire needs a two-node thermal model (structure two_node)")
            if self.lead_s > 0.0:
                raise SupervisorError("lead_s compensates the thermocouple's lag: guarding the wire, there is none")
        self.model.validate()
        law = self.wire.model.validate().wire() if self.guard == "wire" and self.wire is not None else self.model
        object.__setattr__(self, "_law", law)
        a1, a3, g = law.a1, law.a3, self.gamma
        object.__setattr__(self, "_T_adj_C", (1.0 / g - a1 * (1.0 - g) / g) * self.T_max_C - a3 * (1.0 - g) / g)

    @property
    def T_adj_C(self) -> float:
        return self._T_adj_C

    @property
    def law(self) -> ThermalModel:
        """The affine model the law bounds: the thermocouple's, or the two-node model's wire node."""
        return self._law

    def u_star(self, T_C: float) -> float:
        """The model input (V or W) that would take T (the guarded temperature) to T_adj in one step."""
        m = self._law
        return (self._T_adj_C - m.a1 * T_C - m.a3) / m.a2

    def limit(self, u_nom: float, T_C: float, u_floor: float = 0.0, R_ohm: float | None = None) -> float:
        """The applied voltage for a nominal one at the guarded temperature ``T_C`` (the reading, or the
        wire's estimate) and, for a power model, measured resistance ``R_ohm`` (unknown R gives the floor)."""
        bound = self.gamma * self.u_star(T_C)
        if self._law.input == "P":
            if R_ohm is None or not R_ohm > 0.0:
                return u_floor
            bound = math.sqrt(bound * R_ohm) if bound > 0.0 else 0.0
        return max(u_floor, min(u_nom, bound))

    def describe(self) -> dict:
        return {"T_max": self.T_max_C, "gamma": self.gamma, "input": self._law.input, "lead_s": self.lead_s,
                "guard": self.guard, "structure": "two_node" if self.wire is not None else "affine"}
