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
messages: the camera-to-camera one), drawn from a seeded generator, and counted.

With ``trace_latency`` every camera-to-camera message carries the host's monotonic send time
(ns) as a Zenoh attachment — beside the payload, which stays 40 or 30 bytes — and receivers on
the same host record the delivery latency (``benchmarks/bench_live.py``).
"""

from __future__ import annotations

import logging
import struct
import threading
import time
from collections import Counter
from collections.abc import Callable

import numpy as np
import zenoh

from acn_mw.config.node import NodeConfig
from acn_mw.layer1_comm import keys
from acn_mw.layer1_comm.channels import CAMERA_TO_CAMERA, SYNC, TARGET_REQUEST
from acn_mw.layer1_comm.messages import CaptureReport

log = logging.getLogger("acn.link")

SEND_TIME = struct.Struct(">q")  # attachment: host monotonic clock at send, ns
MAX_LATENCY_SAMPLES = 200_000


class NodeLink:
    def __init__(self, session: zenoh.Session, cfg: NodeConfig,
                 deliver: Callable[[str, int | None, bytes], None],
                 neighbour_left: Callable[[int], None], trace_latency: bool = False):
        self.session = session
        self.net, self.node_id = cfg.network, cfg.id
        self.cell_size = cfg.network_reach.cell_size_m
        self.deliver = deliver
        self.neighbour_left = neighbour_left
        self.loss = {"hb": cfg.faults.loss_c2c, "tim": cfg.faults.loss_c2c, "com": cfg.faults.loss_c2c,
                     "sync": cfg.faults.loss_c2c, "tr": cfg.faults.loss_perceiver}
        self._rng = np.random.default_rng(cfg.faults.seed)
        self._lock = threading.Lock()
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
            f"acn/{self.net}/node/*/alive", self._on_alive, history=True)
        self._capture_pub = session.declare_publisher(keys.capture_key(self.net, self.node_id))
        self._sync_pub: zenoh.Publisher | None = None
        self._sync_subs: dict[int, zenoh.Subscriber] = {}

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

    def _handler(self, channel: str) -> Callable[[zenoh.Sample], None]:
        def on_sample(sample: zenoh.Sample) -> None:
            sender = keys.parse_sender(str(sample.key_expr))
            if channel != TARGET_REQUEST and sender == self.node_id:
                return  # our own broadcast
            if self.trace_latency and channel in self.latencies_ms and sample.attachment is not None:
                sent = SEND_TIME.unpack_from(sample.attachment.to_bytes())[0]
                samples = self.latencies_ms[channel]
                if len(samples) < MAX_LATENCY_SAMPLES:
                    samples.append((time.monotonic_ns() - sent) / 1e6)
            with self._lock:
                self.received[channel] += 1
                if self.loss[channel] > 0 and self._rng.random() < self.loss[channel]:
                    self.dropped[channel] += 1
                    return
            self.deliver(channel, sender, sample.payload.to_bytes())

        return on_sample

    def _on_alive(self, sample: zenoh.Sample) -> None:
        node = keys.parse_sender(str(sample.key_expr).removesuffix("/alive"))
        if node is not None and node != self.node_id and sample.kind == zenoh.SampleKind.DELETE:
            self.neighbour_left(node)

    # --- shutdown ------------------------------------------------------------------------------

    def stats(self) -> dict:
        with self._lock:
            out = {"node": self.node_id, "received": dict(self.received), "dropped_by_loss": dict(self.dropped),
                   "sent": dict(self.sent)}
        if self.trace_latency:
            out["latency_ms"] = {channel: list(v) for channel, v in self.latencies_ms.items()}
        return out

    def close(self) -> None:
        """Withdraw the liveliness token first, so neighbours notice at once."""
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
