"""Structured JSON logs with a request id, and per-route request metrics.

Every HTTP request gets an id: the caller's ``X-Request-ID`` when it is a
short printable token, a fresh UUID otherwise. The id is echoed in the
response's ``X-Request-ID`` header, set in a context variable for the
duration of the request (so every log line written while serving it carries
it) and passed to worker processes with their tasks.

:class:`RequestContextMiddleware` is a pure ASGI middleware: it also writes
one access-log line per request and records counts and latencies by route
template (``/v1/models/{model_id}``, never the raw path, so the metric's
cardinality stays bounded).
"""

from __future__ import annotations

import contextvars
import json
import logging
import re
import sys
import threading
import time
import uuid
from collections.abc import Iterable
from datetime import UTC, datetime
from typing import Any

from starlette.types import ASGIApp, Message, Receive, Scope, Send

request_id_var: contextvars.ContextVar[str | None] = contextvars.ContextVar("knotwork_request_id", default=None)

#: Caller-chosen request ids are kept only if they look like ids (no spaces, no control characters).
_REQUEST_ID = re.compile(r"^[A-Za-z0-9._:\-]{1,128}$")

#: Histogram buckets of request latency, seconds.
LATENCY_BUCKETS = (0.001, 0.0025, 0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 0.5, 1.0, 2.5, 5.0, 10.0, 30.0)

# Record attributes that are not ``extra`` fields (uvicorn's ``color_message`` is terminal decoration).
_RESERVED = frozenset(vars(logging.LogRecord("", 0, "", 0, "", None, None))) | {"message", "asctime", "color_message"}


class JSONFormatter(logging.Formatter):
    """One JSON object per line: time, level, logger, message, request_id and any ``extra`` fields."""

    def format(self, record: logging.LogRecord) -> str:
        entry: dict[str, Any] = {
            "time": datetime.fromtimestamp(record.created, UTC).isoformat(timespec="milliseconds"),
            "level": record.levelname.lower(),
            "logger": record.name,
            "message": record.getMessage(),
        }
        request_id = getattr(record, "request_id", None) or request_id_var.get()
        if request_id:
            entry["request_id"] = request_id
        for key, value in record.__dict__.items():
            if key not in _RESERVED and key != "request_id" and not key.startswith("_"):
                entry[key] = value
        if record.exc_info:
            entry["exception"] = self.formatException(record.exc_info)
        return json.dumps(entry, default=str)


def configure_logging(level: str = "INFO", stream: Any = None) -> None:
    """Send the ``knotwork`` and ``uvicorn`` loggers to ``stream`` (stderr) as JSON lines."""
    handler = logging.StreamHandler(stream or sys.stderr)
    handler.setFormatter(JSONFormatter())
    for name in ("knotwork", "uvicorn", "uvicorn.error"):
        logger = logging.getLogger(name)
        logger.handlers[:] = [handler]
        logger.setLevel(level)
        logger.propagate = False
    # uvicorn's own access log is replaced by ours (it carries the request id and route).
    logging.getLogger("uvicorn.access").disabled = True


def new_request_id(candidate: str | None) -> str:
    """The caller's id when it is a plain token, else a new UUID4 hex."""
    if candidate and _REQUEST_ID.match(candidate):
        return candidate
    return uuid.uuid4().hex


class RequestMetrics:
    """Request counts and a latency histogram by (method, route, status) and (method, route)."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self.counts: dict[tuple[str, str, int], int] = {}
        self.latency: dict[tuple[str, str], list[float]] = {}  # bucket counts, then sum, then count

    def observe(self, method: str, route: str, status: int, seconds: float) -> None:
        with self._lock:
            key = (method, route, status)
            self.counts[key] = self.counts.get(key, 0) + 1
            hist = self.latency.get((method, route))
            if hist is None:
                hist = self.latency[(method, route)] = [0.0] * (len(LATENCY_BUCKETS) + 2)
            for i, bound in enumerate(LATENCY_BUCKETS):
                if seconds <= bound:
                    hist[i] += 1
            hist[-2] += seconds
            hist[-1] += 1

    def render(self) -> Iterable[str]:
        """Prometheus text exposition lines."""
        with self._lock:
            counts = dict(self.counts)
            latency = {k: list(v) for k, v in self.latency.items()}
        yield "# HELP knotwork_http_requests_total HTTP requests by method, route template and status."
        yield "# TYPE knotwork_http_requests_total counter"
        for (method, route, status), value in sorted(counts.items()):
            labels = f'method="{method}",route="{_escape(route)}",status="{status}"'
            yield f"knotwork_http_requests_total{{{labels}}} {value}"
        yield "# HELP knotwork_http_request_duration_seconds HTTP request latency by method and route template."
        yield "# TYPE knotwork_http_request_duration_seconds histogram"
        for (method, route), hist in sorted(latency.items()):
            labels = f'method="{method}",route="{_escape(route)}"'
            for i, bound in enumerate(LATENCY_BUCKETS):
                yield f'knotwork_http_request_duration_seconds_bucket{{{labels},le="{bound}"}} {int(hist[i])}'
            yield f'knotwork_http_request_duration_seconds_bucket{{{labels},le="+Inf"}} {int(hist[-1])}'
            yield f"knotwork_http_request_duration_seconds_sum{{{labels}}} {hist[-2]:.6f}"
            yield f"knotwork_http_request_duration_seconds_count{{{labels}}} {int(hist[-1])}"


def _escape(value: str) -> str:
    return value.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n")


class RequestContextMiddleware:
    """Request id, access log and request metrics (a pure ASGI middleware, no body buffering)."""

    def __init__(self, app: ASGIApp, metrics: RequestMetrics) -> None:
        self.app = app
        self.metrics = metrics
        self.log = logging.getLogger("knotwork.access")

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        supplied = None
        for name, value in scope.get("headers", ()):
            if name == b"x-request-id":
                supplied = value.decode("latin-1")
                break
        request_id = new_request_id(supplied)
        scope.setdefault("state", {})["request_id"] = request_id
        token = request_id_var.set(request_id)
        status = 500
        start = time.perf_counter()
        header = (b"x-request-id", request_id.encode("ascii"))

        async def send_with_id(message: Message) -> None:
            nonlocal status
            if message["type"] == "http.response.start":
                status = int(message["status"])
                headers = [h for h in message.get("headers", ()) if h[0].lower() != b"x-request-id"]
                headers.append(header)
                message = {**message, "headers": headers}
            await send(message)

        try:
            await self.app(scope, receive, send_with_id)
        finally:
            elapsed = time.perf_counter() - start
            route = scope.get("route")
            template = getattr(route, "path", None) or "unmatched"
            method = scope.get("method", "")
            self.metrics.observe(method, template, status, elapsed)
            self.log.info(
                "%s %s %d",
                method,
                scope.get("path", ""),
                status,
                extra={
                    "route": template,
                    "status": status,
                    "duration_ms": round(elapsed * 1000, 3),
                    "client": (scope.get("client") or ("", 0))[0],
                },
            )
            request_id_var.reset(token)


class Counters:
    """Named monotonic counters (cache hits, unhandled errors...), rendered as Prometheus counters."""

    def __init__(self, **help_texts: str) -> None:
        self._lock = threading.Lock()
        self._help = dict(help_texts)
        self._values: dict[str, int] = dict.fromkeys(help_texts, 0)

    def increment(self, name: str, amount: int = 1) -> None:
        with self._lock:
            self._values[name] = self._values.get(name, 0) + amount

    def get(self, name: str) -> int:
        with self._lock:
            return self._values.get(name, 0)

    def render(self, prefix: str = "knotwork_") -> Iterable[str]:
        with self._lock:
            values = dict(self._values)
        for name, value in sorted(values.items()):
            yield f"# HELP {prefix}{name}_total {self._help.get(name, name)}"
            yield f"# TYPE {prefix}{name}_total counter"
            yield f"{prefix}{name}_total {value}"


class ErrorCounter:
    """Adapter the catch-all error handler increments (``app.state.unhandled_errors``)."""

    def __init__(self, counters: Counters, name: str = "unhandled_errors") -> None:
        self.counters = counters
        self.name = name

    def increment(self) -> None:
        self.counters.increment(self.name)
