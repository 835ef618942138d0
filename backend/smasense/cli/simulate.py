"""``smasense simulate``: a simulated dataset written without a server, as fast as the machine allows."""

from __future__ import annotations

import argparse

from smasense.cli import common
from smasense.cli.common import CliError

# control/batch.SIMULATE_KINDS, named here without importing the simulator for the parser (tests/unit/test_cli.py)
KINDS = ["babbling", "thermal_calibration", "contact_test"]


def add(sub) -> None:
    p = sub.add_parser("simulate", help="write a simulated dataset without a server, as fast as possible")
    p.add_argument("--kind", choices=KINDS, default="babbling",
                   help="contact_test: voltage holds with random finger pushes (force pulses)")
    p.add_argument("--duration", type=float, default=600.0, help="simulated seconds")
    p.add_argument("--t-max", type=float, default=100.0, help="supervisor T_max, degC")
    p.add_argument("--gamma", type=float, default=0.8)
    p.add_argument("--hold-s", type=float, default=60.0, help="hold per setpoint, s")
    p.add_argument("--plate-mm", type=float, default=None, help="plate distance, mm (default: no plate)")
    common.seeds(p, seed=0, bench=0,
                 bench_help=f"{common.BENCH}, shared by every run given the same one ({common.ONE_BENCH})")
    p.add_argument("--rate-hz", type=float, default=20.0)
    common.sim_params(p)
    p.add_argument("--physics-dt", type=float, default=None,
                   help="physics step, s (default 0.01; 0.05 is twice as fast and keeps the phenomena)")
    common.db(p, "database URL: run its active estimator models in the loop and use its latest thermal model, as the "
          "server would (default: none, and a thermal model calibrated first)")
    p.add_argument("--out", required=True, help="FILE.csv or FILE.parquet")
    common.progress(p)
    common.log_level(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from pathlib import Path

    from smasense.control.batch import simulate
    from smasense.datasets.exports import write_samples
    from smasense.rig.sim import load_params

    out = Path(args.out)
    if out.suffix not in (".csv", ".parquet"):
        raise CliError("--out must end in .csv or .parquet")
    try:
        overrides = {"physics_dt_s": args.physics_dt} if args.physics_dt is not None else {}
        params = load_params(args.sim_params, **overrides)
    except (ValueError, OSError) as exc:      # unreadable file, bad TOML/JSON, a parameter out of range
        raise CliError(f"bad --sim-params: {exc}")
    estimator = thermal_model = None
    if args.db:
        from smasense.estimation.live_estimator import LiveEstimator
        from smasense.experiments.supervision import thermal_model_from_record
        from smasense.storage import Storage

        storage = Storage(args.db)
        estimator = LiveEstimator.from_active(storage.active_models())
        record = storage.latest_thermal_model()
        thermal_model = thermal_model_from_record(record) if record else None
        storage.close()
    with common.bar(args, total=args.duration, unit="sim s") as shown:
        def advance(t: float) -> None:
            shown.update(max(0.0, min(t, args.duration) - shown.n))

        try:
            samples, info = simulate(args.kind, duration_s=args.duration, seed=args.seed, rate_hz=args.rate_hz,
                                     sim_params=params, instrument_seed=args.bench_seed, T_max=args.t_max,
                                     gamma=args.gamma, hold_s=args.hold_s, plate_mm=args.plate_mm,
                                     thermal_model=thermal_model, estimator=estimator, progress=advance)
        except ValueError as exc:             # parameters the run refuses (a babbling run's checks)
            raise CliError(f"{exc}")
        shown.update(args.duration - shown.n)
    write_samples(samples, out)
    print(f"wrote {len(samples)} samples ({samples[-1]['t']:.1f} s simulated) to {out}: {info['end_reason']}")
    return 0
