"""The Knotwork REST application: ``create_app(settings) -> FastAPI``.

One app instance owns its services (storage, worker pool, job runner,
metrics) through ``app.state.services``; nothing is global, so tests build
as many apps as they like. The lifespan starts the worker processes (in the
background: ``/healthz`` says ``degraded`` until one is up) and the job
runner, and stops both on shutdown.

Middleware, outermost first: request id + access log + metrics, API key,
body size limit, body deadlines (the deadlines of request heads and the
connection limit are the server's: :mod:`service.api.serving`). Routers are one list, :data:`ROUTERS`; adding a domain
(the playground's ``plots`` router, issue 7) is one line there.
"""

from __future__ import annotations

import gc
import hmac
import threading
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager
from typing import Any

from fastapi import APIRouter, FastAPI
from fastapi.openapi.utils import get_openapi
from starlette.concurrency import run_in_threadpool
from starlette.types import ASGIApp, Receive, Scope, Send

from service.api.deps import Services
from service.api.errors import (
    BodyLimitMiddleware,
    BodyMemory,
    BodyTimeoutMiddleware,
    JSONBodyLimits,
    error_response,
    execution_error,
    install_handlers,
)
from service.api.routers import conversions, curves, exports, health, kernel, models, plots, surfaces
from service.api.web import mount_playground
from service.execution import create_backend
from service.execution.contract import JobBackendUnavailable
from service.logging import Counters, ErrorCounter, RequestContextMiddleware, RequestMetrics, configure_logging
from service.settings import Settings, knotwork_version
from service.storage import storage_from_url
from service.tasks import runtime

#: Every router of the API, in the order the docs list them.
ROUTERS: list[APIRouter] = [
    health.router,
    curves.router,
    surfaces.router,
    kernel.router,
    models.router,
    exports.router,
    conversions.router,
    plots.router,
]

#: Paths open without the API key.
OPEN_PATHS = frozenset({"/healthz"})

#: The playground's static files (the page, its modules, three.js) are open too: a browser cannot send
#: a header when it loads a page. The page asks for the key and sends it with every API call it makes.
OPEN_STATIC = frozenset({"/"})
OPEN_STATIC_PREFIXES = ("/playground/", "/vendor/")


def is_open(path: str) -> bool:
    """True for the paths served without the API key."""
    return path in OPEN_PATHS or path in OPEN_STATIC or path.startswith(OPEN_STATIC_PREFIXES)

#: Multipart framing allowed on top of the upload limit (boundaries, part headers, form fields).
MULTIPART_OVERHEAD = 256 * 1024

DESCRIPTION = """\
Knotwork's own NURBS kernel and CAD exchange over HTTP.

* **Kernel** (synchronous): evaluate, interpolate and approximate curves, exact circles and arcs,
  knot insertion, surfaces of revolution, tessellation.
* **Models**: store geometry (content-addressed ids), export it as STEP, IGES, BREP, STL, OBJ, PLY,
  glTF (GLB), 3MF, AMF, VRML; exports are cached.
* **Conversions** (asynchronous jobs): upload a STEP/IGES/BREP/STL/... file, poll the job, download the result.

Errors are `{"error": {"code", "message", "field"}}`; `field` names the request field at fault.
When the server has an API key, send it as `X-API-Key` (every API route but `/healthz`; the
playground's page and static files load without it and the page asks for the key).
"""


class APIKeyMiddleware:
    """401 unless ``X-API-Key`` matches (constant-time compare); ``/healthz`` and the playground's files stay open."""

    def __init__(self, app: ASGIApp, key: str | None) -> None:
        self.app = app
        self.key = None if key is None else key.encode("utf-8")

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if self.key is None or scope["type"] != "http" or is_open(scope.get("path", "")):
            await self.app(scope, receive, send)
            return
        supplied = b""
        for name, value in scope.get("headers", ()):
            if name == b"x-api-key":
                supplied = value
                break
        if not hmac.compare_digest(supplied, self.key):
            response = error_response(401, "unauthorized", "a valid X-API-Key header is required", "X-API-Key")
            await response(scope, receive, send)
            return
        await self.app(scope, receive, send)


def brep_body_components() -> dict[str, Any]:
    """``BREP_BODY_SCHEMA`` (:mod:`geometry.brep`) as OpenAPI components: ``BRepBody`` and its ``$defs``, each
    ``BRepBody_<name>``, references rewritten to point at them."""
    import json

    from geometry.brep import BREP_BODY_SCHEMA

    text = json.dumps(BREP_BODY_SCHEMA).replace('"#/$defs/', '"#/components/schemas/BRepBody_')
    schema = json.loads(text)
    definitions = schema.pop("$defs", {})
    schema.pop("$schema", None)
    return {"BRepBody": schema, **{f"BRepBody_{name}": value for name, value in definitions.items()}}


def _openapi(app: FastAPI) -> dict[str, Any]:
    if app.openapi_schema:
        return app.openapi_schema
    document = get_openapi(
        title=app.title,
        version=app.version,
        description=app.description,
        routes=app.routes,
        tags=app.openapi_tags,
    )
    document.setdefault("components", {}).setdefault("schemas", {}).update(brep_body_components())
    document["components"]["securitySchemes"] = {
        "ApiKey": {
            "type": "apiKey",
            "in": "header",
            "name": "X-API-Key",
            "description": "Required on every route but /healthz when the server is started with "
            "KNOTWORK_API_KEY; not needed otherwise.",
        },
    }
    for path, operations in document.get("paths", {}).items():
        if path in OPEN_PATHS:
            continue
        for operation in operations.values():
            operation["security"] = [{"ApiKey": []}, {}]
    app.openapi_schema = document
    return document


def _freeze_long_lived_objects() -> None:
    """Move every object alive now (modules, the app, numba's compiled code) out of the collector's reach.

    They live as long as the process; without this each full collection walks them all. Measured here
    with wrk on ``curves/interpolate``: collections over them were the latency spikes, p99 12.5 ms at
    one client with the collector as it is, 1.9 ms without collections.
    """
    gc.collect()
    gc.freeze()


def _warm_up() -> None:
    runtime.warm_up(opencascade=False)
    _freeze_long_lived_objects()


def create_app(settings: Settings | None = None) -> FastAPI:
    """A ready-to-serve app; workers start with its lifespan (``uvicorn`` or ``TestClient`` as a context)."""
    settings = settings or Settings()
    configure_logging(settings.log_level)
    storage = storage_from_url(settings.storage_url, settings.storage_dir)
    backend = create_backend(settings, storage)
    pool = backend.executor
    counters = Counters(
        export_cache_hits="Exports served from the cache.",
        export_cache_misses="Exports that ran an exporter.",
        export_inflight_joins="Export requests that waited for an identical export already running.",
        mesh_cache_hits="JSON meshes served from the cache.",
        unhandled_errors="Requests that ended in the catch-all 500 handler (should stay 0).",
    )
    services = Services(
        settings=settings,
        storage=storage,
        pool=pool,
        runner=backend.runner,
        metrics=RequestMetrics(),
        counters=counters,
        backend=backend.name,
    )

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        settings.data_dir.mkdir(parents=True, exist_ok=True)
        settings.tmp_dir.mkdir(parents=True, exist_ok=True)
        services.runner.start()
        _freeze_long_lived_objects()
        if settings.prestart_workers:
            pool.start()
            # Load the kernel's compiled code (numba's cache) now, not on the first request's clock,
            # then freeze what that created too.
            threading.Thread(target=_warm_up, name="knotwork-kernel-warmup", daemon=True).start()
        try:
            yield
        finally:
            await run_in_threadpool(pool.stop)
            services.runner.stop()

    app = FastAPI(
        title="Knotwork",
        version=knotwork_version(),
        description=DESCRIPTION,
        lifespan=lifespan,
        docs_url="/docs",
        redoc_url=None,
        openapi_url="/openapi.json",
        openapi_tags=[
            {"name": "health", "description": "Liveness, versions, metrics."},
            {"name": "curves", "description": "Curve evaluation, fitting, primitives and knot operations."},
            {"name": "surfaces", "description": "Surfaces of revolution and surface evaluation."},
            {"name": "kernel", "description": "Tessellation, and cross-checks against OpenCascade."},
            {"name": "models", "description": "Stored geometry, addressed by content."},
            {"name": "exports", "description": "Models as files (cached)."},
            {"name": "conversions", "description": "Uploads converted by jobs."},
        ],
    )
    app.state.services = services
    app.state.unhandled_errors = ErrorCounter(counters)
    app.state.json_limits = JSONBodyLimits(settings.body_item_limit)
    for router in ROUTERS:
        app.include_router(router)
    if settings.test_tasks:
        app.include_router(conversions.test_router)
    mount_playground(app)  # GET / (the playground), /playground/*, /vendor/three/*

    install_handlers(app)

    async def backend_unavailable(request: Any, exc: Exception) -> Any:
        # The scale-out job store (Redis) is down: reading jobs answers 503, the kernel routes go on.
        error = execution_error(exc)
        headers = dict(error.headers or {}) or None
        return error_response(error.status_code, error.code, error.message, error.field, headers)

    app.add_exception_handler(JobBackendUnavailable, backend_unavailable)

    def body_limit(path: str) -> int:
        if path == "/v1/conversions":
            return settings.max_upload_bytes + MULTIPART_OVERHEAD
        return settings.body_limit

    # add_middleware wraps: the last added is the outermost.
    app.add_middleware(BodyTimeoutMiddleware, idle=settings.body_timeout, min_rate=settings.body_min_rate)
    app.add_middleware(
        BodyLimitMiddleware,
        limit_for=body_limit,
        memory=BodyMemory(settings.body_memory_limit),
        in_memory=lambda path: path != "/v1/conversions",  # uploads stream to disk
    )
    app.add_middleware(APIKeyMiddleware, key=settings.api_key_value)
    app.add_middleware(RequestContextMiddleware, metrics=services.metrics)
    app.openapi = lambda: _openapi(app)  # type: ignore[method-assign]
    return app
