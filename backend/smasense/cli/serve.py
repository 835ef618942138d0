"""``smasense serve``: the dashboard and API on a rig (the simulated one by default)."""

from __future__ import annotations

import argparse
import logging
import os
import sys
import time

from smasense.cli import common
from smasense.cli.common import CliError


def add(sub) -> None:
    p = sub.add_parser("serve", help="serve the dashboard and API")
    p.add_argument("--host", help="bind address (default 127.0.0.1, or SMASENSE_HOST)")
    p.add_argument("--allow-host", action="append", metavar="NAME",
                   help="a host name requests may carry besides the loopback names and the bind address "
                        "(the LAN name or a proxy's; repeat for more; SMASENSE_ALLOWED_HOSTS)")
    p.add_argument("--port", type=int, help="port (default 8000, or SMASENSE_PORT)")
    p.add_argument("--rig", help="'sim' (default, one coil), 'sim:pair' (coils on both edges), 'sim:two-limbs' (the "
                   "group's rig) or a rig description file (SMASENSE_RIG)")
    common.db(p, "database URL (default sqlite:///./data/smasense.db, SMASENSE_DB_URL)")
    p.add_argument("--sim-speed", type=float, help="simulated seconds per wall second (SMASENSE_SIM_SPEED)")
    p.add_argument("--rate-hz", type=float, help="control loop rate (default 20, SMASENSE_RATE_HZ)")
    common.seeds(p, seed=None, bench=None, seed_help="simulator seed (SMASENSE_SIM_SEED)",
                 bench_help="the simulated bench: its supplies' and thermocouples' calibration errors (default 0, "
                            "SMASENSE_SIM_BENCH_SEED; docs/simulator.md, 'One bench')")
    p.add_argument("--rig-id", help="name of this rig in a shared database (SMASENSE_RIG_ID)")
    common.sim_params(p, "JSON/TOML file overriding simulator parameters (SMASENSE_SIM_PARAMS)")
    p.add_argument("--foxglove-port", type=int, help="also publish the live stream to the Foxglove app on this "
                   "port (SMASENSE_FOXGLOVE_PORT); no authentication: loopback only unless allowed")
    p.add_argument("--foxglove-host", help="the Foxglove server's bind address (default 127.0.0.1)")
    p.add_argument("--foxglove-allow-remote", action="store_true",
                   help="allow a non-loopback --foxglove-host (anyone who reaches it sees the rig)")
    common.log_level(p, "info")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import uvicorn

    from smasense.api import create_app
    from smasense.config import Settings

    overrides = {
        k: v
        for k, v in {
            "host": args.host,
            "port": args.port,
            "rig": args.rig,
            "db_url": args.db,
            "sim_speed": args.sim_speed,
            "rate_hz": args.rate_hz,
            "sim_seed": args.seed,
            "sim_bench_seed": args.bench_seed,
            "sim_params": args.sim_params,
            "rig_id": args.rig_id,
            "foxglove_port": args.foxglove_port,
            "foxglove_host": args.foxglove_host,
            "foxglove_allow_remote": args.foxglove_allow_remote or None,
            "allowed_hosts": args.allow_host,
        }.items()
        if v is not None
    }
    try:
        settings = Settings(**overrides)
    except ValueError as exc:                 # pydantic's ValidationError: the field and the reason
        raise CliError(f"bad settings: {exc}")
    from smasense.jit import cache_is_warm
    from smasense.rig.base import RigError
    from smasense.rig.factory import build_rig
    if settings.rig.startswith("sim") and not cache_is_warm():
        print("smasense: compiling the simulator's kernels: once after an install or an upgrade, about a minute "
              "(make run does it at install)...", flush=True)
    t_build = time.monotonic()
    try:
        rig = build_rig(settings)
    except (RigError, ValueError, OSError) as exc:  # a rig that cannot be built or reached: say why, exit 2
        raise CliError(f"{exc}")
    print(f"smasense: rig ready in {time.monotonic() - t_build:.1f} s ({rig.describe().name}); opening the database "
          "and starting the loop...", flush=True)
    app = create_app(settings, rig=rig)
    announce = [f"smasense: dashboard on http://{settings.host}:{settings.port}/  (rig: {settings.rig}, "
                f"db: {settings.db_url})"]
    if settings.foxglove_port is not None:
        announce.append(f"smasense: Foxglove live view on ws://{settings.foxglove_host}:{settings.foxglove_port} "
                        "(Foxglove: Open connection > Foxglove WebSocket; no authentication)")

    class Announcing(uvicorn.Server):
        """Says where the dashboard is once the server listens, not before."""

        async def startup(self, sockets=None) -> None:
            await super().startup(sockets=sockets)
            if self.started:
                print("\n".join(announce), flush=True)

    server = Announcing(uvicorn.Config(app, host=settings.host, port=settings.port, log_level=args.log_level,
                                       ws="websockets-sansio", timeout_graceful_shutdown=1))
    code = 0
    try:
        # SIGTERM/SIGINT: uvicorn shuts the app down (run stopped, samples flushed, output off), then re-raises
        server.run()
        code = 0 if server.started else 3          # uvicorn's own code for a server that never started
    except KeyboardInterrupt:
        code = 130
    # everything is written and closed by now; skip the interpreter's slow teardown of numba and pyarrow
    # so that a stop signal exits within a second (docs/reliability.md)
    sys.stdout.flush()
    sys.stderr.flush()
    logging.shutdown()
    os._exit(code)
