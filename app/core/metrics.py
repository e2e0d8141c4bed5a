"""Prometheus metrics of one service process (its own registry, so apps do not collide).

- ``srm_http_requests_total{method, route, status}`` and
  ``srm_http_request_duration_seconds{method, route}``: by route template (``/v1/plan``), not
  by raw path; unmatched paths count as ``route="unmatched"``.
- ``srm_solve_seconds{kind}``: worker-side time of each task [s]; ``srm_solver_seconds``: time
  inside IPOPT per plan [s]; ``srm_solver_status_total{status}``: plan outcomes.
- ``srm_pool_workers``, ``srm_pool_workers_ready``, ``srm_pool_busy``, ``srm_pool_queue_depth``,
  ``srm_pool_queue_wait_seconds``, ``srm_pool_rejected_total``, ``srm_pool_worker_restarts_total``,
  ``srm_pool_worker_crashes_total``, ``srm_pool_worker_timeouts_total``,
  ``srm_pool_worker_memory_kills_total``, ``srm_pool_worker_peak_rss_bytes``,
  ``srm_pool_draining``.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from prometheus_client import (
    CollectorRegistry,
    Counter,
    Gauge,
    Histogram,
    disable_created_metrics,
    generate_latest,
)
from prometheus_client.core import CounterMetricFamily
from prometheus_client.registry import Collector

LATENCY_BUCKETS = (0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 0.5, 1, 2.5, 5, 10, 30, 60, 120)
SOLVE_BUCKETS = (0.01, 0.025, 0.05, 0.1, 0.25, 0.5, 1, 2, 5, 10, 20, 30, 60, 120, 300)


class _PoolCounters(Collector):
    """Counters read from the pool's own statistics at scrape time."""

    def __init__(self, read: Callable[[], dict[str, int]]) -> None:
        self._read = read

    def collect(self) -> Any:
        stats = self._read()
        for name, help_text in (
            ("rejected", "requests refused with 503 overloaded"),
            ("worker_restarts", "worker processes started to replace one"),
            ("worker_crashes", "workers that died while running a task"),
            ("worker_timeouts", "workers killed past a task's hard timeout"),
            ("worker_memory_kills", "workers killed over SRM_WORKER_MEMORY while running a task"),
        ):
            fam = CounterMetricFamily(f"srm_pool_{name}", help_text)
            fam.add_metric([], stats.get(name, 0))
            yield fam


class Metrics:
    """The collectors of one app."""

    def __init__(self) -> None:
        disable_created_metrics()  # type: ignore[no-untyped-call]  # no *_created series
        self.registry = CollectorRegistry()
        r = self.registry
        self.requests = Counter(
            "srm_http_requests", "HTTP requests", ["method", "route", "status"], registry=r
        )
        self.latency = Histogram(
            "srm_http_request_duration_seconds",
            "HTTP request latency [s]",
            ["method", "route"],
            buckets=LATENCY_BUCKETS,
            registry=r,
        )
        self.solve = Histogram(
            "srm_solve_seconds",
            "worker-side time of a task [s]",
            ["kind"],
            buckets=SOLVE_BUCKETS,
            registry=r,
        )
        self.solver = Histogram(
            "srm_solver_seconds",
            "time inside the solver per plan [s]",
            buckets=SOLVE_BUCKETS,
            registry=r,
        )
        self.solver_status = Counter(
            "srm_solver_status", "plan outcomes by planner status", ["status"], registry=r
        )
        self.queue_wait = Histogram(
            "srm_pool_queue_wait_seconds",
            "time a job waited for a worker [s]",
            buckets=LATENCY_BUCKETS,
            registry=r,
        )
        self.workers = Gauge("srm_pool_workers", "configured worker processes", registry=r)
        self.workers_ready = Gauge("srm_pool_workers_ready", "workers serving", registry=r)
        self.busy = Gauge("srm_pool_busy", "workers running a task", registry=r)
        self.queue_depth = Gauge("srm_pool_queue_depth", "jobs waiting for a worker", registry=r)
        self.peak_rss = Gauge(
            "srm_pool_worker_peak_rss_bytes",
            "largest resident memory of a worker running a task (sampled with a memory limit)",
            registry=r,
        )
        self.draining = Gauge(
            "srm_pool_draining", "1 while the service drains after SIGTERM", registry=r
        )

    def bind_pool(self, pool: Any) -> None:
        """Read the pool gauges and counters from ``pool`` at scrape time."""
        self.workers.set_function(lambda: float(pool.size))
        self.workers_ready.set_function(lambda: float(pool.workers_ready))
        self.busy.set_function(lambda: float(pool.busy))
        self.queue_depth.set_function(lambda: float(pool.queued))
        self.peak_rss.set_function(lambda: float(pool.stats.peak_rss))
        self.draining.set_function(lambda: float(pool.draining))

        def read() -> dict[str, int]:
            s = pool.stats
            return {
                "rejected": s.rejected,
                "worker_restarts": s.restarts,
                "worker_crashes": s.crashes,
                "worker_timeouts": s.timeouts,
                "worker_memory_kills": s.memory_kills,
            }

        self.registry.register(_PoolCounters(read))

    def render(self) -> bytes:
        """The text exposition format."""
        return generate_latest(self.registry)
