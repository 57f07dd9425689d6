"""The service's Prometheus metrics, one registry per app.

:func:`install_metrics` (called by the app factory) makes a ``CollectorRegistry`` for the app,
never the process-global one, so several apps in one process (tests) keep separate counts. It
holds the process and Python collectors of ``prometheus_client``, the request counter and
latency histogram fed by :class:`~server.api.metrics.requests.RequestMetrics`, and the
collectors reading storage and Redis at scrape time. ``GET /metrics`` renders it with
:func:`exposition`.
"""

from __future__ import annotations

from dataclasses import dataclass

from fastapi import FastAPI
from prometheus_client import (
    CONTENT_TYPE_PLAIN_0_0_4,
    CollectorRegistry,
    Counter,
    GCCollector,
    Histogram,
    PlatformCollector,
    ProcessCollector,
    generate_latest,
)

from server.api.metrics.collectors import DispatchCollector, ExperimentCollector
from server.api.metrics.requests import RequestMetrics, RouteTemplates
from server.settings import Settings

CONTENT_TYPE = CONTENT_TYPE_PLAIN_0_0_4
REQUEST_LABELS = ("method", "route", "status")


@dataclass(frozen=True)
class AppMetrics:
    registry: CollectorRegistry
    requests: Counter
    latency: Histogram


def install_metrics(app: FastAPI, settings: Settings) -> AppMetrics:
    """A registry for ``app`` (kept in ``app.state.metrics``) and its request middleware.

    Call it after the other middleware so it is the outermost and counts every answer,
    the body-size limit's 413 included.
    """
    registry = CollectorRegistry()
    ProcessCollector(registry=registry)
    PlatformCollector(registry=registry)
    GCCollector(registry=registry)
    requests = Counter(
        "umevo_http_requests",
        "HTTP requests answered, by method, route template and status code.",
        REQUEST_LABELS,
        registry=registry,
    )
    latency = Histogram(
        "umevo_http_request_duration_seconds",
        "Time from receiving an HTTP request to the end of its answer, by method, route "
        "template and status code.",
        REQUEST_LABELS,
        registry=registry,
    )
    registry.register(ExperimentCollector(lambda: app.state.storage))
    registry.register(DispatchCollector(settings))
    metrics = AppMetrics(registry, requests, latency)
    app.state.metrics = metrics
    app.add_middleware(
        RequestMetrics, templates=RouteTemplates(app), requests=requests, latency=latency
    )
    return metrics


def exposition(metrics: AppMetrics) -> bytes:
    """Every metric of the app in the Prometheus text format 0.0.4."""
    return generate_latest(metrics.registry)
