"""The ``smasense`` command line: serve (and more commands as they land)."""

from __future__ import annotations

import argparse
import logging
import sys

log = logging.getLogger("smasense")


def _serve(args: argparse.Namespace) -> int:
    import uvicorn

    from .api import create_app
    from .config import Settings

    overrides = {k: v for k, v in {"host": args.host, "port": args.port, "rig": args.rig, "db_url": args.db,
                                   "sim_speed": args.sim_speed, "rate_hz": args.rate_hz,
                                   "sim_seed": args.seed}.items() if v is not None}
    try:
        settings = Settings(**overrides)
    except Exception as exc:
        print(f"smasense serve: bad settings: {exc}", file=sys.stderr)
        return 2
    from .rig.factory import RigConfigError, build_rig
    try:
        rig = build_rig(settings)
    except (RigConfigError, ValueError, OSError) as exc:
        print(f"smasense serve: {exc}", file=sys.stderr)
        return 2
    app = create_app(settings, rig=rig)
    print(f"smasense: dashboard on http://{settings.host}:{settings.port}/  (rig: {settings.rig}, db: {settings.db_url})",
          flush=True)
    uvicorn.run(app, host=settings.host, port=settings.port, log_level=args.log_level, ws="websockets-sansio")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="smasense", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)

    serve = sub.add_parser("serve", help="serve the dashboard and API")
    serve.add_argument("--host", help="bind address (default 127.0.0.1, or SMASENSE_HOST)")
    serve.add_argument("--port", type=int, help="port (default 8000, or SMASENSE_PORT)")
    serve.add_argument("--rig", help="'sim' (default) or a rig description file (SMASENSE_RIG)")
    serve.add_argument("--db", help="database URL (default sqlite:///./data/smasense.db, SMASENSE_DB_URL)")
    serve.add_argument("--sim-speed", type=float, help="simulated seconds per wall second (SMASENSE_SIM_SPEED)")
    serve.add_argument("--rate-hz", type=float, help="control loop rate (default 20, SMASENSE_RATE_HZ)")
    serve.add_argument("--seed", type=int, help="simulator seed (SMASENSE_SIM_SEED)")
    serve.add_argument("--log-level", default="info", choices=["debug", "info", "warning", "error"])
    serve.set_defaults(func=_serve)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    logging.basicConfig(level=getattr(logging, args.log_level.upper(), logging.INFO),
                        format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
