"""The paper's demo left alone: the contact indicator with nothing touching the limb (docs/contracts.md,
"Outside the training range"; bench/contact_at_rest.py runs the same on a live server over several seeds).

A contact model on T, R and theta is fitted and thresholded as the workflow does it (the plate runs and a
free run, the F1-best threshold floored by the no-contact spread), then the limb rests at 0 V for five
simulated minutes through the live tick. The rule, written before the run (the issue's): the indicator
reads none on at least 99 % of the ticks and never contact on more than 1 %; at most 1 % of them are
unknown (an input outside what the model was trained on: the free run holds the limb at rest).
"""

from __future__ import annotations

import numpy as np
import pytest

from smasense.control.batch import new_sim_rig, run_plan
from smasense.control.plans import HoldPlan
from smasense.datasets.imports import parse_recording
from smasense.estimation.live_estimator import live_estimator
from smasense.estimation.registry import Registry
from smasense.storage.db import Storage

REST_S = 300.0


def _contact_model(st: Storage, recordings, names) -> dict:
    ids = []
    for name in names:
        p = parse_recording(recordings[name].read_bytes(), f"{name}.csv")
        ids.append(st.import_table("imported", p.params, p.names, p.data, units=p.units)["id"])
    reg = Registry(st)
    m = reg.fit(kind="contact_force", run_ids=ids, inputs=["T", "R", "theta"], degree=3, folds=3, shuffle=False,
                T_max=None, regimes="auto")
    reg.calibrate_threshold(m["id"], objective="f1", contact_floor_N=0.02, high_force_N="auto", run_ids=None)
    st.activate_model(m["id"])
    return m


def _at_rest(st: Storage, seed: int) -> tuple[np.ndarray, object]:
    rig = new_sim_rig(seed)
    est = live_estimator(st, rig.layout)
    samples, reason = run_plan(rig, HoldPlan("coil", 0.0, duration_s=REST_S), rate_hz=20.0, estimator=est)
    assert reason == "completed"
    contact = np.array([np.nan if s["contact"] is None else s["contact"] for s in samples], dtype=float)
    return contact, est.by_limb[rig.layout.limbs[0].name]


@pytest.mark.parametrize("seed", [4])
def test_at_rest_with_nothing_touching_the_indicator_reads_none(tmp_path, recordings, seed):
    st = Storage(f"sqlite:///{tmp_path / 'rest.db'}")
    try:
        _contact_model(st, recordings, ["plate20", "plate30", "free"])
        contact, live = _at_rest(st, seed)
        judged = contact[np.isfinite(contact)]
        assert len(judged) >= 0.99 * len(contact), f"{len(contact) - len(judged)} ticks outside: {live.describe()}"
        assert np.mean(judged == 0) >= 0.99 and np.mean(judged >= 1) <= 0.01, (
            f"contact on {int(np.sum(judged >= 1))} of {len(judged)} ticks at rest")

    finally:
        st.close()
