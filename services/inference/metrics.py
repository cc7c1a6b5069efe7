"""``GET /metrics``: the service's counters in the Prometheus text format (prometheus-client).

One registry per app (so tests can run several apps in one process). The hot path touches
pre-bound children only: a dictionary look-up and an addition per metric.
"""
from __future__ import annotations

from prometheus_client import (
    CollectorRegistry,
    Counter,
    Gauge,
    Histogram,
    disable_created_metrics,
    generate_latest,
)
from prometheus_client.exposition import CONTENT_TYPE_LATEST

disable_created_metrics()  # no *_created series: they double the output and say little

ROUTES = ("/v1/conductivity", "/v1/model", "/v1/admin/reload", "/healthz", "/readyz",
          "/metrics", "/docs", "/openapi.json")
LATENCY_BUCKETS = (0.0005, 0.001, 0.002, 0.005, 0.01, 0.02, 0.05, 0.1, 0.2, 0.5, 1.0, 2.0, 5.0)
LAG_BUCKETS = (0.001, 0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 0.5, 1.0, 5.0)
LAG_TICK_S = 0.02  # how often the event loop's lag is sampled, s
ITEM_BUCKETS = (1, 10, 100, 1_000, 10_000, 100_000, 1_000_000)


class Metrics:
    content_type = CONTENT_TYPE_LATEST

    def __init__(self) -> None:
        self.registry = CollectorRegistry()
        r = self.registry
        self._requests = Counter("grainheat_requests", "HTTP requests by route and status",
                                 ["route", "status"], registry=r)
        self._latency = Histogram("grainheat_request_seconds", "time from the request's "
                                  "start to its answer, s", ["route"], registry=r,
                                  buckets=LATENCY_BUCKETS)
        self.items = Histogram("grainheat_items_per_request", "items per answered "
                               "conductivity request", registry=r, buckets=ITEM_BUCKETS)
        self._rejected = Counter("grainheat_rejected_items", "items of conductivity requests "
                                 "answered with a 4xx, by reason", ["reason"], registry=r)
        self._outside = Counter("grainheat_outside_validity_items", "answered items outside "
                                "the validity region, by policy", ["policy"], registry=r)
        self._withheld = Counter("grainheat_withheld_items", "items of conductivity "
                                 "requests answered 503 because the model answered K̃ ≤ 0 "
                                 "inside its validity region, which its load-time proof "
                                 "excludes (a bug or a broken runtime: alert on it)",
                                 registry=r)
        self.loop_lag = Histogram("grainheat_event_loop_lag_seconds", "how late a "
                                  f"{LAG_TICK_S * 1e3:g} ms timer of the event loop fires: "
                                  "how long every request waited for the loop (or the GIL)",
                                  registry=r, buckets=LAG_BUCKETS)
        self.swaps = Counter("grainheat_model_swaps", "successful model swaps", registry=r)
        self._model = Gauge("grainheat_model_info", "the serving model (value 1)",
                            ["sha256"], registry=r)
        self._serving: str | None = None
        self._children: dict = {}

    def request(self, route: str, status: int, seconds: float) -> None:
        label = route if route in ROUTES else "other"  # bounded: any path a client sends
        key = (label, status)                             # maps onto ROUTES or "other"
        pair = self._children.get(key)
        if pair is None:
            pair = self._children[key] = (self._requests.labels(label, str(status)),
                                          self._latency.labels(label))
        pair[0].inc()
        pair[1].observe(seconds)

    def rejected(self, reason: str, items: int) -> None:
        self._rejected.labels(reason).inc(items)

    def withheld(self, items: int) -> None:
        self._withheld.inc(items)

    def outside(self, policy: str, items: int) -> None:
        self._outside.labels(policy).inc(items)

    def serving(self, sha256: str) -> None:
        if self._serving is not None:
            self._model.remove(self._serving)
        self._model.labels(sha256).set(1)
        self._serving = sha256

    def render(self) -> bytes:
        return generate_latest(self.registry)
