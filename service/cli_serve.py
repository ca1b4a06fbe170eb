"""`wavetank serve [--host 127.0.0.1] [--port 8000] [--scheduler ADDR]`: the service on uvicorn.

WAVETANK_DATA (default ./var), WAVETANK_SCHEDULER and WAVETANK_TOKEN come from the
environment (service/core/config.py lists every WAVETANK_* setting). The
command refuses to bind a non-loopback address without a token.
"""

from __future__ import annotations

import argparse
import copy
import logging
import sys


class DropQueryString(logging.Filter):
    """uvicorn's access lines without the query string (it may carry what a client should not see logged)."""

    def filter(self, record: logging.LogRecord) -> bool:
        args = record.args
        if isinstance(args, tuple) and len(args) >= 3 and isinstance(args[2], str) and "?" in args[2]:
            record.args = (*args[:2], args[2].split("?", 1)[0], *args[3:])
        return True


def log_config(level: str) -> dict:
    """uvicorn's logging configuration plus the service's own loggers (wavetank.*) on stderr at `level`,
    and the access log's query strings dropped."""
    from uvicorn.config import LOGGING_CONFIG

    cfg = copy.deepcopy(LOGGING_CONFIG)
    cfg.setdefault("filters", {})["drop_query"] = {"()": "service.cli_serve.DropQueryString"}
    cfg["handlers"]["access"].setdefault("filters", []).append("drop_query")
    cfg["formatters"]["service"] = {"()": "logging.Formatter", "fmt": "%(asctime)s %(levelname)s %(name)s: %(message)s"}
    cfg["handlers"]["service"] = {"class": "logging.StreamHandler", "formatter": "service", "stream": "ext://sys.stderr"}
    cfg["loggers"]["wavetank"] = {"handlers": ["service"], "level": level.upper(), "propagate": False}
    return cfg


GRACE_S = 1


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
    # Shutdown is bounded: requests in flight get GRACE_S, then the job runner and the Dask client get
    # settings.shutdown_timeout_s (SIGTERM returns within 5 s with the defaults, whatever the scheduler does).
    uvicorn.run(create_app(settings), host=settings.host, port=settings.port, log_level=args.log_level,
                log_config=log_config(args.log_level), proxy_headers=False, server_header=False,
                timeout_graceful_shutdown=GRACE_S)
    return 0


def register(subparsers) -> None:
    p = subparsers.add_parser("serve", help="run the REST service and the dashboard (embedded Dask cluster by default)")
    p.add_argument("--host", default="127.0.0.1", help="address to bind (default 127.0.0.1; others need WAVETANK_TOKEN)")
    p.add_argument("--port", type=int, default=8000, help="port (default 8000)")
    p.add_argument("--scheduler", default=None, metavar="ADDR",
                   help="external Dask scheduler (default $WAVETANK_SCHEDULER, else an embedded LocalCluster)")
    p.add_argument("--log-level", default="info", choices=["critical", "error", "warning", "info", "debug"])
    p.set_defaults(func=cmd_serve)
