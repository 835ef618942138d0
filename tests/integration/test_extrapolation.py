"""Cross-validation that says when it extrapolates: a run that starts cold, through REST.

The run warms the limb from ambient, then babbles. With contiguous folds the first fold holds the
warm-up: its temperatures lie below everything the other two folds trained on, and a cubic in T is
evaluated outside its data there. The answer must say so: that fold marked, its rows outside per
input, and the error without them, beside the headline over every row.
"""

import pytest
from fastapi.testclient import TestClient

from smasense.api.app import create_app
from smasense.columns import sample_columns
from smasense.config import Settings
from smasense.control.babbling import BabblingParams
from smasense.control.batch import simulate_babbling
from smasense.datasets.exports import csv_lines
from tests.waiting import job_result


@pytest.fixture(scope="module")
def cold_run(tmp_path_factory):
    samples, _ = simulate_babbling(BabblingParams(T_max=130.0, duration_s=600.0, hold_s=30.0, seed=3), seed=3)
    db = tmp_path_factory.mktemp("x") / "x.db"
    with TestClient(create_app(Settings(db_url=f"sqlite:///{db}", rate_hz=20.0))) as c:
        r = c.post("/api/datasets", files={"file": ("cold.csv", "".join(csv_lines(samples)).encode())})
        assert r.status_code == 201, r.text
        yield c, r.json()["id"], sample_columns(samples)


def test_the_fold_tested_below_its_training_temperatures_is_marked(cold_run):
    c, rid, cols = cold_run
    import numpy as np

    T = cols["T"][np.isfinite(cols["T"]) & np.isfinite(cols["theta"])]     # the rows a fit uses
    assert T[:20].max() < 40 and T[len(T) // 3:].min() > 45, "the run starts cold and stays warm"
    r = c.post("/api/analysis/families", json={"kind": "no_contact", "target": "theta", "inputs": ["T"],
                                                "run_ids": [rid], "families": ["poly"]})
    job = job_result(c, r)
    assert job["status"] == "completed", job
    (poly,) = job["result"]["families"]
    ext = poly["extrapolation"]
    # each contiguous fold's rows beyond the range of the other two folds' rows, counted here: the folds marked
    # are those with 1 % or more (the rule's share). The warm-up's fold is one (since the camera's outliers
    # were cut to the recordings' rate, 2026-12-25, this seed's second fold is too: 66 of its 4000 rows, a
    # little above the rest of the run's temperatures)
    bounds = np.cumsum([0] + [f["n_test"] for f in ext["per_fold"]])
    counted = []
    for k, f in enumerate(ext["per_fold"]):
        test = T[bounds[k]:bounds[k + 1]]
        train = np.concatenate([T[:bounds[k]], T[bounds[k + 1]:]])
        counted.append(int(((test < train.min()) | (test > train.max())).sum()))
        assert f["n_outside"] == counted[-1] and f["outside"] == {"T": counted[-1]}, (k, f)
    assert ext["folds"] == [k for k, n in enumerate(counted) if n >= 0.01 * (bounds[k + 1] - bounds[k])], ext
    first = ext["per_fold"][0]
    assert 0 in ext["folds"] and first["extrapolates"]
    # the first fold's rows outside the temperatures the later folds saw: mostly the warm-up, colder
    # than anything after it (a few hundred rows)
    test, train = T[:first["n_test"]], T[first["n_test"]:]
    warm_up = int((test < train.min()).sum())
    assert warm_up > 0.05 * first["n_test"] and warm_up > 0.5 * first["n_outside"]
    assert not ext["per_fold"][2]["extrapolates"]
    # the headline is over every row; without the rows outside, the first fold's error falls
    assert poly["mae"] == pytest.approx(sum(poly["per_fold"]) / 3, rel=0.01)
    assert first["mae_inside"] < 0.5 * poly["per_fold"][0]
    assert ext["mae_inside"] < poly["mae"] and ext["n_outside"] == sum(counted)


def test_a_stored_model_and_its_threshold_say_so_too(cold_run):
    c, rid, _ = cold_run
    m = c.post("/api/models", json={"kind": "no_contact", "target": "theta", "inputs": ["T"], "run_ids": [rid],
                                    "degree": 3})
    assert m.status_code == 201, m.text
    v = m.json()["validation"]
    marked = v["extrapolation"]["folds"]
    assert 0 in marked and 2 not in marked and v["per_fold"][0]["n_outside"] > 0   # as the comparison's folds
    assert c.get(f"/api/models/{m.json()['id']}").json()["validation"]["extrapolation"]["folds"] == marked
    shuffled = c.post("/api/models", json={"kind": "no_contact", "target": "theta", "inputs": ["T"],
                                           "run_ids": [rid], "degree": 3, "shuffle": True}).json()
    assert shuffled["validation"]["extrapolation"]["folds"] == [], "shuffled folds share the warm-up"
