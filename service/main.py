"""The FastAPI application: `create_app(settings)`.

The lifespan opens the registry and the store, starts the job runner (which
connects to Dask: an embedded LocalCluster, or WAVETANK_SCHEDULER) and, before
anything else, re-queues what was queued or running when the service last
stopped. The API answers while the cluster starts; /api/health says how many
workers there are.
"""

from __future__ import annotations

import logging
import os
from contextlib import asynccontextmanager
from pathlib import Path
from typing import Any

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import FileResponse
from fastapi.staticfiles import StaticFiles
from fastapi_offline import FastAPIOffline
from starlette.exceptions import HTTPException as StarletteHTTPException

import engine
from service.api.guards import RequestGuard
from service.api.responses import SafeJSONResponse, clean
from service.api.routes import cases, health, plan, runs, studies
from service.core.config import Settings
from service.jobs import JobRunner
from service.registry import Registry
from workflows.store import Store

log = logging.getLogger("wavetank.service")

STATIC_DIR = Path(__file__).parent / "static"

# The dashboard loads nothing from elsewhere; study reports (no script) get their own, see routes/studies.py.
CSP = ("default-src 'self'; script-src 'self'; style-src 'self'; img-src 'self' data:; connect-src 'self'; "
       "object-src 'none'; base-uri 'none'; form-action 'self'; frame-ancestors 'none'")
DOCS_ASSETS = "/static-docs"  # Swagger UI and ReDoc, shipped in the fastapi-offline package
# The docs pages load only this service's assets (their inline start-up script and styles allowed; ReDoc runs a
# worker from a blob): nothing is fetched from elsewhere, not even ReDoc's logo.
DOCS_CSP = ("default-src 'self'; script-src 'self' 'unsafe-inline'; style-src 'self' 'unsafe-inline'; "
            "img-src 'self' data:; font-src 'self' data:; worker-src 'self' blob:; connect-src 'self'; "
            "object-src 'none'; base-uri 'none'; frame-ancestors 'none'")
_DOCS_PATHS = ("/docs", "/redoc", "/openapi.json", DOCS_ASSETS)
# Environment variables no child process (an embedded Dask worker above all) may inherit.
SECRET_ENV = ("WAVETANK_TOKEN",)


def make_private(data_dir: Path) -> None:
    """The data directory 0700 and everything in it owner-only (directories 0700, files 0600)."""
    data_dir.mkdir(parents=True, exist_ok=True)
    os.chmod(data_dir, 0o700)
    for root, dirs, files in os.walk(data_dir):
        for name in dirs:
            p = os.path.join(root, name)
            if not os.path.islink(p):
                os.chmod(p, 0o700)
        for name in files:
            p = os.path.join(root, name)
            if not os.path.islink(p):
                try:
                    os.chmod(p, 0o600)
                except FileNotFoundError:  # a temporary file gone meanwhile
                    pass


class SecurityHeaders:
    """Adds the security headers to every HTTP response as it starts: a plain ASGI middleware, since
    Starlette's @app.middleware("http") wraps each request in a task and a body stream (reads under load
    measured p99 114 ms with it)."""

    def __init__(self, app):
        self.app = app

    async def __call__(self, scope, receive, send):
        if scope["type"] != "http":
            return await self.app(scope, receive, send)
        path = scope.get("path", "")
        extra = [(b"x-content-type-options", b"nosniff"), (b"referrer-policy", b"no-referrer")]
        if not path.startswith(_DOCS_PATHS):
            extra += [(b"content-security-policy", CSP.encode()), (b"x-frame-options", b"DENY")]
        elif path in ("/docs", "/redoc"):
            extra.append((b"content-security-policy", DOCS_CSP.encode()))

        async def send_with_headers(message):
            if message["type"] == "http.response.start":
                have = {k.lower() for k, _ in message.get("headers", [])}
                message["headers"] = list(message.get("headers", [])) + [(k, v) for k, v in extra if k not in have]
            await send(message)

        await self.app(scope, receive, send_with_headers)


def create_app(settings: Settings | None = None, *, client: Any = None, start_runner: bool = True) -> FastAPI:
    """The service application.

    client: an existing distributed.Client to use (not closed at shutdown), e.g. one
    shared by tests; default: the runner connects with workflows.cluster.get_client.
    start_runner: False gives an API that queues runs without executing them (for
    input tests).
    """
    settings = settings if settings is not None else Settings()

    @asynccontextmanager
    async def lifespan(app: FastAPI):
        for name in SECRET_ENV:  # the settings hold the token; children (Dask workers) must not
            os.environ.pop(name, None)
        old_umask = os.umask(0o077)  # files the service and its embedded workers create: owner-only
        make_private(settings.data_dir)
        registry = Registry(settings.registry_path)
        if registry.migrated_from is not None:
            log.info("registry %s migrated from schema version %d", settings.registry_path, registry.migrated_from)
        store = Store(settings.store_root)
        runner = JobRunner(settings, registry, store, client=client)
        app.state.settings, app.state.registry, app.state.store, app.state.runner = settings, registry, store, runner
        log.info("wavetank %s starting: data in %s, %s", engine.__version__, settings.data_dir.resolve(),
                 f"scheduler {settings.scheduler}" if settings.scheduler else "embedded Dask cluster (TLS)")
        if start_runner:
            runner.start()
        try:
            yield
        finally:
            runner.stop(timeout=settings.shutdown_timeout_s)
            registry.close()
            os.umask(old_umask)
            log.info("wavetank stopped")

    app = FastAPIOffline(
        static_url=DOCS_ASSETS, default_response_class=SafeJSONResponse,
        title="wavetank", version=engine.__version__, lifespan=lifespan,
        description="A 2-D delta-SPH numerical wave tank as a validation service: submit wave and beach cases, "
                    "run resolution studies on Dask, download NetCDF gauges and MAE reports. "
                    "Write endpoints need `Authorization: Bearer <token>` when the service has a token.",
    )
    # Settings are reachable before the lifespan runs (dependencies read app.state).
    app.state.settings = settings

    if settings.cors_origins:
        from fastapi.middleware.cors import CORSMiddleware

        app.add_middleware(CORSMiddleware, allow_origins=settings.cors_origins, allow_credentials=False,
                           allow_methods=["GET", "POST", "DELETE"], allow_headers=["Authorization", "Content-Type"])
    # Outermost: the Host and Origin checks answer before anything else runs (service/api/guards.py).
    app.add_middleware(RequestGuard, settings=settings)

    app.add_middleware(SecurityHeaders)

    # Error answers echo what the client sent: clean() makes any string renderable (lone surrogates).
    @app.exception_handler(StarletteHTTPException)
    async def http_error(request: Request, exc: StarletteHTTPException):
        return SafeJSONResponse({"detail": clean(exc.detail)}, status_code=exc.status_code, headers=exc.headers)

    @app.exception_handler(RequestValidationError)
    async def request_validation_error(request: Request, exc: RequestValidationError):
        detail = [{"loc": [p if isinstance(p, int) else str(p) for p in e.get("loc", ())],
                   "msg": str(e.get("msg", "")), "type": str(e.get("type", ""))} for e in exc.errors()]
        return SafeJSONResponse({"detail": clean(detail)}, status_code=422)

    @app.exception_handler(Exception)
    async def internal_error(request: Request, exc: Exception):
        log.exception("unhandled error on %s %s", request.method, request.url.path)
        return SafeJSONResponse({"detail": "internal error; the service log has the traceback"}, status_code=500)

    for module in (health, cases, runs, studies, plan):
        app.include_router(module.router)

    app.mount("/static", StaticFiles(directory=STATIC_DIR), name="static")

    @app.get("/", include_in_schema=False)
    def dashboard() -> FileResponse:
        return FileResponse(STATIC_DIR / "index.html", media_type="text/html")

    @app.get("/api", include_in_schema=False)
    def api_root() -> dict:
        return {"service": "wavetank", "version": engine.__version__, "docs": "/docs",
                "endpoints": ["/api/health", "/api/cases", "/api/runs", "/api/studies", "/api/plan"]}

    return app
