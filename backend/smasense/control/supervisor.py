"""The paper's temperature supervisor: ``u = min(u_nom, gamma u*)``, never below the current floor.

``u* = (T_adj - a1 T - a3)/a2`` with
``T_adj = (1/gamma - a1 (1-gamma)/gamma) T_max - a3 (1-gamma)/gamma``, so that under the affine
model ``T[k+1] <= T_max - a1 (1-gamma)(T_max - T[k])``: the modelled temperature never exceeds T_max.
"""

from __future__ import annotations

from dataclasses import dataclass

from .thermal import ThermalModel


class SupervisorError(ValueError):
    pass


@dataclass(frozen=True)
class Supervisor:
    model: ThermalModel
    T_max_C: float
    gamma: float

    def __post_init__(self) -> None:
        if not 0.0 < self.gamma <= 1.0:
            raise SupervisorError(f"gamma = {self.gamma}: must be in (0, 1]")
        self.model.validate()

    @property
    def T_adj_C(self) -> float:
        a1, a3, g = self.model.a1, self.model.a3, self.gamma
        return (1.0 / g - a1 * (1.0 - g) / g) * self.T_max_C - a3 * (1.0 - g) / g

    def u_star(self, T_C: float) -> float:
        m = self.model
        return (self.T_adj_C - m.a1 * T_C - m.a3) / m.a2

    def limit(self, u_nom: float, T_C: float, u_floor: float = 0.0) -> float:
        """The applied command for a nominal one at measured temperature ``T_C``."""
        return max(u_floor, min(u_nom, self.gamma * self.u_star(T_C)))
