"""ASGI middleware counting and timing every HTTP request per route template.

The ``route`` label is the template the request matched (``/experiments/{experiment_id}``),
never the raw path, so experiment ids do not turn into new time series; a request that matches
no route is labelled ``unmatched``. Likewise a method outside the standard ones is ``other``.
"""

from __future__ import annotations

import re
import time

from fastapi import FastAPI
from prometheus_client import Counter, Histogram
from starlette.routing import Mount, compile_path
from starlette.types import ASGIApp, Message, Receive, Scope, Send

UNMATCHED = "unmatched"
#: The method label's values; any other token a client sends counts as ``other``.
METHODS = frozenset({"GET", "HEAD", "POST", "PUT", "PATCH", "DELETE", "OPTIONS"})


class RequestMetrics:
    def __init__(
        self, app: ASGIApp, templates: RouteTemplates, requests: Counter, latency: Histogram
    ) -> None:
        self.app = app
        self.templates = templates
        self.requests = requests
        self.latency = latency

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        started = time.perf_counter()
        status = 500  # what the client gets when the app raises before answering

        async def send_status(message: Message) -> None:
            nonlocal status
            if message["type"] == "http.response.start":
                status = int(message["status"])
            await send(message)

        try:
            await self.app(scope, receive, send_status)
        finally:
            method = scope["method"] if scope["method"] in METHODS else "other"
            labels = (method, route_template(scope, self.templates), str(status))
            self.requests.labels(*labels).inc()
            self.latency.labels(*labels).observe(time.perf_counter() - started)


class RouteTemplates:
    """The app's path templates, to name a request answered before routing (the body-size
    limit's 413): the paths of its OpenAPI schema and its mounts, compiled on first use."""

    def __init__(self, app: FastAPI) -> None:
        self._app = app
        self._compiled: list[tuple[re.Pattern[str], str, frozenset[str]]] | None = None

    def match(self, scope: Scope) -> str | None:
        if self._compiled is None:
            self._compiled = self._compile()
        path, method = scope["path"], scope["method"]
        partial = None
        for regex, template, methods in self._compiled:
            if regex.match(path):
                if not methods or method in methods:
                    return template
                partial = partial or template
        return partial

    def _compile(self) -> list[tuple[re.Pattern[str], str, frozenset[str]]]:
        compiled = [
            (compile_path(path)[0], path, frozenset(method.upper() for method in item))
            for path, item in self._app.openapi().get("paths", {}).items()
        ]
        for route in self._app.routes:
            if isinstance(route, Mount):
                compiled.append((route.path_regex, route.path + "/{path}", frozenset()))
        return compiled


def route_template(scope: Scope, templates: RouteTemplates) -> str:
    """The path template of the route that served (or would serve) the request."""
    route = scope.get("route")
    if isinstance(route, Mount):
        return route.path + "/{path}"
    path = getattr(route, "path", None)
    if isinstance(path, str):
        return path
    # Not routed: answered before routing, or no route matches.
    return templates.match(scope) or UNMATCHED
