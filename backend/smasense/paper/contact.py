"""The contact classifier's statistics (Table II, Fig. 7b): at the paper's own limit and thresholds, and at
the limit the T_max sweep found."""

from __future__ import annotations

import numpy as np

from smasense.errors import ParamError
from smasense.estimation.poly import fit_poly
from smasense.estimation.threshold import sweep as threshold_sweep
from smasense.estimation.training import load_dataset
from smasense.estimation.validation import cross_validate
from smasense.paper import findings
from smasense.paper.common import OUTSIDE, StageResult, outside_note
from smasense.paper.numbers import PAPER
from smasense.paper.pipeline import Context
from smasense.paper.report import Figure, Table, Text
from smasense.storage import Storage


def table2_paper(ctx: Context) -> StageResult:
    """Table II at the paper's own limit and thresholds, whatever our sweep found."""
    rows = table2_at(ctx.storage, ctx.train, T_max=PAPER["limit_C"], thresholds=(0.04, 0.08))
    paper = lambda r: next((f"{p}/{rc}/{f}" for s, t, p, rc, f in PAPER["table2"]    # noqa: E731
                            if s == r["signals"] and t == r["F_thresh_N"]), None)
    table = Table(
        "table2_paper_thresholds",
        f"Table II at the paper's T_max {PAPER['limit_C']:g} degC and thresholds "
        "(ground truth F_ext > F_thresh, out-of-fold predictions of shuffled 3-fold cubic fits)",
        [
            "signals",
            "F_thresh (N)",
            "contact samples",
            "precision (%)",
            "recall (%)",
            "F1 (%)",
            "paper P/R/F1 (%)",
            OUTSIDE,
        ],
        [
            [
                r["signals"],
                r["F_thresh_N"],
                r["n_contact"],
                r["precision"],
                r["recall"],
                r["f1"],
                paper(r),
                outside_note(r["extrapolation"]),
            ]
            for r in rows
        ],
    )
    return StageResult([table], [findings.recall_gap(rows, PAPER["limit_C"])], {"table2_paper_thresholds": rows})


def thresholds_at_limit(ctx: Context) -> StageResult:
    """Fig. 7b / Table II at the limit our sweep found; where it found none, nothing is calibrated and
    the report says so (the paper's 90 degC is not put in its place: table2_paper does that openly)."""
    from plotly.subplots import make_subplots

    limit = ctx.swept["limit_T_max"]
    if limit is None:
        return StageResult([Text("**Table II at the operating limit: not computed.** The T_max sweep found no "
                                 f"limit ({ctx.swept['rule']}), so there is no T_max to calibrate thresholds at.")],
                           summary={"table2": None})
    rows, curves = [], {}
    for key in ("T,theta", "R,theta"):
        try:
            m = ctx.registry.fit(kind="contact_force", run_ids=ctx.train, inputs=key.split(","), degree=3, folds=3,
                                 shuffle=True, T_max=limit, regimes="none")
            cal = ctx.registry.calibrate_threshold(m["id"], objective="f1", contact_floor_N=0.02, high_force_N=None,
                                                   run_ids=None)
        except ParamError as exc:            # too few samples or no contact below the limit: missing, and why
            rows.append([key, f"not calibrated: {exc}", None, None, None, None, ""])
            continue
        curves[key] = cal["curve"]
        for name in ("f1_optimal", "precision_optimal"):
            b = cal["classifier"][name]
            rows.append([key, name.replace("_", "-"), b["threshold_N"], 100 * b["precision"], 100 * b["recall"],
                         100 * b["f1"], outside_note(cal["classifier"]["calibrated_on"]["extrapolation"])])
    table = Table(
        "table2",
        f"Table II: contact classifier statistics at T_max = {limit:g} degC (ground truth F_ext > "
        "0.02 N; paper: " + "; ".join(f"{s} at {t} N: P {p}, R {r}, F1 {f}" for s, t, p, r, f in PAPER["table2"]) + ")",
        [
            "signals",
            "threshold choice",
            "F_thresh (N)",
            "precision (%)",
            "recall (%)",
            "F1 (%)",
            "calibrated on out-of-fold predictions: " + OUTSIDE,
        ],
        rows,
    )
    fig = make_subplots(rows=1, cols=2, subplot_titles=list(curves))
    for col, (key, c) in enumerate(curves.items(), start=1):
        for metric in ("precision", "recall", "f1"):
            fig.add_scatter(x=c["threshold_N"], y=c[metric], name=f"{metric} {{{key}}}", row=1, col=col)
    fig.update_layout(title=f"Threshold sweep at T_max {limit:g} °C (simulated rig)")
    fig.update_xaxes(title_text="F_thresh (N)")
    return StageResult([table, Figure("fig7b_threshold_sweep", fig, "precision, recall and F1 of the binary contact "
                                      "detector per threshold")], summary={"table2": rows})


def table2_at(storage: Storage, run_ids: list[int], *, T_max: float, thresholds: tuple[float, ...]) -> list[dict]:
    """Precision and recall of ``F_hat > F_thresh`` against ``F_ext > F_thresh`` at fixed thresholds,
    for {T,theta} and {R,theta} cubic fits on samples with T <= T_max (out-of-fold predictions)."""
    rows = []
    for key in ("T,theta", "R,theta"):
        inputs = key.split(",")
        ds = load_dataset(storage, run_ids, inputs, "F_ext", T_max)
        cv = cross_validate(ds.X, ds.y, lambda a, b, i=inputs: fit_poly(a, b, i, 3), folds=3, shuffle=True,
                            inputs=inputs)
        for thr in thresholds:
            c = threshold_sweep(cv.predictions, ds.y, thr, np.array([thr]))
            rows.append({"signals": key, "F_thresh_N": thr, "n_contact": int(np.sum(ds.y > thr)),
                         "precision": 100 * c["precision"][0], "recall": 100 * c["recall"][0], "f1": 100 * c["f1"][0],
                         "extrapolation": {k: v for k, v in cv.extrapolation().items() if k != "per_fold"}})
    return rows
