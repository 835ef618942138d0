"""The paper's open question, estimators that see the past: every family (poly, history, gbm, mlp) on the
same rows and contiguous folds, on the simulated campaign, the no-contact set and the lab's recordings."""

from __future__ import annotations

from pathlib import Path

from smasense.estimation.analyses import compare_families
from smasense.paper import findings
from smasense.paper.common import OUTSIDE, StageResult, outside_note
from smasense.paper.pipeline import Context
from smasense.paper.report import Table
from smasense.storage import Storage


def families(ctx: Context) -> StageResult:
    """The paper's open question: estimators that see the past (poly, history, gbm, mlp on the same folds)."""
    table, results = families_section(ctx.storage, train=ctx.train, nc_ids=ctx.nc_ids, quick=ctx.quick,
                                      real_data=ctx.real_data)
    return StageResult([table], [findings.memory_helps(results)], {"families": results})


FAMILY_HEADER = [
    "data",
    "target",
    "inputs",
    "degree m",
    "samples",
    "poly",
    "history",
    "gbm",
    "mlp",
    "best",
    "best / poly",
    "poly bias heating / cooling",
    "best bias heating / cooling",
    OUTSIDE,
]


def families_section(storage: Storage, *, train: list[int], nc_ids: list[int], quick: bool,
                     real_data: Path | None) -> tuple[Table, list[dict]]:
    """Every family on the same rows and contiguous folds, on three kinds of data: the simulated campaign, the
    no-contact set and the lab's recordings (those ``real_data`` holds)."""
    from smasense.datasets.ezloophw import RECORDINGS, group_rig_mapping
    from smasense.datasets.imports import import_dataset

    # the paper's degrees: cubic contact-force models (Table I), m = 2 for the no-contact model g(T, R)
    cases = [("simulated campaign", "contact_force", "F_ext", inputs, train, 3)
             for inputs in ((["R", "T", "theta"],) if quick else (["T", "theta"], ["R", "theta"], ["R", "T", "theta"]))]
    if not quick:
        cases += [
            ("simulated campaign", "no_contact", "F_sma", inputs, train, 3)
            for inputs in (["T", "theta"], ["R", "theta"])
        ]
    cases += [("no-contact set", "no_contact", "F_sma", inputs, nc_ids, 2)
              for inputs in ((["T", "R"],) if quick else (["T", "R"], ["T"], ["R"]))]
    files = sorted(real_data.glob("ezloophw_*.csv")) if real_data is not None and real_data.is_dir() else []
    for key, actuator in RECORDINGS.items():
        f = next((p for p in files if p.name.endswith(key + ".csv")), None)
        if f is not None:
            rid = import_dataset(storage, f.read_bytes(), f.name, mapping=group_rig_mapping(actuator))["id"]
            cases.append((f"real {key} ({actuator})", "no_contact", "theta", ["T"], [rid], 3))
    results = []
    for data, kind, target, inputs, runs, degree in cases:
        r = compare_families(
            storage,
            runs,
            kind=kind,
            inputs=inputs,
            target=target,
            degree=degree,
            folds=3,
            shuffle=False,
            max_samples=6000 if quick else 24000,
            preview_points=10,
        )
        r.pop("preview")
        r["data"] = data
        results.append(r)
    rows = []
    for r in results:
        by = {f["family"]: f for f in r["families"]}
        best = by.get(r["best"]) or {}
        poly = by.get("poly") or {}
        def bias(f: dict) -> str | None:
            if not f or f.get("bias_heating") is None:
                return None
            return f"{f['bias_heating']:+.3g} / {f['bias_cooling']:+.3g}"

        rows.append([r["data"], r["target"], ",".join(r["inputs"]), r["degree"], poly.get("n_samples"),
                     *[by.get(k, {}).get("mae", by.get(k, {}).get("error")) for k in ("poly", "history", "gbm", "mlp")],
                     r["best"], r["gain_over_poly"], bias(poly), bias(best),
                     "; ".join(f"{k}: {outside_note(f.get('extrapolation'))}" for k, f in by.items() if "mae" in f)])
    return Table("families", "Estimator families on the same rows and contiguous 3-fold CV: MAE (N; deg for theta). "
              "history: the cubic over the inputs and play-operator features; gbm and mlp on those same features"
              + ("" if files else " (no recordings given: --real-data DIR compares them)" if real_data is None
                 else f" (the real recordings were not found in {real_data}: not compared)"),
                 FAMILY_HEADER, rows), results
