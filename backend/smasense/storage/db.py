"""Engine set-up and the queries the rest of the app uses; no SQL outside this package."""

from __future__ import annotations

import logging
import threading
from datetime import datetime, timezone
from pathlib import Path
from typing import Callable, Iterable, Iterator

import numpy as np
from sqlalchemy import create_engine, event, select
from sqlalchemy.engine import Engine
from sqlalchemy.orm import sessionmaker

from smasense.columns import COLUMNS, Sample
from smasense.errors import ModelNotFound, RunNotFound
from smasense.layout import split_column
from smasense.lifecycle import RUN_ACTIVE, RUN_INITIAL, RunStatus
from smasense.storage import migrate
from smasense.storage.samples import FETCH_ROWS, SampleStore, sample_table, store_for
from smasense.storage.tables import (
    AnnotationRow,
    ModelRow,
    RunRow,
    SupervisorRow,
    ThermalModelRow,
)

log = logging.getLogger(__name__)

ACTIVE_STATUSES = tuple(s.value for s in RUN_ACTIVE)


def thermal_to_dict(row: ThermalModelRow, *, preview: bool = False) -> dict:
    out = {"id": row.id, "created_at": row.created_at.isoformat() + "Z", "a1": row.a1, "a2": row.a2,
           "a3": row.a3, "dt_s": row.dt_s, "rate_hz": 1.0 / row.dt_s, "rmse_C": row.rmse_C,
           "n_pairs": row.n_pairs, "run_ids": row.run_ids, "u_unit": row.u_unit, "input": row.input or "V"}
    extra = dict(row.extra or {})
    fit_preview = extra.pop("preview", None)
    out.update(extra)
    if preview:
        out["preview"] = fit_preview
    return out


def _annotation_dict(row: AnnotationRow) -> dict:
    return {"id": row.id, "run_id": row.run_id, "t": row.t, "t_end": row.t_end, "kind": row.kind, "text": row.text,
            "created_at": row.created_at.isoformat() + "Z"}


def utcnow() -> datetime:
    return datetime.now(timezone.utc).replace(tzinfo=None)


def _sqlite_pragmas(dbapi_conn, _record) -> None:
    cur = dbapi_conn.cursor()
    cur.execute("PRAGMA journal_mode=WAL")
    cur.execute("PRAGMA synchronous=NORMAL")
    cur.execute("PRAGMA foreign_keys=ON")
    cur.execute("PRAGMA busy_timeout=5000")
    cur.close()


def make_engine(url: str) -> Engine:
    if url.startswith("sqlite"):
        path = url.split(":///", 1)[-1]
        if path and path != ":memory:":
            Path(path).parent.mkdir(parents=True, exist_ok=True)
        engine = create_engine(url, connect_args={"check_same_thread": False})
        event.listen(engine, "connect", _sqlite_pragmas)
        return engine
    return create_engine(url, pool_pre_ping=True)




def _own_columns(columns) -> list[str] | None:
    """What a run record stores: None for the one-coil contract, else the columns (``t`` first)."""
    if columns is None or tuple(columns) == COLUMNS:
        return None
    columns = list(columns)
    if not columns or columns[0] != "t" or len(set(columns)) != len(columns):
        raise ValueError(f"a run's columns start with t and are distinct: {columns[:5]}...")
    return columns


def run_to_dict(row: RunRow) -> dict:
    return {
        "id": row.id, "kind": row.kind, "status": row.status,
        "created_at": row.created_at.isoformat() + "Z" if row.created_at else None,
        "started_at": row.started_at.isoformat() + "Z" if row.started_at else None,
        "ended_at": row.ended_at.isoformat() + "Z" if row.ended_at else None,
        "params": row.params or {}, "rig": row.rig or {}, "thermal_model": row.thermal_model,
        "estimator": row.estimator, "units": row.units, "n_samples": row.n_samples,
        "end_reason": row.end_reason, "rig_id": row.rig_id, "columns": list(row.columns or COLUMNS),
        "summary": row.summary,
    }


class Storage:
    """Runs and their samples. Thread-safe: each call opens its own short ORM session."""

    ARRAY_CACHE_SAMPLES = 2_000_000     # ended runs' column arrays kept for analysis (16 B x 14 columns each)

    def __init__(self, url: str) -> None:
        self.url = url
        self.engine = make_engine(url)
        migrate.upgrade(self.engine)
        self._sessions = sessionmaker(self.engine, expire_on_commit=False)
        self._arrays: dict[int, dict] = {}
        self._arrays_lock = threading.Lock()
        self._columns: dict[int, tuple[str, ...] | None] = {}

    def close(self) -> None:
        self.engine.dispose()

    # --- runs ---------------------------------------------------------------------------------
    def create_run(self, kind: str, params: dict, rig: dict, *, status: str = "running",
                   session_id: str | None = None, units: dict | None = None, rig_id: str = "default",
                   columns: tuple[str, ...] | list[str] | None = None, **extra) -> dict:
        """A new run record. ``columns``: a layout's sample columns when they are not the one-coil
        contract's (:data:`COLUMNS`); such a run's samples are stored as blocks."""
        status = RunStatus(status)
        if status not in RUN_INITIAL:
            raise ValueError(f"a run cannot start as {status.value}")
        status = status.value
        now = utcnow()
        with self._sessions.begin() as db:
            row = RunRow(kind=kind, status=status, created_at=now,
                         started_at=now if status == "running" else None,
                         params=params, rig=rig, session_id=session_id, units=units, n_samples=0, rig_id=rig_id,
                         columns=_own_columns(columns), **extra)
            db.add(row)
            db.flush()
            return run_to_dict(row)

    def get_run(self, run_id: int) -> dict:
        with self._sessions() as db:
            row = db.get(RunRow, run_id)
            if row is None:
                raise RunNotFound(f"run {run_id} not found")
            return run_to_dict(row)

    def list_runs(
        self,
        limit: int = 200,
        offset: int = 0,
        rig_id: str | None = None,
        kind: str | None = None,
        status: str | None = None,
        since: datetime | None = None,
        until: datetime | None = None,
    ) -> list[dict]:
        """Newest first; each filter given narrows the list (``since``/``until``: creation time, UTC)."""
        with self._sessions() as db:
            q = select(RunRow)
            if rig_id is not None:
                q = q.where(RunRow.rig_id == rig_id)
            if kind is not None:
                q = q.where(RunRow.kind == kind)
            if status is not None:
                q = q.where(RunRow.status == status)
            if since is not None:
                q = q.where(RunRow.created_at >= since)
            if until is not None:
                q = q.where(RunRow.created_at < until)
            rows = db.scalars(q.order_by(RunRow.id.desc()).limit(limit).offset(offset))
            return [run_to_dict(r) for r in rows]

    def update_run(self, run_id: int, **fields) -> dict:
        with self._sessions.begin() as db:
            row = db.get(RunRow, run_id)
            if row is None:
                raise RunNotFound(f"run {run_id} not found")
            for key, value in fields.items():
                setattr(row, key, value)
            return run_to_dict(row)

    def finish_run(self, run_id: int, status: RunStatus | str, reason: str | None, summary: dict | None = None) -> dict:
        """End a run: its status by the transition table (IllegalTransition if it has already ended),
        and what it measured of itself (``summary``), in one write."""
        with self._sessions.begin() as db:
            row = db.get(RunRow, run_id)
            if row is None:
                raise RunNotFound(f"run {run_id} not found")
            row.status = RunStatus(row.status).check(status).value
            row.end_reason, row.ended_at = reason, utcnow()
            row.n_samples = store_for(row.columns).count(db, run_id)
            if summary is not None:
                row.summary = summary
            out = run_to_dict(row)
        with self._arrays_lock:
            self._arrays.pop(run_id, None)
        return out

    def mark_interrupted(self, rig_id: str = "default") -> list[int]:
        """This rig's runs left active by a server that died: ``interrupted``, keeping every sample
        written. Other rigs sharing the database are not touched."""
        with self._sessions.begin() as db:
            rows = list(db.scalars(select(RunRow).where(RunRow.status.in_(ACTIVE_STATUSES), RunRow.rig_id == rig_id)))
            for row in rows:
                row.status = RunStatus(row.status).check(RunStatus.INTERRUPTED).value
                row.end_reason = "server stopped before the run finished"
                row.ended_at = row.ended_at or utcnow()
                row.n_samples = store_for(row.columns).count(db, row.id)
            return [r.id for r in rows]

    def import_run(self, kind: str, params: dict, rows: list[Sample], *, units: dict | None = None,
                   rig: dict | None = None, columns: tuple[str, ...] | list[str] | None = None,
                   progress: Callable[[int, int], None] | None = None) -> dict:
        """A finished run with all its samples, in one transaction: all or nothing. ``columns`` as
        :meth:`create_run`; ``progress(rows_written, rows)`` after each batch."""
        names = list(columns) if columns is not None else list(COLUMNS)
        return self.import_table(kind, params, names, sample_table(rows, names), units=units, rig=rig,
                                 columns=columns, progress=progress)

    def import_table(self, kind: str, params: dict, names: list[str], data: np.ndarray, *, units: dict | None = None,
                     rig: dict | None = None, columns: tuple[str, ...] | list[str] | None = None,
                     progress: Callable[[int, int], None] | None = None) -> dict:
        """:meth:`import_run` from a table: ``data[k, j]`` is row k's ``names[j]`` (NaN: empty), the
        form an import parsed in a worker process comes back in (no row of Python objects per sample)."""
        now = utcnow()
        own = _own_columns(columns)
        n = int(data.shape[0])
        with self._sessions.begin() as db:
            row = RunRow(kind=kind, status="completed", created_at=now, started_at=now, ended_at=now, rig_id="import",
                         params=params, rig=rig or {"kind": "import"}, units=units, n_samples=n,
                         end_reason="imported", columns=own)
            db.add(row)
            db.flush()
            store_for(own).insert_table(db.connection(), row.id, names, data, progress)
            return run_to_dict(row)

    # --- thermal models -------------------------------------------------------------------------
    def add_thermal_model(self, *, a1, a2, a3, dt_s, rmse_C, n_pairs, run_ids, u_unit="V", input="V",
                          extra=None) -> dict:
        with self._sessions.begin() as db:
            row = ThermalModelRow(created_at=utcnow(), a1=a1, a2=a2, a3=a3, dt_s=dt_s, rmse_C=rmse_C,
                                  n_pairs=n_pairs, run_ids=list(run_ids), u_unit=u_unit, input=input, extra=extra or {})
            db.add(row)
            db.flush()
            return thermal_to_dict(row, preview=True)

    def get_thermal_model(self, model_id: int, *, preview: bool = True) -> dict:
        with self._sessions() as db:
            row = db.get(ThermalModelRow, model_id)
            if row is None:
                raise ModelNotFound(f"thermal model {model_id} not found")
            return thermal_to_dict(row, preview=preview)

    def list_thermal_models(self) -> list[dict]:
        with self._sessions() as db:
            return [thermal_to_dict(r) for r in db.scalars(select(ThermalModelRow).order_by(ThermalModelRow.id.desc()))]

    def latest_thermal_model(self) -> dict | None:
        models = self.list_thermal_models()
        return models[0] if models else None

    def set_supervisor(self, rig_id: str, thermal_model_id: int | None, T_max: float | None = None,
                       gamma: float | None = None, lead_s: float = 0.0, guard: str = "thermocouple") -> dict | None:
        """Store (or, with ``thermal_model_id=None``, remove) ``rig_id``'s active supervisor."""
        with self._sessions.begin() as db:
            row = db.get(SupervisorRow, rig_id)
            if thermal_model_id is None:
                if row is not None:
                    db.delete(row)
                return None
            if db.get(ThermalModelRow, thermal_model_id) is None:
                raise ModelNotFound(f"thermal model {thermal_model_id} not found")
            if T_max is None or gamma is None:
                raise ValueError("an active supervisor needs its T_max and gamma")
            if row is None:
                row = SupervisorRow(rig_id=rig_id)
                db.add(row)
            row.thermal_model_id, row.T_max, row.gamma, row.lead_s = thermal_model_id, T_max, gamma, lead_s
            row.guard = guard
            row.activated_at = utcnow()
            return {
                "rig_id": rig_id,
                "thermal_model_id": thermal_model_id,
                "T_max": T_max,
                "gamma": gamma,
                "lead_s": lead_s,
                "guard": guard,
            }

    def get_supervisor(self, rig_id: str) -> dict | None:
        with self._sessions() as db:
            row = db.get(SupervisorRow, rig_id)
            if row is None:
                return None
            return {"rig_id": rig_id, "thermal_model_id": row.thermal_model_id, "T_max": row.T_max, "gamma": row.gamma,
                    "lead_s": row.lead_s or 0.0, "guard": row.guard or "thermocouple"}

    # --- annotations ------------------------------------------------------------------------------
    def add_annotations(self, run_id: int, items: list[dict]) -> list[dict]:
        """Store notes or markers ``{"t", "t_end"?, "kind", "text"}`` on run ``run_id`` (RunNotFound if none)."""
        with self._sessions.begin() as db:
            if db.get(RunRow, run_id) is None:
                raise RunNotFound(f"run {run_id} not found")
            rows = [AnnotationRow(run_id=run_id, t=float(a["t"]), t_end=a.get("t_end"), kind=a["kind"], text=a["text"],
                                  created_at=utcnow()) for a in items]
            db.add_all(rows)
            db.flush()
            return [_annotation_dict(r) for r in rows]

    def list_annotations(self, run_id: int) -> list[dict]:
        self.get_run(run_id)                          # RunNotFound
        with self._sessions() as db:
            q = select(AnnotationRow).where(AnnotationRow.run_id == run_id).order_by(AnnotationRow.t, AnnotationRow.id)
            return [_annotation_dict(r) for r in db.scalars(q)]

    # --- estimator models -----------------------------------------------------------------------
    @staticmethod
    def _model_dict(row: ModelRow, full: bool) -> dict:
        doc = dict(row.document)
        doc["id"] = row.id
        out = {"id": row.id, "kind": row.kind, "created_at": row.created_at.isoformat() + "Z", "active": row.active,
               "inputs": doc["inputs"], "target": doc["target"], "degree": doc.get("degree"),
               "family": doc.get("family") or "poly",
               "regimes": [r["name"] for r in doc.get("regimes") or []], "training": doc["training"],
               "validation": {k: v for k, v in doc["validation"].items() if full or k != "per_fold"},
               "classifier": doc.get("classifier")}
        if full:
            out["document"] = doc
            out["extra"] = row.extra or {}
        return out

    def add_model(self, kind: str, document: dict, extra: dict | None = None) -> dict:
        """Store a model document and its extras (previews for the page) in one transaction."""
        with self._sessions.begin() as db:
            row = ModelRow(created_at=utcnow(), kind=kind, document=document, active=False, extra=extra or {})
            db.add(row)
            db.flush()
            return self._model_dict(row, True)

    def get_model(self, model_id: int) -> dict:
        with self._sessions() as db:
            row = db.get(ModelRow, model_id)
            if row is None:
                raise ModelNotFound(f"model {model_id} not found")
            return self._model_dict(row, True)

    def list_models(self) -> list[dict]:
        with self._sessions() as db:
            return [self._model_dict(r, False) for r in db.scalars(select(ModelRow).order_by(ModelRow.id.desc()))]

    def update_model(self, model_id: int, *, document: dict | None = None, extra: dict | None = None) -> None:
        """Replace a model's document and/or merge into its extras, in one transaction."""
        with self._sessions.begin() as db:
            row = db.get(ModelRow, model_id)
            if row is None:
                raise ModelNotFound(f"model {model_id} not found")
            if document is not None:
                row.document = {k: v for k, v in document.items() if k != "id"}
            if extra is not None:
                row.extra = {**(row.extra or {}), **extra}

    def activate_model(self, model_id: int) -> dict:
        """Make this model the active one of its kind for its target's limb: one no_contact and one
        contact_force per limb (a bare target, ``F_ext``, is the one-coil rig's single limb)."""
        with self._sessions.begin() as db:
            row = db.get(ModelRow, model_id)
            if row is None:
                raise ModelNotFound(f"model {model_id} not found")
            owner = split_column(row.document["target"])[1]
            for other in db.scalars(select(ModelRow).where(ModelRow.kind == row.kind, ModelRow.active.is_(True))):
                if split_column(other.document["target"])[1] == owner:
                    other.active = False
            row.active = True
        return self.get_model(model_id)

    def active_models(self) -> dict[str, dict]:
        """The one-coil rig's active models by kind (those with a bare target)."""
        return {d["kind"]: d for d in self.active_model_documents() if split_column(d["target"])[1] is None}

    def active_model_documents(self) -> list[dict]:
        """Every active model's document (on a rig with several limbs, one per kind and limb)."""
        with self._sessions() as db:
            rows = db.scalars(select(ModelRow).where(ModelRow.active.is_(True)).order_by(ModelRow.id))
            return [self._model_dict(r, True)["document"] | {"kind": r.kind} for r in rows]

    # --- samples ------------------------------------------------------------------------------
    def insert_samples(self, rows: Iterable[tuple[int, int, Sample]]) -> int:
        """Insert ``(run_id, idx, sample)`` rows in one transaction, each run's in index order (a run with its
        own columns gets them as one block per call: consecutive ``idx``, as the recorder writes them)."""
        by_run: dict[int, list[tuple[int, Sample]]] = {}
        for run_id, idx, s in rows:
            by_run.setdefault(run_id, []).append((idx, s))
        if not by_run:
            return 0
        stores = {run_id: self.store(run_id) for run_id in by_run}         # RunNotFound before anything is written
        with self.engine.begin() as conn:
            for run_id, items in by_run.items():
                items.sort(key=lambda item: item[0])
                stores[run_id].insert(conn, run_id, items)
        return sum(len(items) for items in by_run.values())

    def store(self, run_id: int) -> SampleStore:
        """The run's samples' store (:mod:`smasense.storage.samples`), by the columns its record keeps."""
        return store_for(self.columns_of(run_id))

    def columns_of(self, run_id: int) -> tuple[str, ...] | None:
        """A run's own sample columns, or None for the one-coil contract (kept: they never change)."""
        if run_id not in self._columns:
            with self._sessions() as db:
                row = db.get(RunRow, run_id)
                if row is None:
                    raise RunNotFound(f"run {run_id} not found")
                self._columns[run_id] = tuple(row.columns) if row.columns else None
        return self._columns[run_id]

    def count_samples(self, run_id: int) -> int:
        with self.engine.connect() as conn:
            return self.store(run_id).count(conn, run_id)

    def iter_samples(self, run_id: int, chunk: int = FETCH_ROWS) -> Iterator[Sample]:
        return self.store(run_id).iter(self.engine, run_id, chunk)

    def samples(self, run_id: int) -> list[Sample]:
        return list(self.iter_samples(run_id))

    def sample_arrays(self, run_id: int) -> dict[str, np.ndarray]:
        """A run's samples as one float array per column (NaN for missing), in time order.

        The one rows-to-arrays path for analysis. Runs that have ended never change, so their
        arrays are kept (up to ``ARRAY_CACHE_SAMPLES`` samples in all); a running run is read afresh.
        """
        cached = self._arrays.get(run_id)
        if cached is not None:
            return cached
        final = self.get_run(run_id)["status"] not in ACTIVE_STATUSES
        store = self.store(run_id)
        a = store.array(self.engine, run_id)
        a.setflags(write=False)               # shared by every caller of a cached run
        arrays = {c: a[:, j] for j, c in enumerate(store.columns)}
        if final:
            self._keep(run_id, arrays, len(a))
        return arrays

    def _keep(self, run_id: int, arrays: dict, n: int) -> None:
        with self._arrays_lock:
            while self._arrays and sum(len(v["t"]) for v in self._arrays.values()) + n > self.ARRAY_CACHE_SAMPLES:
                self._arrays.pop(next(iter(self._arrays)))
            self._arrays[run_id] = arrays
