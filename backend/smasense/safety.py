"""The safe floor, by construction: the one rule every layer shares (rig files, the tick, the watchdog).

The current floor keeps a small current flowing so that R = V/i stays defined between commands
(0.2 A by default, ``Settings.current_floor_A``). Its voltage is computed from the wire's resistance,
and a resistance can be wrong: a typo in a rig file, a readback that lies. So the floor's voltage is
also capped by the rig's own limit, whatever a model, a reading or a file says:

    floor_V <= FLOOR_CAP_FRACTION x V_max

Heating power goes as V^2/R, so for any resistance the floor's power is at most
``FLOOR_CAP_FRACTION ** 2`` (4 %) of what the same wire takes at V_max. On the simulated paper limb
(1.8 ohm, V_max 3.2 V) the cap is 0.64 V; held for 10 minutes it warms the wire by 7 K over ambient,
where V_max held as long takes it up by 198 K and the intended floor, 0.2 A x 1.8 ohm x 1.03 = 0.37 V,
by 2 K (measured on the simulator; ``tests/unit/test_safe_floor.py`` holds the cap under 20 K).

A rig file whose nominal resistance puts the intended floor over the cap is refused before anything
moves (:func:`nominal_problem`): with V_max 3.2 V a wire of 18 ohm could not be this rig's, since its
supply could drive no more than 0.18 A through it, less than the floor itself.
"""

from __future__ import annotations

import math

FLOOR_CAP_FRACTION = 0.2          # the floor's voltage never exceeds this fraction of the rig's V_max
FLOOR_MARGIN = 1.03               # the floor's margin over I_floor x R for readback error
DEFAULT_CURRENT_FLOOR_A = 0.2     # Settings.current_floor_A's default
MAX_NOMINAL_OHM = 1000.0          # no SMA coil a bench supply drives has more


def floor_cap_V(V_max_V: float) -> float:
    """The most the current floor may ever command on a rig whose output goes up to ``V_max_V``."""
    return FLOOR_CAP_FRACTION * V_max_V


def floor_V(current_floor_A: float, R_ohm: float, V_max_V: float) -> float:
    """The floor's voltage: ``current_floor_A`` through ``R_ohm`` (with its margin), never over the cap."""
    if not math.isfinite(R_ohm) or R_ohm <= 0.0:
        return floor_cap_V(V_max_V)
    return min(floor_cap_V(V_max_V), current_floor_A * R_ohm * FLOOR_MARGIN)


def nominal_problem(R_nominal_ohm: float, V_max_V: float,
                    current_floor_A: float = DEFAULT_CURRENT_FLOOR_A) -> str | None:
    """Why a nominal resistance cannot be true for a wire this rig drives (or None): not a finite
    positive number, or so large that the intended floor would exceed the cap."""
    if not math.isfinite(R_nominal_ohm) or not 0.0 < R_nominal_ohm <= MAX_NOMINAL_OHM:
        return f"R_nominal_ohm {R_nominal_ohm} must be a resistance in (0, {MAX_NOMINAL_OHM:g}] ohm"
    need = current_floor_A * R_nominal_ohm * FLOOR_MARGIN
    if need > floor_cap_V(V_max_V) + 1e-12:
        return (f"R_nominal_ohm {R_nominal_ohm:g} ohm cannot be this rig's wire: its {current_floor_A:g} A current "
                f"floor would need {need:.2f} V, more than {FLOOR_CAP_FRACTION:g} x V_max "
                f"({floor_cap_V(V_max_V):.2f} V of {V_max_V:g} V), and the supply could drive only "
                f"{V_max_V / R_nominal_ohm:.3f} A through it (a typo? the paper's coil is about 1.8 ohm)")
    return None
