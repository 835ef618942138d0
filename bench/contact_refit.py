"""Refit a bench's contact model offline, on the runs `bench/contact_at_rest.py` stored, with the thermocouple
as read or lead-compensated (issue 47, part 1: do the reflex's false crossings come from the junction's lag?).

    .venv/bin/python bench/contact_refit.py [--tau-s 2.6] [--filter-s 0.5] DB [DB ...]

Each DB is a bench server's database (`/tmp/contact-at-rest-*/db.sqlite`: run 2 the free run, 3-6 the plate
campaign, 7 the 30-minute babbling). Its runs are copied (t, T, R, theta, F_ext, V, i) into a scratch
database, with T replaced, for the second variant, by ``(1 + tau s) / (1 + tau_f s)`` of T (the junction's
first-order lag undone, low-passed against the 0.25-degC steps), and the product's fit and threshold are run
on runs 2-6 (`Registry.fit`, `calibrate_threshold` with the F1 objective and the no-contact floor). On run 7:
the ticks whose estimate is over both the threshold and 0.05 N (the reflex's limit in the bench), and those
ticks grouped into firings 10 s apart (the reflex's hold). Runs of a bench whose reflex fired carry its cuts;
the `--family history` benches' runs do not (it fired on none).
"""

from __future__ import annotations

import argparse
import json
import math
import tempfile

import numpy as np

from smasense.estimation.document import model_from_document
from smasense.estimation.poly import fit_poly
from smasense.estimation.registry import Registry
from smasense.storage.db import Storage

COLUMNS = ["t", "T", "R", "theta", "F_ext", "V", "i"]
LIMIT_N, HOLD_S = 0.05, 10.0


def lead(t: np.ndarray, T: np.ndarray, tau_s: float, filter_s: float) -> np.ndarray:
    """``(1 + tau s) / (1 + filter s)`` of T, causal (a missing reading holds the state)."""
    out = np.full_like(T, np.nan)
    lp, t_prev = None, None
    for k, x in enumerate(T):
        if not math.isfinite(x):
            continue
        if lp is None:
            lp = x
        else:
            lp += (1.0 - math.exp(-max(t[k] - t_prev, 1e-6) / filter_s)) * (x - lp)
        out[k] = lp + (tau_s / filter_s) * (x - lp)
        t_prev = t[k]
    return out


def free_pose(src: Storage, free_N: float = 0.005):
    """The pose the limb's own heating explains: a cubic of (T, R) fitted on the training runs' free rows."""
    rows = [np.column_stack([src.sample_arrays(r)[c] for c in ("T", "R", "theta", "F_ext")]) for r in (2, 3, 4, 5, 6)]
    d = np.vstack(rows)
    d = d[np.isfinite(d).all(1) & (d[:, 3] < free_N)]
    return fit_poly(d[:, :2], d[:, 2], ["T", "R"], 3)


def refit(db: str, variant: str, tau_s: float, filter_s: float) -> dict:
    src = Storage(f"sqlite:///{db}")
    st = Storage(f"sqlite:///{tempfile.mkdtemp()}/refit.db")
    try:
        ids = {}
        pose = free_pose(src) if variant == "residual" else None
        for rid in (2, 3, 4, 5, 6, 7):
            a = src.sample_arrays(rid)
            data = np.column_stack([a[c] for c in COLUMNS])
            if variant == "lead":
                data[:, 1] = lead(a["t"], a["T"], tau_s, filter_s)
            if pose is not None:     # theta replaced by how far the limb is from the pose its heating explains
                ok = np.isfinite(data[:, 1:3]).all(1)
                free = np.full(len(data), np.nan)
                free[ok] = pose.predict(data[ok, 1:3])
                data[:, 3] = data[:, 3] - free
            ids[rid] = st.import_table("imported", {}, COLUMNS, data)["id"]
        reg = Registry(st)
        m = reg.fit(kind="contact_force", run_ids=[ids[r] for r in (2, 3, 4, 5, 6)], inputs=["T", "R", "theta"],
                    degree=3, folds=3, shuffle=False, T_max=None, regimes="auto")
        doc = reg.calibrate_threshold(m["id"], objective="f1", contact_floor_N=0.02, high_force_N="auto",
                                      run_ids=None)["document"]
        thr = doc["classifier"]["thresholds_N"][0]
        b = st.sample_arrays(ids[7])
        X = np.column_stack([b["T"], b["R"], b["theta"]])
        ok = np.isfinite(X).all(1)
        for j, name in enumerate(("T", "R")):           # withheld outside the training range, as the live loop
            lo, hi = doc["training"]["input_range"][name]
            ok &= (X[:, j] >= lo - 0.1 * (hi - lo)) & (X[:, j] <= hi + 0.1 * (hi - lo))
        F = np.full(len(X), np.nan)
        F[ok] = model_from_document(doc).predict(X[ok])
        over = np.flatnonzero((F > thr) & (F > LIMIT_N))
        firings = sum(1 for k, j in zip(over, [None, *over[:-1]]) if j is None or b["t"][k] - b["t"][j] > HOLD_S)
        return {"threshold_N": round(thr, 4), "contact_ticks": int(np.sum(F > thr)), "ticks_over_limit": len(over),
                "firings": firings, "F_hat_max_N": round(float(np.nanmax(F)), 3)}
    finally:
        st.close()
        src.close()


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--tau-s", type=float, default=2.6, help="the junction's lag (the simulator's tc_tau_s)")
    ap.add_argument("--filter-s", type=float, default=0.5)
    ap.add_argument("--variants", nargs="+", default=["as_read", "lead"], choices=["as_read", "lead", "residual"])
    ap.add_argument("dbs", nargs="+")
    args = ap.parse_args()
    for db in args.dbs:
        print(json.dumps({"db": db, **{v: refit(db, v, args.tau_s, args.filter_s) for v in args.variants}}),
              flush=True)


if __name__ == "__main__":
    main()
