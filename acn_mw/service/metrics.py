"""Prometheus metrics of a daemon (DESIGN.md §12, Operations), served at ``http://HOST:PORT/metrics``.

:class:`MetricsServer` serves prometheus-client's WSGI app on the standard library's threading
HTTP server, for a registry of this daemon only (Prometheus's text exposition format,
OpenMetrics when asked, gzip), with the process's CPU, memory and file descriptors
(``process_*``). The daemon's own figures are collected at scrape time from the counters its
parts already keep — nothing is counted twice and the sans-IO cores stay untouched by I/O:

- :class:`NodeCollector` reads an ``acn-node``: the camera core's counters
  (:meth:`acn_mw.camera.CameraCore.stats`: what layer 1 received, could not decode and dropped
  by reason; captures confirmed and failed; scheduler runs; targets and neighbours held), the
  Zenoh link's (heard, sent, dropped by the injected loss), the frame reader's, the local
  clock's and the clock task's. The snapshot is taken **on the node's event loop**, the one
  thread that changes those counters, so it is consistent; a loop that does not take it within
  :data:`SCRAPE_TIMEOUT_S` fails the scrape (HTTP 503), which Prometheus shows as the target
  down. Drive command latency is a histogram fed by the actuator client
  (:attr:`~acn_mw.layer0_sensing.actuator_client.ActuatorClient.observe`).
- :class:`PerceiverCollector` reads an ``acn perceiver``'s counters (ints its frame thread
  increments; reading them from the server's thread is safe).

Every metric is prefixed ``acn_``; the daemon's identity is in ``acn_node_info`` /
``acn_perceiver_info`` (Prometheus adds the target's ``instance`` label itself).
"""

from __future__ import annotations

import concurrent.futures
import logging
import socket
import threading
import time
from collections.abc import Callable, Iterator
from wsgiref.simple_server import WSGIRequestHandler, make_server

from prometheus_client import CollectorRegistry, Histogram, ProcessCollector, make_wsgi_app
from prometheus_client.exposition import ThreadingWSGIServer
from prometheus_client.core import CounterMetricFamily, GaugeMetricFamily, InfoMetricFamily
from prometheus_client.registry import Collector

from acn_mw.config.base import split_listen

log = logging.getLogger("acn.metrics")

SCRAPE_TIMEOUT_S = 2.0
"""How long a scrape waits for the node's loop to take its snapshot."""

DRIVE_BUCKETS = (0.0005, 0.001, 0.0025, 0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 0.5, 1.0, 2.5, 5.0)
"""Seconds: a simulated drive over a Unix socket answers in well under 1 ms, a camera over
HTTP (VAPIX, ONVIF) in tens to hundreds of ms."""

STATES = ("IDLE", "MOVING", "OBSERVATION")
"""DRofACN's states (thesis Fig. 5.2), as ``acn_camera_state{state}``."""


class NotReady(Exception):
    """A collector cannot answer now (the node's loop does not turn): the scrape gets HTTP 503."""


class MetricsServer:
    """A registry and the HTTP server that exposes it, in threads of its own (prometheus-client's
    WSGI app on the standard library's threading server); :meth:`close` stops it. A collector
    that raises :class:`NotReady` makes the scrape an HTTP 503 naming why, logged once."""

    def __init__(self, listen: str):
        self.host, self.port = split_listen(listen)
        self.registry = CollectorRegistry(auto_describe=True)
        ProcessCollector(registry=self.registry)
        self._server: ThreadingWSGIServer | None = None
        self._thread: threading.Thread | None = None
        self._logged = False

    def register(self, collector: Collector) -> None:
        self.registry.register(collector)

    def start(self) -> str:
        """Listen; returns the page's URL. OSError (address in use, …) when it cannot."""
        family = socket.AF_INET6 if ":" in self.host else socket.AF_INET
        server_class = type("MetricsHTTPServer", (ThreadingWSGIServer,), {"address_family": family})
        self._server = make_server(self.host, self.port, self._app(make_wsgi_app(self.registry)), server_class,
                                   handler_class=_QuietHandler)
        self.port = self._server.server_address[1]
        self._thread = threading.Thread(target=self._server.serve_forever, name="metrics", daemon=True)
        self._thread.start()
        host = f"[{self.host}]" if family == socket.AF_INET6 else self.host
        return f"http://{host}:{self.port}/metrics"

    def _app(self, metrics_app):
        def app(environ, start_response):
            try:
                return metrics_app(environ, start_response)
            except NotReady as exc:
                if not self._logged:
                    log.warning("metrics scrape refused: %s (further ones are not logged)", exc)
                    self._logged = True
                start_response("503 Service Unavailable", [("Content-Type", "text/plain; charset=utf-8")])
                return [f"{exc}\n".encode()]

        return app

    def close(self) -> None:
        if self._server is not None:
            self._server.shutdown()
            self._server.server_close()
            self._thread.join(5.0)
            self._server = None


class _QuietHandler(WSGIRequestHandler):
    def log_message(self, format, *args):  # no line per scrape in the daemon's log
        pass


# --- acn-node -------------------------------------------------------------------------------


class NodeCollector(Collector):
    """The metrics of one :class:`acn_mw.node.Node`, read on its loop at every scrape."""

    def __init__(self, node, registry: CollectorRegistry):
        self.node = node
        self.drive_seconds = Histogram(
            "acn_drive_command_seconds", "Time from a drive command to its reply, by operation",
            ["op"], buckets=DRIVE_BUCKETS, registry=registry)
        self.drive_failures: dict[tuple[str, str], int] = {}
        if node.actuator is not None:
            node.actuator.observe = self._drive_command

    def _drive_command(self, op: str, seconds: float, failure: str | None) -> None:
        """The actuator client's observer (on the loop)."""
        if failure is None:
            self.drive_seconds.labels(op).observe(seconds)
        else:
            key = (op, failure)
            self.drive_failures[key] = self.drive_failures.get(key, 0) + 1

    def snapshot(self) -> dict:
        """Everything a scrape shows, read on the node's loop."""
        node = self.node
        core = node.core.stats()
        link = node.link.stats() if node.link is not None else {"received": {}, "sent": {}, "dropped_by_loss": {}}
        task = node.core.clock_task
        source = node.source
        last_sync = task.last_sync if task is not None else None
        resyncs: dict[tuple[str, str], int] = {}
        for m in task.measurements if task is not None else ():
            key = (m["mode"], "ok" if m["ok"] else "failed")
            resyncs[key] = resyncs.get(key, 0) + 1
        return {
            "camera": node.cfg.id, "network": node.cfg.network, "driver": node.cfg.actuator.driver,
            "kind": node.cfg.actuation.kind, "state": node.core.state.name, "core": core, "link": link,
            "inbox": node.inbox.qsize(), "frames_queued": node.frames.qsize(),
            "frames": task.frames if task is not None else 0, "frames_dropped": node.frames_dropped,
            "frames_skipped": getattr(source, "skipped", 0), "frames_reconnects": getattr(source, "reconnects", 0),
            "clock_offset_s": node.clock.offset_s, "clock_rate": node.clock.rate,
            "last_resync_age_s": None if last_sync is None else node.clock.now() - last_sync,
            "resyncs": resyncs, "drive_failures": dict(self.drive_failures),
        }

    def _snapshot_on_loop(self) -> dict:
        future: concurrent.futures.Future = concurrent.futures.Future()

        def take() -> None:
            try:
                future.set_result(self.snapshot())
            except Exception as exc:  # handed to the scrape, which fails with it
                future.set_exception(exc)

        self.node.loop.call_soon_threadsafe(take)
        try:
            return future.result(SCRAPE_TIMEOUT_S)
        except TimeoutError:
            raise NotReady(f"the node's loop did not answer within {SCRAPE_TIMEOUT_S:g} s") from None

    def collect(self) -> Iterator:
        yield from node_families(self._snapshot_on_loop(), time.time())

    def describe(self) -> list:
        return []  # collected at scrape time only: registering must not ask the loop


def node_families(s: dict, wall_now: float) -> Iterator:
    """The metric families of one node snapshot (:meth:`NodeCollector.snapshot`)."""
    info = InfoMetricFamily("acn_node", "The camera this endpoint belongs to")
    info.add_metric([], {"camera": str(s["camera"]), "network": s["network"], "driver": s["driver"],
                         "kind": s["kind"]})
    yield info
    state = GaugeMetricFamily("acn_camera_state", "DRofACN state of the camera (1 for the current one)",
                              labels=["state"])
    for name in STATES:
        state.add_metric([name], 1.0 if s["state"] == name else 0.0)
    yield state
    core, link = s["core"], s["link"]
    yield _counter("acn_messages_received", "Messages heard per channel (hb, tim, com, tr, sync), before "
                   "injected loss", "channel", link["received"])
    yield _counter("acn_messages_sent", "Messages published per channel", "channel", link["sent"])
    dropped = CounterMetricFamily("acn_messages_dropped", "Messages heard but not used, by channel and "
                                  "reason: loss (injected), decode_error, out_of_range, sender_mismatch, "
                                  "disabled; unsendable for outgoing ones", labels=["channel", "reason"])
    for channel, n in sorted(link["dropped_by_loss"].items()):
        dropped.add_metric([channel, "loss"], n)
    for channel, n in sorted(core["decode_errors"].items()):
        dropped.add_metric([channel, "decode_error"], n)
    for channel, reasons in sorted(core["dropped_by_channel"].items()):
        for reason, n in sorted(reasons.items()):
            dropped.add_metric([channel, reason], n)
    yield dropped
    yield GaugeMetricFamily("acn_neighbours", "Cameras in the neighbourhood cache (heard within range, TTL "
                            "not run out)", value=core["neighbours"])
    yield GaugeMetricFamily("acn_targets_known", "Targets in DRofACN's target cache", value=core["targets_known"])
    yield _counter("acn_captures", "Finished observations by outcome: confirmed (successful) or failed",
                   "outcome", core["captures"])
    yield CounterMetricFamily("acn_scheduler_runs", "Runs of DRofACN's scheduling process (Alg. 3)",
                              value=core["scheduler_runs"])
    queues = GaugeMetricFamily("acn_queue_depth", "Items waiting: inputs for the loop (inbox), frames for the "
                               "cores (frames)", labels=["queue"])
    queues.add_metric(["inbox"], s["inbox"])
    queues.add_metric(["frames"], s["frames_queued"])
    yield queues
    yield CounterMetricFamily("acn_frames", "Camera frames handed to the clock task", value=s["frames"])
    frames_dropped = CounterMetricFamily("acn_frames_dropped", "Frames not processed: behind (the cores fell "
                                         "behind, queue full), late (missed by a late start)", labels=["reason"])
    frames_dropped.add_metric(["behind"], s["frames_dropped"])
    frames_dropped.add_metric(["late"], s["frames_skipped"])
    yield frames_dropped
    yield CounterMetricFamily("acn_frames_reconnects", "Reopenings of a URL or device that stopped delivering",
                              value=s["frames_reconnects"])
    yield GaugeMetricFamily("acn_clock_offset_seconds", "Offset of the local clock from the host's",
                            value=s["clock_offset_s"])
    yield GaugeMetricFamily("acn_clock_rate", "Rate of the local clock against the host's monotonic clock",
                            value=s["clock_rate"])
    if s["last_resync_age_s"] is not None:
        yield GaugeMetricFamily("acn_clock_last_resync_timestamp_seconds", "Unix time of the last ACFSync "
                                "resynchronisation", value=wall_now - s["last_resync_age_s"])
    resyncs = CounterMetricFamily("acn_clock_resyncs", "ACFSync attempts by mode and outcome",
                                  labels=["mode", "outcome"])
    for (mode, outcome), n in sorted(s["resyncs"].items()):
        resyncs.add_metric([mode, outcome], n)
    yield resyncs
    failures = CounterMetricFamily("acn_drive_command_failures", "Drive commands without a good reply, by "
                                   "operation and failure (an error code, timeout, lost)", labels=["op", "failure"])
    for (op, failure), n in sorted(s["drive_failures"].items()):
        failures.add_metric([op, failure], n)
    yield failures


def _counter(name: str, documentation: str, label: str, values: dict[str, int]) -> CounterMetricFamily:
    family = CounterMetricFamily(name, documentation, labels=[label])
    for key, n in sorted(values.items()):
        family.add_metric([key], n)
    return family


# --- acn perceiver --------------------------------------------------------------------------


class PerceiverCollector(Collector):
    """The metrics of one :class:`acn_mw.perceiver.process.Perceiver`, from its ``stats()``."""

    COUNTERS = {
        "frames": "Frames processed",
        "frames_skipped": "Frames of a file played as live that came too late and were skipped",
        "detections": "People found by the detector",
        "detections_off_ground": "Detections whose foot point has no ground position (above the horizon)",
        "tracks_started": "Tracks started",
        "tracks_confirmed": "Tracks confirmed",
        "tracks_salient": "Tracks that became salient (sent as target requests)",
        "periods": "Request periods (1/f_p)",
        "published": "Target requests (30-byte TIMs) published",
    }
    GAUGES = {"tracks_live": "Tracks alive now"}

    def __init__(self, perceiver_id: int, network: str, stats: Callable[[], dict]):
        self.perceiver_id, self.network = perceiver_id, network
        self.stats = stats

    def collect(self) -> Iterator:
        info = InfoMetricFamily("acn_perceiver", "The perceiver this endpoint belongs to")
        info.add_metric([], {"perceiver": str(self.perceiver_id), "network": self.network})
        yield info
        stats = self.stats()
        for key, documentation in self.COUNTERS.items():
            yield CounterMetricFamily(f"acn_perceiver_{key}", documentation, value=stats.get(key, 0))
        for key, documentation in self.GAUGES.items():
            yield GaugeMetricFamily(f"acn_perceiver_{key}", documentation, value=stats.get(key, 0))
        if "detect_ms_mean" in stats:
            yield GaugeMetricFamily("acn_perceiver_detect_seconds_mean", "Mean detector time per frame",
                                    value=stats["detect_ms_mean"] / 1000)

    def describe(self) -> list:
        return []
