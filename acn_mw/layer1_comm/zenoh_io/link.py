"""A node's Zenoh side of Layer 1 (thesis §4.2.3; DESIGN.md §5): keys, decoding, loss.

:class:`NodeLink` publishes the node's heartbeats, TIMs and ENRA COM messages on
``acn/<net>/<hb|tim|com>/<cell>/<id>`` for the cell of its center of movement, subscribes to
the 3×3 cells around it and to its perceiver's channel ``acn/<net>/tr/<p>``, and moves all of
that when ENRA moves the center. It holds a liveliness token ``acn/<net>/node/<id>/alive`` and
watches the others', so a departed neighbour is noticed at once. A camera with frames also
publishes ACFSync mode 2 messages on ``acn/<net>/sync/<id>`` and hears its view neighbours'
(:meth:`NodeLink.listen_sync`: one subscription per neighbour, so sync traffic stays as local
as the neighbourhood); those are handed over as bytes, for the cooperative core decodes and
counts them itself.

Received samples are handed to ``deliver`` as ``(channel, sender, payload bytes)`` from
Zenoh's threads — the sender being the id at the end of the key (the perceiver's for ``tr``);
the camera core decodes and checks them. The fault-injection harness lives here too: each
received message of a channel is dropped with that channel's loss probability (sync
messages: the camera-to-camera one), drawn from a seeded generator, and counted; and the
link faults of a fault schedule (``[[faults.link]]``: delay, loss, partition, timed in
scenario seconds) act on camera-to-camera messages through
:class:`~acn_mw.layer1_comm.faults.LinkFaults`, the object the simulator's network asks too.
The link learns scenario time from the simulated plant's ``acn/<net>/world/time``; a delayed
message waits in a delay line (a thread of its own) and is handed over when it is due.

Departures and the router (DESIGN.md §12, faults): when the node's own link to the router
breaks, Zenoh withdraws *every* liveliness token it knew, the node's own included. A
neighbour's withdrawal is therefore handed over only after a short grace
(:data:`DEPARTURE_GRACE_S`), and only if the node's own token was not withdrawn meanwhile and a
router is still connected: a router restart is not taken for the death of every neighbour.
The node's own token withdrawn is told as ``link_lost`` (the camera core weighs it against a
gap it just had). Zenoh reconnects by itself (:mod:`.session` sets its retry period); the token and the
subscriptions come back, and the stats record each outage — when the link was lost, when it
was back, and the first camera-to-camera message of each channel after it.

With ``trace_latency`` every camera-to-camera message carries the host's monotonic send time
(ns) as a Zenoh attachment — beside the payload, which stays 40 or 30 bytes — and receivers on
the same host record the delivery latency (``benchmarks/bench_live.py``).
"""

from __future__ import annotations

import heapq
import itertools
import logging
import struct
import threading
import time
from collections import Counter
from collections.abc import Callable

import numpy as np
import zenoh

from acn_mw.codec import DecodeError
from acn_mw.config.faults import LINK_KINDS
from acn_mw.config.node import NodeConfig
from acn_mw.layer1_comm import keys
from acn_mw.layer1_comm.channels import CAMERA_TO_CAMERA, SYNC, TARGET_REQUEST
from acn_mw.layer1_comm.faults import LinkFaults, ScenarioClock
from acn_mw.layer1_comm.messages import CaptureReport

log = logging.getLogger("acn.link")

SEND_TIME = struct.Struct(">q")  # attachment: host monotonic clock at send, ns
MAX_LATENCY_SAMPLES = 200_000
DEPARTURE_GRACE_S = 0.1
"""How long a neighbour's withdrawn token waits before it is handed over: long enough for the
node's own token to be withdrawn too when it is the router that went (measured: within 10 ms)."""
MAX_OUTAGES = 100


def on_zenoh_thread(callback: Callable[[zenoh.Sample | zenoh.Reply], None]) -> zenoh.handlers.Callback:
    """``callback`` run on the Zenoh thread that received the sample or reply (zenoh-python's
    ``Callback(indirect=False)``). By default zenoh-python runs each subscription's Python callback
    in a thread of its own: a node's 30 subscriptions (3 channels × 9 cells, its perceiver, the
    liveliness tokens) were 30 idle threads, and every message crossed one more thread on its
    way to the loop (30 subscriptions, 3,000 messages: 0.19 s of CPU, 0.06 s on Zenoh's thread).
    Only for callbacks that never block: these count, take a short lock and hand the bytes to
    the node's loop."""
    return zenoh.handlers.Callback(callback, indirect=False)


class NodeLink:
    def __init__(self, session: zenoh.Session, cfg: NodeConfig,
                 deliver: Callable[[str, int | None, bytes], None],
                 neighbour_left: Callable[[int], None], trace_latency: bool = False,
                 link_lost: Callable[[], None] | None = None):
        self.session = session
        self.link_lost = link_lost
        self.net, self.node_id = cfg.network, cfg.id
        self.cell_size = cfg.network_reach.cell_size_m
        self.deliver = deliver
        self.neighbour_left = neighbour_left
        self.loss = {"hb": cfg.faults.loss_c2c, "tim": cfg.faults.loss_c2c, "com": cfg.faults.loss_c2c,
                     "sync": cfg.faults.loss_c2c, "tr": cfg.faults.loss_perceiver}
        # Generators only where something draws from them: numpy.random is 3.5 MB of a node's RSS.
        self._rng = np.random.default_rng(cfg.faults.seed) if any(p > 0 for p in self.loss.values()) else None
        self._lock = threading.Lock()
        linked = any(f.kind in LINK_KINDS for f in cfg.faults.link)
        self.link_faults = LinkFaults(cfg.faults.link, np.random.default_rng([cfg.faults.seed, 1]) if linked else None)
        self._epoch: float | None = None  # host monotonic time of scenario t = 0
        self._delay_line = DelayLine(deliver) if self.link_faults else None
        self._link_down_since: float | None = None
        self._last_outage = (float("-inf"), float("-inf"))  # (lost, back) of the last one
        self.outages: list[dict] = []
        self.departures: list[dict] = []
        self._pending_departures: set[threading.Timer] = set()
        self._closing = False
        self.received: Counter[str] = Counter()
        self.dropped: Counter[str] = Counter()
        self.sent: Counter[str] = Counter()
        self.trace_latency = trace_latency
        self.latencies_ms: dict[str, list[float]] = {"hb": [], "tim": [], "com": []}
        self._subscribers: list[zenoh.Subscriber] = []
        self._publishers: dict[str, zenoh.Publisher] = {}
        self.cell: tuple[int, int] | None = None
        self.perceiver: int | None = None
        self._token = session.liveliness().declare_token(keys.alive_key(self.net, self.node_id))
        self._alive_sub = session.liveliness().declare_subscriber(
            f"acn/{self.net}/node/*/alive", on_zenoh_thread(self._on_alive), history=True)
        self._capture_pub = session.declare_publisher(keys.capture_key(self.net, self.node_id))
        self._sync_pub: zenoh.Publisher | None = None
        self._sync_subs: dict[int, zenoh.Subscriber] = {}
        self._clock_sub = session.declare_subscriber(
            keys.world_time_key(self.net), on_zenoh_thread(self._on_world_time)) if self.link_faults else None
        self._client = cfg.zenoh.mode == "client"

    # --- where the node is ---------------------------------------------------------------

    def place(self, center: tuple[float, float], perceiver: int) -> None:
        """(Re)declare publishers and subscriptions for this center and perceiver."""
        cell = keys.cell_of(center[0], center[1], self.cell_size)
        if cell == self.cell and perceiver == self.perceiver:
            return
        for sub in self._subscribers:
            sub.undeclare()
        for pub in self._publishers.values():
            pub.undeclare()
        self._subscribers, self._publishers = [], {}
        for channel in CAMERA_TO_CAMERA:
            # Express and interactive priority: sent at once, ahead of bulk traffic such as
            # target requests — δ_lat bounds conflict resolution (§5.2.5).
            self._publishers[channel] = self.session.declare_publisher(
                keys.camera_key(self.net, channel, cell, self.node_id), express=True,
                priority=zenoh.Priority.INTERACTIVE_HIGH)
            for key in keys.camera_subscriptions(self.net, channel, cell):
                self._subscribers.append(self.session.declare_subscriber(key, self._handler(channel)))
        self._subscribers.append(self.session.declare_subscriber(
            keys.perceiver_key(self.net, perceiver), self._handler(TARGET_REQUEST)))
        self.cell, self.perceiver = cell, perceiver
        log.info("in cell %d_%d, listening to perceiver %d", cell[0], cell[1], perceiver)

    # --- sending ---------------------------------------------------------------------------

    def send(self, channel: str, data: bytes) -> None:
        """Bytes on one of the node's camera-to-camera publishers, or its sync key."""
        if channel == SYNC:
            if self._sync_pub is None:
                self._sync_pub = self.session.declare_publisher(keys.sync_key(self.net, self.node_id))
            self._sync_pub.put(data)
        elif self.trace_latency:
            self._publishers[channel].put(data, attachment=SEND_TIME.pack(time.monotonic_ns()))
        else:
            self._publishers[channel].put(data)
        self.sent[channel] += 1

    def report_capture(self, report: CaptureReport) -> None:
        self._capture_pub.put(report.encode())

    def listen_sync(self, node_ids: frozenset[int]) -> None:
        """Hear exactly these cameras' sync keys (the view neighbours)."""
        for node_id in set(self._sync_subs) - node_ids:
            self._sync_subs.pop(node_id).undeclare()
        for node_id in sorted(node_ids - set(self._sync_subs)):
            self._sync_subs[node_id] = self.session.declare_subscriber(
                keys.sync_key(self.net, node_id), self._handler("sync"))

    # --- receiving (Zenoh's threads) ---------------------------------------------------------

    def _handler(self, channel: str) -> zenoh.handlers.Callback:
        def on_sample(sample: zenoh.Sample) -> None:
            sender = keys.parse_sender(str(sample.key_expr))
            if channel != TARGET_REQUEST and sender == self.node_id:
                return  # our own broadcast
            if self.trace_latency and channel in self.latencies_ms and sample.attachment is not None:
                sent = SEND_TIME.unpack_from(sample.attachment.to_bytes())[0]
                samples = self.latencies_ms[channel]
                if len(samples) < MAX_LATENCY_SAMPLES:
                    samples.append((time.monotonic_ns() - sent) / 1e6)
            delay = 0.0
            with self._lock:
                self.received[channel] += 1
                if self.outages and channel != TARGET_REQUEST:
                    self.outages[-1]["first_rx"].setdefault(channel, time.monotonic())
                if self.loss[channel] > 0 and self._rng.random() < self.loss[channel]:
                    self.dropped[channel] += 1
                    return
                if self._epoch is not None and channel != TARGET_REQUEST and sender is not None:
                    delay = self.link_faults.effect(time.monotonic() - self._epoch, sender, self.node_id)
                    if delay is None:
                        return
            if delay > 0:
                self._delay_line.put(delay, channel, sender, sample.payload.to_bytes())
            else:
                self.deliver(channel, sender, sample.payload.to_bytes())

        return on_zenoh_thread(on_sample)

    def _on_world_time(self, sample: zenoh.Sample) -> None:
        """The plant's scenario clock: the earliest epoch heard is the least delayed estimate."""
        try:
            t_s = ScenarioClock.decode(sample.payload.to_bytes()).t_s
        except DecodeError:
            return
        epoch = time.monotonic() - t_s
        with self._lock:
            if self._epoch is None:
                log.info("scenario time heard: t = %.2f s; the schedule's link faults apply from now", t_s)
            self._epoch = epoch if self._epoch is None else min(self._epoch, epoch)

    def _on_alive(self, sample: zenoh.Sample) -> None:
        node = keys.parse_sender(str(sample.key_expr).removesuffix("/alive"))
        if node is None:
            return
        gone = sample.kind == zenoh.SampleKind.DELETE
        if node == self.node_id:
            self._own_token(gone)
        elif gone and not self._closing:
            timer = threading.Timer(DEPARTURE_GRACE_S, self._departure, (node, time.monotonic()))
            timer.daemon = True
            with self._lock:
                self._pending_departures.add(timer)
            timer.start()

    def _own_token(self, withdrawn: bool) -> None:
        now = time.monotonic()
        lost = False
        with self._lock:
            if withdrawn and self._link_down_since is None and not self._closing:
                self._link_down_since = now
                lost = True
                log.warning("lost the link to the router; reconnecting")
            elif not withdrawn and self._link_down_since is not None:
                if len(self.outages) < MAX_OUTAGES:
                    self.outages.append({"lost": self._link_down_since, "back": now, "first_rx": {}})
                self._last_outage = (self._link_down_since, now)
                log.info("link to the router back after %.2f s", now - self._link_down_since)
                self._link_down_since = None
        if lost and self.link_lost is not None:
            try:
                self.link_lost()
            except RuntimeError:  # the node's loop is closed: it is stopping
                pass

    def _departure(self, node: int, heard: float) -> None:
        """A neighbour's token withdrawn ``DEPARTURE_GRACE_S`` ago: hand it over unless it is the
        node's own link that broke (now, or around ``heard`` — it may be back already)."""
        with self._lock:
            self._pending_departures = {t for t in self._pending_departures if t.is_alive()
                                        and t is not threading.current_thread()}
            lost, back = self._last_outage
            ours = (self._link_down_since is not None or self._closing
                    or lost - DEPARTURE_GRACE_S <= heard <= back + DEPARTURE_GRACE_S)
        if ours or (self._client and not self.session.info.routers_zid()):
            return
        if len(self.departures) < 10_000:
            self.departures.append({"node": node, "at": heard})
        try:
            self.neighbour_left(node)
        except RuntimeError:  # the node's loop is closed: it is stopping
            pass

    # --- shutdown ------------------------------------------------------------------------------

    def stats(self) -> dict:
        """Counters; host-monotonic times (s) of the outages, departures and scenario epoch."""
        with self._lock:
            out = {"node": self.node_id, "received": dict(self.received), "dropped_by_loss": dict(self.dropped),
                   "sent": dict(self.sent), "outages": [dict(o) for o in self.outages],
                   "departures": list(self.departures), "epoch": self._epoch}
            if self.link_faults:
                out["link_faults"] = self.link_faults.counts()
        if self.trace_latency:
            out["latency_ms"] = {channel: list(v) for channel, v in self.latencies_ms.items()}
        return out

    def close(self) -> None:
        """Withdraw the liveliness token first, so neighbours notice at once."""
        with self._lock:
            self._closing = True
            pending, self._pending_departures = self._pending_departures, set()
        for timer in pending:
            timer.cancel()
        if self._delay_line is not None:
            self._delay_line.close()
        if self._clock_sub is not None:
            self._clock_sub.undeclare()
        self._token.undeclare()
        self._alive_sub.undeclare()
        for sub in self._subscribers:
            sub.undeclare()
        for pub in self._publishers.values():
            pub.undeclare()
        for sub in self._sync_subs.values():
            sub.undeclare()
        if self._sync_pub is not None:
            self._sync_pub.undeclare()
        self._capture_pub.undeclare()


class DelayLine:
    """Messages held back by a delay fault, handed to ``deliver`` when due (a thread of its own,
    so a Zenoh callback never sleeps); messages due together keep their order."""

    def __init__(self, deliver: Callable[[str, int | None, bytes], None]):
        self.deliver = deliver
        self._heap: list[tuple[float, int, str, int | None, bytes]] = []
        self._seq = itertools.count()
        self._wake = threading.Condition()
        self._stopped = False
        self._thread = threading.Thread(target=self._run, name="delay-line", daemon=True)
        self._thread.start()

    def put(self, delay_s: float, channel: str, sender: int | None, data: bytes) -> None:
        with self._wake:
            heapq.heappush(self._heap, (time.monotonic() + delay_s, next(self._seq), channel, sender, data))
            self._wake.notify()

    def _run(self) -> None:
        while True:
            with self._wake:
                while not self._stopped and (not self._heap or self._heap[0][0] > time.monotonic()):
                    self._wake.wait(None if not self._heap else self._heap[0][0] - time.monotonic())
                if self._stopped:
                    return
                _, _, channel, sender, data = heapq.heappop(self._heap)
            try:
                self.deliver(channel, sender, data)
            except RuntimeError:  # the node's loop is closed: it is stopping
                return

    def close(self) -> None:
        with self._wake:
            self._stopped = True
            self._wake.notify()
        self._thread.join(2.0)
