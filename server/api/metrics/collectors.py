"""Metrics read at scrape time: experiments and evaluations from storage, dispatch from Redis.

Each collector answers ``collect()`` with values read at scrape time; nothing here counts
events as they happen. The storage's figures are kept between writes like the dashboard's
reads (server/api/read_cache.py): rescraped before the storage's write epoch moves and within
its TTL, they are not read again.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from datetime import UTC, datetime, timedelta

from prometheus_client.core import CounterMetricFamily, GaugeMetricFamily
from prometheus_client.metrics_core import Metric

from server.api.read_cache import TTL_S
from server.api.services.system import redis_connection
from server.settings import Settings
from server.storage.base import Storage
from server.storage.records import ExperimentRecord, ExperimentStatus

log = logging.getLogger("umevo.api")

RATE_WINDOW_S = 60.0
_SCAN_PAGE = 200


@dataclass(frozen=True)
class Tally:
    """What one experiment contributed: all its evaluations and those of generations
    completed in the rate window."""

    evaluations: int
    recent: int


@dataclass
class SettledCache:
    """Tallies of experiments that can no longer change (final for over a rate window).

    Without it every scrape would read the whole generation history of every experiment.
    """

    tallies: dict[str, Tally] = field(default_factory=dict)
    lock: threading.Lock = field(default_factory=threading.Lock)


@dataclass(frozen=True)
class _Kept:
    storage: Storage
    epoch: int
    read_at: float
    families: list[Metric]


class ExperimentCollector:
    """``umevo_experiments{status}``, ``umevo_evaluations_total``,
    ``umevo_evaluations_per_second``, ``umevo_rejected_results_total{reason}`` and
    ``umevo_quarantined_workers``."""

    def __init__(
        self,
        storage: Callable[[], Storage | None],
        *,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self._storage = storage
        self._clock = clock
        self._cache = SettledCache()
        self._kept: _Kept | None = None

    def describe(self) -> Iterable[Metric]:
        return _experiment_families()

    def collect(self) -> Iterable[Metric]:
        storage = self._storage()
        if storage is None:  # not started (lifespan) yet: nothing to read
            return []
        epoch, now = storage.write_epoch(), self._clock()  # before reading, as the read cache
        kept = self._kept
        if (
            kept is not None
            and kept.storage is storage
            and kept.epoch == epoch
            and now - kept.read_at < TTL_S
        ):
            return kept.families
        families = self._read(storage)
        self._kept = _Kept(storage, epoch, now, families)
        return families

    def _read(self, storage: Storage) -> list[Metric]:
        experiments, evaluations, rate, rejected, quarantined = _experiment_families()
        since = datetime.now(UTC) - timedelta(seconds=RATE_WINDOW_S)
        total = recent = 0
        # One pass over the experiments counts them by status too (no query per status).
        by_status = dict.fromkeys(ExperimentStatus, 0)
        for record in _all_experiments(storage):
            by_status[record.status] += 1
            tally = self._tally(storage, record, since)
            total += tally.evaluations
            recent += tally.recent
        for status, count in by_status.items():
            experiments.add_metric([status.value], count)
        evaluations.add_metric([], total)
        rate.add_metric([], recent / RATE_WINDOW_S)
        # Every refusal is a row of its own, counted under its kind (records.rejection_kind).
        for kind, count in storage.count_rejected_by_kind().items():
            rejected.add_metric([kind], count)
        quarantined.add_metric([], len({q.worker for q in storage.quarantined_workers()}))
        return [experiments, evaluations, rate, rejected, quarantined]

    def _tally(self, storage: Storage, record: ExperimentRecord, since: datetime) -> Tally:
        with self._cache.lock:
            cached = self._cache.tallies.get(record.id)
        if cached is not None:
            return cached
        total = recent = 0
        for generation in storage.generation_history(record.id):
            total += generation.evaluations
            if generation.finished_at is not None and generation.finished_at >= since:
                recent += generation.evaluations
        tally = Tally(total, recent)
        settled = record.finished_at is not None and record.finished_at < since
        if record.status.is_final and settled:
            with self._cache.lock:
                self._cache.tallies[record.id] = Tally(total, 0)
        return tally


def _experiment_families() -> tuple[
    GaugeMetricFamily,
    CounterMetricFamily,
    GaugeMetricFamily,
    CounterMetricFamily,
    GaugeMetricFamily,
]:
    return (
        GaugeMetricFamily("umevo_experiments", "Experiments by status.", labels=["status"]),
        CounterMetricFamily("umevo_evaluations", "Individuals evaluated, over all experiments."),
        GaugeMetricFamily(
            "umevo_evaluations_per_second",
            "Evaluations per second in generations completed during the last minute.",
        ),
        CounterMetricFamily(
            "umevo_rejected_results",
            "Worker results the coordinator refused, each counted, over all experiments, by "
            "reason: "
            "disproved by re-evaluation (verification), from a quarantined worker "
            "(quarantined), or malformed (invalid).",
            labels=["reason"],
        ),
        GaugeMetricFamily(
            "umevo_quarantined_workers",
            "Workers quarantined for at least one experiment: a result of theirs did not "
            "survive the coordinator's re-evaluation.",
        ),
    )


def _all_experiments(storage: Storage) -> Iterable[ExperimentRecord]:
    """Each experiment once, even when one created meanwhile shifts the pages (newest first)."""
    offset = 0
    seen: set[str] = set()
    while True:
        page = storage.list_experiments(limit=_SCAN_PAGE, offset=offset)
        for record in page.items:
            if record.id not in seen:
                seen.add(record.id)
                yield record
        offset += len(page.items)
        if not page.items or offset >= page.total:
            return


class DispatchCollector:
    """``umevo_queue_depth``, ``umevo_live_workers`` and, with Redis, ``umevo_redis_up``."""

    def __init__(self, settings: Settings) -> None:
        self._settings = settings

    def describe(self) -> Iterable[Metric]:
        return _dispatch_families(redis=bool(self._settings.redis_url))

    def collect(self) -> Iterable[Metric]:
        settings = self._settings
        depth, live, up = 0, settings.workers, 0
        if settings.redis_url:
            try:
                from rq import Queue

                from server.execution.rq_workers import live_workers

                with redis_connection(settings.redis_url) as client:
                    depth = int(Queue(settings.queue, connection=client).count)
                    live = len(live_workers(client))
                up = 1
            except Exception as exc:
                log.warning("metrics: redis unreachable", exc_info=exc)
                depth, live = 0, 0
        families = _dispatch_families(redis=bool(settings.redis_url))
        for family, value in zip(families, (depth, live, up), strict=False):
            family.add_metric([], value)
        return families


def _dispatch_families(*, redis: bool) -> list[GaugeMetricFamily]:
    families = [
        GaugeMetricFamily(
            "umevo_queue_depth", "Evaluation jobs waiting in the RQ queue (0 without Redis)."
        ),
        GaugeMetricFamily("umevo_live_workers", "RQ workers alive, or local evaluation processes."),
    ]
    if redis:
        families.append(GaugeMetricFamily("umevo_redis_up", "1 when Redis answered this scrape."))
    return families
