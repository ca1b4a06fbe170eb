"""`wavetank serve [--host 127.0.0.1] [--port 8000] [--scheduler ADDR]`: the service on uvicorn.

WAVETANK_DATA (default ./var), WAVETANK_SCHEDULER and WAVETANK_TOKEN come from the
environment (service/core/config.py lists every WAVETANK_* setting). The
command refuses to bind a non-loopback address without a token.
"""

from __future__ import annotations

import argparse
import sys


def cmd_serve(args: argparse.Namespace) -> int:
    from pydantic import ValidationError

    from service.core.config import Settings

    overrides = {"host": args.host, "port": args.port}
    if args.scheduler is not None:
        overrides["scheduler"] = args.scheduler
    try:
        settings = Settings(**overrides)
    except ValidationError as e:
        msgs = "; ".join(str(err["msg"]).removeprefix("Value error, ") for err in e.errors(include_url=False))
        print(f"wavetank serve: {msgs}", file=sys.stderr)
        return 2
    import uvicorn

    from service.main import create_app

    where = f"http://{settings.host}:{settings.port}/"
    print(f"wavetank: dashboard at {where}, API docs at {where}docs, data in {settings.data_dir.resolve()}"
          f"{', token required for writes' if settings.token else ''}", file=sys.stderr, flush=True)
    uvicorn.run(create_app(settings), host=settings.host, port=settings.port, log_level=args.log_level,
                proxy_headers=False, server_header=False, timeout_graceful_shutdown=10)
    return 0


def register(subparsers) -> None:
    p = subparsers.add_parser("serve", help="run the REST service and the dashboard (embedded Dask cluster by default)")
    p.add_argument("--host", default="127.0.0.1", help="address to bind (default 127.0.0.1; others need WAVETANK_TOKEN)")
    p.add_argument("--port", type=int, default=8000, help="port (default 8000)")
    p.add_argument("--scheduler", default=None, metavar="ADDR",
                   help="external Dask scheduler (default $WAVETANK_SCHEDULER, else an embedded LocalCluster)")
    p.add_argument("--log-level", default="info", choices=["critical", "error", "warning", "info", "debug"])
    p.set_defaults(func=cmd_serve)
