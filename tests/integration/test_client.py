"""smasense.client against the app in this process (FastAPI's TestClient is an httpx.Client): the
example notebook end to end, DataFrames over Parquet, a downloaded model evaluated offline as the
live loop evaluated it, the progress bar, errors and the token."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from fastapi.testclient import TestClient
from mcap.reader import make_reader

from smasense.api import create_app
from smasense.client import Client, ServerError, load_model
from smasense.config import Settings
from smasense.estimation.live_estimator import withheld_rows
from tests.waiting import wait_for

ROOT = Path(__file__).resolve().parents[2]
TOKEN = "bench-token-123"


def load_example():
    spec = importlib.util.spec_from_file_location("babbling_to_model", ROOT / "examples" / "babbling_to_model.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def lab(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("client")
    settings = Settings(db_url=f"sqlite:///{tmp / 'lab.db'}", rate_hz=20.0, sim_speed=100.0, api_token=TOKEN)
    with TestClient(create_app(settings)) as http:
        client = Client("http://testserver", token=TOKEN, http=http, progress=False)
        client_poll = 0.1
        yield {"client": client, "http": http, "tmp": tmp, "poll": client_poll}


@pytest.fixture(scope="module")
def example(lab):
    """The examples/ notebook, run as it is, with shorter experiments."""
    return load_example().main(lab["client"], babbling_s=240.0, calibration_hold_s=12.0, out_dir=lab["tmp"])


def test_the_example_goes_from_babbling_to_an_evaluated_model(example):
    assert example["calibration"].status == "completed" and example["run"].status == "completed"
    assert 0.9 < example["thermal"]["a1"] < 1.0
    df = example["samples"]
    n = len(example["run"].columns)               # the run's columns, then the example's offline estimates
    assert list(df.columns[:n]) == example["run"].columns and "T_wire" in example["run"].columns
    assert len(df) == example["run"].n_samples == 240 * 20 + 1
    assert example["path"].is_file() and json.loads(example["path"].read_text())["format"] == "smasense-model/1"
    assert (df["F_ext"] > 0.02).any() and df["F_hat_offline"].notna().mean() > 0.9
    assert df["contact_offline"].isin([0, 1, 2]).all()


def test_a_downloaded_model_predicts_offline_what_the_live_loop_computed(lab, example):
    """Offline: the array path on a DataFrame. Live: the loop's tick-by-tick scalar path. Same numbers."""
    c = lab["client"]
    c.activate_model(example["model"]["id"])
    run = c.start("babbling", T_max=110.0, duration_s=60.0, hold_s=15.0, plate_mm=20.0, seed=5).wait()
    df = run.samples()
    model = load_model(example["path"])
    offline, live = model.predict(df), df["F_hat"]
    assert live.notna().sum() > 1000
    np.testing.assert_allclose(offline.to_numpy(), live.to_numpy(), rtol=0, atol=1e-9, equal_nan=True)
    assert model.classify(df).astype("float").equals(df["contact"].astype("float").rename("contact"))
    # where the loop withheld its estimate (a thermal input outside the model's training rows, by the model
    # file's own ranges) the extrapolation is there when asked for, and the same everywhere else
    raw = model.predict(df, outside_training="predict")
    outside = withheld_rows(model.document, {c: df[c].to_numpy(dtype=float) for c in model.needs})
    np.testing.assert_array_equal(live.isna().to_numpy() & raw.notna().to_numpy(), outside & raw.notna().to_numpy())
    np.testing.assert_allclose(raw[live.notna()].to_numpy(), live[live.notna()].to_numpy(), rtol=0, atol=1e-9)


def test_runs_and_windows_as_dataframes(lab, example):
    c = lab["client"]
    runs = c.runs(kind="babbling")
    assert set(runs["kind"]) == {"babbling"} and example["run"].id in runs.index
    assert isinstance(runs.loc[example["run"].id, "created_at"], pd.Timestamp)
    assert set(c.runs(kind="thermal_calibration").index) == {example["calibration"].id}
    run = c.run(example["run"].id)
    window = run.samples(t0=10.0, t1=20.0)
    assert window["t"].between(10.0, 20.0).all() and len(window) == 201
    assert len(run.samples(max_points=100)) <= 100
    notes = run.annotations()
    assert {"run_start", "setpoint", "contact", "run_end"} <= set(notes["kind"]) and notes["t"].is_monotonic_increasing
    mcap = run.export(lab["tmp"] / "run.mcap")
    n = sum(1 for _, ch, _ in make_reader(open(mcap, "rb")).iter_messages() if ch.topic == "/smasense/samples")
    assert n == run.n_samples
    models = c.models()
    assert example["model"]["id"] in models.index and models.loc[example["model"]["id"], "kind"] == "contact_force"


def test_errors_come_back_with_the_servers_detail(lab):
    c = lab["client"]
    with pytest.raises(ServerError) as err:
        c.fit_model("contact_force", [999_999], inputs=["T", "R", "theta"])
    assert err.value.status_code in (404, 422) and "999999" in str(err.value)
    anonymous = Client("http://testserver", http=lab["http"])
    assert anonymous.health()                                 # reading needs no token
    with pytest.raises(ServerError) as err:
        anonymous.start("babbling", duration_s=5.0)
    assert err.value.status_code == 401
    with pytest.raises(KeyError, match="'theta'"):
        load_model(next(lab["tmp"].glob("contact_model_*.json"))).predict(pd.DataFrame({"T": [30.0], "R": [1.8]}))
    not_a_model = lab["tmp"] / "x.json"
    not_a_model.write_text('{"format": "something-else"}')
    with pytest.raises(ValueError, match="not a smasense-model/1"):
        load_model(not_a_model)


def test_wait_shows_a_progress_bar_in_run_time(lab, capsys):
    job = lab["client"].start("babbling", T_max=100.0, duration_s=20.0, hold_s=10.0)
    job.poll_s = lab["poll"]
    run = job.wait(progress=True, timeout_s=120)
    err = capsys.readouterr().err
    assert (
        run.status == "completed"
        and f"run {run.id} (babbling)" in err
        and "100%" in err
        and "20/20 s of run time" in err
    )


def test_on_the_pair_the_client_speaks_the_layouts_column_names(tmp_path):
    settings = Settings(db_url=f"sqlite:///{tmp_path / 'pair.db'}", rig="sim:pair", rate_hz=20.0, sim_speed=40.0)
    with TestClient(create_app(settings)) as http:
        c = Client("http://testserver", http=http, progress=False)
        job = c.start("manual")
        c.post("/api/rig/output", {"voltage": {"fwd": 2.0}})
        wait_for(lambda: c.run(job.id).n_samples >= 200, "200 samples of the manual run", timeout_s=30, poll_s=0.05)
        run = job.stop()
        df = c.run(run.id).samples()
    assert {"T.fwd", "T.rev", "R.fwd", "theta", "F_ext"} <= set(df.columns) and "T" not in df.columns
    assert df["V.fwd"].max() > 1.5 and df["V.rev"].max() < 0.5
