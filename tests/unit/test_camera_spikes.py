"""The camera's lone outlier frames are dropped before anything reads the angle (control/spikes.py)."""

from __future__ import annotations

import numpy as np
import pytest

from smasense.control.spikes import JUMP_DEG, SpikeFilter
from smasense.control.tick import ControlTick
from smasense.control.trip import HardTrip
from smasense.rig.base import Reading, RigDescription


def test_a_lone_jump_is_dropped_and_a_real_move_passes_one_tick_late():
    f = SpikeFilter()
    assert [f(x) for x in (1.0, 1.1, 7.0, 1.2, 1.3)] == [1.0, 1.1, 1.1, 1.2, 1.3]     # the recordings' 6-deg one
    assert (f.held, f.rejected) == (1, 1)
    step = [f(x) for x in (1.3, 9.0, 9.1, 9.2)]          # a push: the limb jumps and stays
    assert step == [1.3, 1.3, 9.1, 9.2] and (f.held, f.rejected) == (2, 1)
    ramp = np.arange(0.0, 40.0, 0.9 * JUMP_DEG)          # a fast move under the jump: untouched
    g = SpikeFilter()
    assert [g(float(x)) for x in ramp] == pytest.approx(list(ramp)) and g.held == 0
    last = float(ramp[-1])
    fast = [g(last + 5.0 * k) for k in range(1, 6)]      # faster: held one tick, then each frame passes
    assert fast == [last] + [last + 5.0 * k for k in range(2, 6)] and g.held == 1 and g.rejected == 0
    assert [g(x) for x in (None, last + 25.2)] == [None, last + 25.2], "no frame: passed as none, nothing judged"


def test_the_tick_feeds_the_beam_model_and_the_sample_the_filtered_angle():
    d = RigDescription(kind="sim", name="t", V_min_V=0.0, V_max_V=3.2, R_nominal_ohm=1.8,
                       has_force_plate=True)
    tick = ControlTick(d, HardTrip())
    seen = []
    for k, theta in enumerate((10.0, 10.1, 16.0, 10.2)):
        r = tick.tick(Reading(0.05 * k, {"V": 0.5, "i": 0.25, "T": 30.0, "theta": theta, "F_ext": 0.0}),
                      t_run_s=None)
        seen.append((r.sample["theta"], r.sample["F_sma"]))
    assert [th for th, _ in seen] == [10.0, 10.1, 10.1, 10.2]
    assert seen[2][1] == pytest.approx(seen[1][1]), "no spike in F_sma"
    assert tick.spikes["limb"].rejected == 1
