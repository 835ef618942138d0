"""A notebook client for a smasense server, over its REST API (docs/contracts.md), with pandas.

::

    from smasense.client import Client, load_model

    lab = Client("http://127.0.0.1:8000")              # token="..." when SMASENSE_API_TOKEN is set
    run = lab.start("babbling", T_max=100, duration_s=600, plate_mm=20).wait()   # a progress bar
    df = run.samples()                                   # a DataFrame, sent as Parquet
    model = lab.fit_model("contact_force", [run.id], inputs=["T", "R", "theta"])
    path = lab.download_model(model["id"], "contact.json")
    load_model(path).predict(df)                         # no server needed

Column names are the run's: bare on a one-coil rig, ``<column>.<name>`` on a rig with several
(``T.limb0_fwd``). Errors from the server raise :class:`ServerError` with its status and detail.
The client takes any ``httpx.Client`` (``http=``), e.g. FastAPI's ``TestClient`` on an app in
the same process; then ``url`` is the base its requests go to (``"http://testserver"``).
"""

from __future__ import annotations

import io
import json
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import httpx
import numpy as np

if TYPE_CHECKING:
    import pandas as pd

ENDED = ("completed", "stopped", "aborted", "interrupted", "failed")


class ServerError(RuntimeError):
    """The server refused a request: its HTTP status and what it said."""

    def __init__(self, status_code: int, detail: Any, method: str, path: str) -> None:
        self.status_code, self.detail = status_code, detail
        super().__init__(f"{method} {path}: {status_code} {detail}")


def _progress_shown(progress: bool | None) -> bool:
    """Shown when asked, or by default on a terminal or in a notebook; never when ``progress=False``."""
    if progress is not None:
        return progress
    return sys.stderr.isatty() or "ipykernel" in sys.modules


class Client:
    def __init__(self, url: str = "http://127.0.0.1:8000", token: str | None = None, *,
                 http: httpx.Client | None = None, timeout_s: float = 120.0, progress: bool | None = None) -> None:
        self.url = url.rstrip("/")
        self._http = http or httpx.Client(timeout=timeout_s)
        self._own_http = http is None
        self._headers = {"Authorization": f"Bearer {token}"} if token else {}
        self.progress = progress

    def close(self) -> None:
        if self._own_http:
            self._http.close()

    def __enter__(self) -> "Client":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # --- the wire -------------------------------------------------------------------------------
    def request(self, method: str, path: str, **kw) -> httpx.Response:
        r = self._http.request(method, self.url + path, headers=self._headers, **kw)
        if r.status_code >= 400:
            try:
                detail = r.json().get("detail", r.text)
            except ValueError:
                detail = r.text
            raise ServerError(r.status_code, detail, method, path)
        return r

    def get(self, path: str, **params) -> Any:
        return self.request("GET", path, params={k: v for k, v in params.items() if v is not None}).json()

    def post(self, path: str, body: dict | None = None) -> Any:
        return self.request("POST", path, json=body or {}).json()

    # --- the rig and its runs -------------------------------------------------------------------
    def health(self) -> dict:
        return self.get("/api/health")

    def rig(self) -> dict:
        return self.get("/api/rig")

    def runs(self, **filters) -> "pd.DataFrame":
        """Runs as a DataFrame indexed by id, newest first. Filters as ``GET /api/runs``: ``kind``,
        ``status``, ``rig_id``, ``since``, ``until`` (datetimes or ISO text), ``limit``, ``offset``."""
        import pandas as pd

        params = {k: (v.isoformat() if hasattr(v, "isoformat") else v) for k, v in filters.items()}
        records = self.get("/api/runs", **params)
        cols = [
            "id",
            "kind",
            "status",
            "created_at",
            "started_at",
            "ended_at",
            "n_samples",
            "end_reason",
            "rig_id",
            "params",
        ]
        df = pd.DataFrame([{c: r.get(c) for c in cols} for r in records], columns=cols)
        for c in ("created_at", "started_at", "ended_at"):
            df[c] = pd.to_datetime(df[c], utc=True, format="ISO8601")
        return df.set_index("id")

    def run(self, run_id: int) -> "Run":
        return Run(self, self.get(f"/api/runs/{int(run_id)}"))

    def start(self, kind: str, **params) -> "Job":
        """Start a run (``POST /api/runs``): ``kind`` babbling, thermal_calibration, manual, ...,
        with its parameters by name (docs/contracts.md); returns the :class:`Job` to wait on."""
        return Job(self, self.post("/api/runs", {"kind": kind, "params": params}))

    # --- the thermal model and the supervisor --------------------------------------------------
    def fit_thermal(self, run_ids: list[int], input: str = "V", **options) -> dict:
        """Fit ``T[k+1] = a1 T[k] + a2 u[k] + a3`` on thermal calibration runs (``POST /api/thermal-models``)."""
        return self.post("/api/thermal-models", {"run_ids": list(run_ids), "input": input, **options})

    def activate_supervisor(self, thermal_model_id: int, T_max: float, **options) -> dict:
        """Make a thermal model the loop's supervisor at ``T_max`` degC (``gamma``, ``lead_s``, ``actuator``)."""
        return self.post(f"/api/thermal-models/{int(thermal_model_id)}/activate", {"T_max": T_max, **options})

    # --- models ---------------------------------------------------------------------------------
    def fit_model(self, kind: str, run_ids: list[int], inputs: list[str] | None = None, **options) -> dict:
        """Fit an estimator (``POST /api/models``): ``kind`` no_contact, contact_force or pose, and
        any of its options (``degree``, ``folds``, ``family``, ``T_max``, ``target``, ...). Returns
        the model with its cross-validation (``validation``)."""
        body = {"kind": kind, "run_ids": list(run_ids), **options}
        if inputs is not None:
            body["inputs"] = list(inputs)
        return self.post("/api/models", body)

    def calibrate_threshold(self, model_id: int, **options) -> dict:
        """Contact thresholds for a contact_force model (``objective``, ``contact_floor_N``, ...)."""
        return self.post(f"/api/models/{int(model_id)}/threshold", options)

    def activate_model(self, model_id: int) -> dict:
        return self.post(f"/api/models/{int(model_id)}/activate")

    def models(self) -> "pd.DataFrame":
        import pandas as pd

        records = self.get("/api/models")
        cols = ["id", "kind", "family", "target", "inputs", "active", "created_at", "validation"]
        return pd.DataFrame([{c: r.get(c) for c in cols} for r in records], columns=cols).set_index("id")

    def download_model(self, model_id: int, path: str | Path, format: str = "json") -> Path:
        """Save a model file: ``json`` (smasense-model/1, for :func:`load_model`), ``c`` or ``py``."""
        r = self.request("GET", f"/api/models/{int(model_id)}/download", params={"format": format})
        path = Path(path)
        path.write_bytes(r.content)
        return path


@dataclass
class Run:
    """One run: its record (``run.record``; ``run.id``, ``run.status``, ``run.params``, ...) and its data."""

    client: Client
    record: dict

    def __getattr__(self, name: str) -> Any:
        try:
            return self.__dict__["record"][name]
        except KeyError:
            raise AttributeError(name) from None

    def __repr__(self) -> str:
        r = self.record
        return f"Run(id={r['id']}, kind={r['kind']!r}, status={r['status']!r}, n_samples={r['n_samples']})"

    def refresh(self) -> "Run":
        self.record = self.client.get(f"/api/runs/{self.record['id']}")
        return self

    def samples(
        self, t0: float | None = None, t1: float | None = None, max_points: int | None = None
    ) -> "pd.DataFrame":
        """The run's samples as a DataFrame (sent as Parquet); ``t0``/``t1`` a window in run time, s;
        ``max_points`` min/max per time bucket (peaks survive)."""
        import pandas as pd

        r = self.client.request("GET", f"/api/runs/{self.record['id']}/samples",
                                params={k: v for k, v in {"format": "parquet", "t0": t0, "t1": t1,
                                                          "max_points": max_points}.items() if v is not None})
        return pd.read_parquet(io.BytesIO(r.content))

    def annotations(self) -> "pd.DataFrame":
        import pandas as pd

        items = self.client.get(f"/api/runs/{self.record['id']}/annotations")
        return pd.DataFrame(items, columns=["id", "t", "t_end", "kind", "text"] if not items else None)

    def export(self, path: str | Path, format: str | None = None) -> Path:
        """Download the run as csv, parquet, mcap or mat (by default from the path's suffix)."""
        path = Path(path)
        fmt = format or path.suffix.lstrip(".")
        r = self.client.request("GET", f"/api/runs/{self.record['id']}/samples", params={"format": fmt})
        path.write_bytes(r.content)
        return path

    def stop(self) -> "Run":
        self.record = self.client.post(f"/api/runs/{self.record['id']}/stop")
        return self


@dataclass
class Job:
    """A started run, to wait on."""

    client: Client
    record: dict
    poll_s: float = field(default=0.5)

    @property
    def id(self) -> int:
        return self.record["id"]

    def wait(self, timeout_s: float | None = None, progress: bool | None = None) -> Run:
        """Poll the run until it ends (whatever the way: check ``run.status``) and return it. A
        progress bar (tqdm, in run time against ``duration_s`` when the run has one) is shown on a
        terminal or in a notebook, unless ``progress=False`` (or the client's ``progress``).
        Raises ``TimeoutError`` after ``timeout_s`` of wall time; the run keeps going."""
        from tqdm.auto import tqdm

        shown = _progress_shown(progress if progress is not None else self.client.progress)
        total = (self.record.get("params") or {}).get("duration_s")
        deadline = None if timeout_s is None else time.monotonic() + timeout_s
        with tqdm(
            total=total,
            unit="s",
            desc=f"run {self.id} ({self.record['kind']})",
            disable=not shown,
            bar_format=(
                "{desc}: {percentage:3.0f}%|{bar}| {n:.0f}/{total:.0f} s of run time [{elapsed}<{remaining}]"
                if total
                else "{desc}: {n:.0f} s of run time [{elapsed}]"
            ),
        ) as bar:
            while True:
                record = self.client.get(f"/api/runs/{self.id}")
                elapsed = record.get("elapsed_s")
                if elapsed is not None and elapsed > bar.n:
                    bar.update(min(elapsed, total or elapsed) - bar.n)
                if record["status"] in ENDED:
                    if total and record["status"] == "completed":
                        bar.update(max(0.0, total - bar.n))
                    self.record = record
                    return Run(self.client, record)
                if deadline is not None and time.monotonic() > deadline:
                    raise TimeoutError(f"run {self.id} still {record['status']} after {timeout_s} s")
                time.sleep(self.poll_s)

    def stop(self) -> Run:
        return Run(self.client, self.client.post(f"/api/runs/{self.id}/stop"))


class Model:
    """A downloaded ``smasense-model/1`` file, evaluated with the server's own evaluator."""

    def __init__(self, document: dict) -> None:
        from smasense.estimation.evaluator import Evaluator

        self.document = document
        self._evaluator = Evaluator(document)
        spec = self._evaluator.spec
        self.needs = list(dict.fromkeys(list(document["inputs"]) + ([spec.driver] if spec else [])))

    @property
    def target(self) -> str:
        return self.document["target"]

    def __repr__(self) -> str:
        d = self.document
        return f"Model(id={d.get('id')}, kind={d['kind']!r}, target={d['target']!r}, inputs={d['inputs']})"

    def predict(self, df: "pd.DataFrame", *, outside_training: str = "withhold") -> "pd.Series":
        """The model's estimate for each row of ``df`` (rows in time order: history families carry
        state from row to row), NaN where an input is missing; a Series named ``<target>_hat``. As the live
        loop does, a contact model gives NaN where a thermal input lies outside what it was trained on
        (docs/contracts.md); ``outside_training="predict"`` gives its extrapolation there instead."""
        import pandas as pd

        from smasense.estimation.live_estimator import withheld_rows

        if outside_training not in ("withhold", "predict"):
            raise ValueError(f"outside_training is 'withhold' or 'predict', not {outside_training!r}")
        missing = [c for c in self.needs if c not in df.columns]
        if missing:
            raise KeyError(f"the DataFrame has no column {', '.join(map(repr, missing))} "
                           f"(this model reads {', '.join(self.needs)})")
        columns = {c: pd.to_numeric(df[c], errors="coerce").to_numpy(dtype=float) for c in self.needs}
        values = self._evaluator.series(columns)
        if outside_training == "withhold":
            values = np.where(withheld_rows(self.document, columns), np.nan, values)
        return pd.Series(values, index=df.index, name=f"{self.target}_hat")

    def classify(self, df: "pd.DataFrame") -> "pd.Series":
        """Contact levels (0 none, 1 contact, 2 high) row by row, as the live loop computes them from
        the estimate with the model's calibrated thresholds and release options; <NA> where the
        estimate is missing. A calibrated contact_force model only."""
        import pandas as pd

        from smasense.estimation.threshold import classifier_of

        classifier = classifier_of(self.document)
        if classifier is None:
            raise ValueError("this model has no calibrated threshold (POST /api/models/{id}/threshold)")
        levels = [classifier.update(None if np.isnan(f) else float(f)) for f in self.predict(df).to_numpy()]
        return pd.Series(pd.array(levels, dtype="Int64"), index=df.index, name="contact")


def load_model(path: str | Path) -> Model:
    """A model file downloaded with ``format=json`` (:meth:`Client.download_model`)."""
    document = json.loads(Path(path).read_text())
    if document.get("format") != "smasense-model/1":
        raise ValueError(f"{path} is not a smasense-model/1 file (its format: {document.get('format')!r})")
    return Model(document)
