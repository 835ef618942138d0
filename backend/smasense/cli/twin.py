"""``smasense twin fit | replay | check``: the twin identified on the lab's recordings, a recording replayed
through a twin, and the twin checked on a file it never saw (docs/twin.md)."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from smasense.cli import common
from smasense.cli.common import CliError


def add(sub) -> None:
    twin = sub.add_parser("twin", help="identify the twin on the lab's recordings, replay one, or check it on one "
                                       "left out")
    tsub = twin.add_subparsers(dest="twin_command", required=True)
    for name, helptext in (("fit", "fit the twin's free parameters to recordings; write the twin's TOML"),
                           ("replay", "run a recording's command through a twin; write the simulated columns"),
                           ("check", "leave one file out: fit on the others, judge on it, beside the datasheet twin")):
        t = tsub.add_parser(name, help=helptext)
        t.add_argument("files", nargs=1 if name == "replay" else "+", help="ezloophw recordings of the two-limb rig")
        t.add_argument("--out", required=name != "check", help="the TOML (fit), CSV (replay) or JSON report (check)")
        if name != "fit":
            t.add_argument("--params", help="a twin's TOML (without it: the datasheet twin)")
        if name == "replay":
            t.add_argument("--figure", help="also write the twin over the recording as an HTML figure (plotly.min.js "
                                            "beside it)")
        if name != "replay":
            t.add_argument("--starts", type=common.count(1, 64), default=4,
                           help="least-squares starts, run in parallel (1-64)")
            t.add_argument("--workers", type=common.count(1, 256), default=None,
                           help="processes (default: the machine's cores)")
            common.scheduler(t, "the starts")
            t.add_argument("--max-evaluations", type=common.count(1, 100_000), default=60,
                           help="function evaluations per start (1-100000)")
            t.add_argument("--seed", type=int, default=0, help="draws the starts after the first")
            t.add_argument("--method", choices=["lsq", "powell"], default="lsq",
                           help="each start's search: least squares (default) or Powell's derivative-free search, "
                                "which wants --max-evaluations in the thousands (docs/twin.md)")
        common.log_level(t)
        t.set_defaults(func=run)


def fit_options(args: argparse.Namespace) -> dict:
    return {"n_starts": args.starts, "workers": args.workers, "max_nfev": args.max_evaluations, "seed": args.seed,
            "scheduler": args.scheduler, "scheduler_timeout_s": args.scheduler_timeout, "method": args.method}


def run(args: argparse.Namespace) -> int:
    import json

    from smasense.errors import DatasetError
    from smasense.tasks import SchedulerError
    from smasense.twin import check, files, identify, recording, replay

    bad_out = common.unwritable(args.out)
    if bad_out:
        raise CliError(f"--out: {bad_out}")
    try:
        recs = [recording.load(f) for f in args.files]
    except (DatasetError, OSError) as exc:
        raise CliError(f"{exc}")
    if args.twin_command == "fit":
        try:
            fit = identify.fit(recs, **fit_options(args))
        except SchedulerError as exc:
            raise CliError(f"--scheduler: {exc}")
        path = files.write(args.out, fit)
        spread = fit.spread()
        for name in identify.NAMES:
            sd, (lo, hi) = fit.std[name], spread[name]
            print(f"  {name:24s} {fit.values[name]:11.5g}  +- {'at a bound' if sd is None else f'{sd:.3g}':>10s}"
                  f"   best starts {lo:.4g} .. {hi:.4g}")
        for k, s in enumerate(fit.runs):
            print(f"  start {k + 1}: cost {s.cost:.6g}, {s.nfev} evaluations, "
                  f"{'converged' if s.converged else 'stopped'} ({identify.STOPPED_BY.get(s.status, s.status)})")
        print(f"smasense twin fit: {len(recs)} file(s), {fit.starts} starts ({sum(s.converged for s in fit.runs)} "
              f"converged, {len(fit.best_starts)} within {identify.NEAR_BEST:.0%} of the best cost), {fit.nfev} "
              f"evaluations; wrote {path}")
        return 0
    try:
        twin = files.read(args.params)[0] if args.params else replay.Twin()
    except (ValueError, OSError) as exc:
        raise CliError(f"--params: {exc}")
    if args.twin_command == "replay":
        (rec,) = recs
        sim = replay.replay(rec, twin)
        cols = replay.as_recorded(rec, sim)
        if args.figure:
            replay.figure(rec, sim, f"{rec.name}: {'twin ' + args.params if args.params else 'datasheet twin'} over "
                          "the recording").write_html(args.figure, include_plotlyjs="directory")
        replay.write_csv(args.out, cols)
        print(f"smasense twin replay: {len(rec.t)} rows of {rec.name} through the twin; wrote {args.out}")
        return 0
    # check: each fold printed and written as it ends (a stopped check keeps what it finished)
    if len(recs) < 2:
        print("smasense twin check: leaving one file out needs two files or more; with one, only the datasheet "
              "twin is judged on it (identified: null)", file=sys.stderr)
    t0 = time.monotonic()

    def starting(k: int, held, train) -> None:
        print(f"smasense twin check: fold {k + 1}/{len(recs)}: fitting on {len(train)} file(s), judging on "
              f"{held.name} [{time.monotonic() - t0:.0f} s]", file=sys.stderr, flush=True)

    report = []
    try:
        for row in check.folds(recs, on_fold=starting, **fit_options(args)):
            report.append(row)
            print(json.dumps(row, allow_nan=False), flush=True)
            if args.out:                        # the folds so far, a whole JSON document each time
                tmp = Path(args.out).with_name(Path(args.out).name + ".tmp")
                tmp.write_text(json.dumps(report, indent=2, allow_nan=False) + "\n")
                tmp.replace(args.out)
    except SchedulerError as exc:
        raise CliError(f"--scheduler: {exc}")
    print(f"smasense twin check: {len(recs)} fold(s) in {time.monotonic() - t0:.0f} s", file=sys.stderr)
    return 0
