"""The virtual network of the simulator (thesis §3.1; DESIGN.md §7).

One-hop broadcast between cameras: a message reaches every camera whose center of movement
lies within the transmission range of the sender's, each after its own latency drawn from
δ_lat = U[latency_min, latency_max] (bounded jitter, §3.1), and each receiver loses it with
probability ``loss_c2c``. The perceiver channel is separate, with its own loss ``loss_perceiver``
per target request and receiver. ACFSync mode-2 messages go, like the daemon's subscriptions
to ``acn/<net>/sync/<id>``, to the cameras that listen to the sender's sync key (its view
neighbours), with the camera-to-camera loss. Drops are counted. A fault schedule's delay,
loss and partition (``link_faults``, set by :mod:`acn_mw.sim.faults`) act on each receiver
after that, as in the daemon's Layer 1.

Who is in range of a sender is found once, by testing every camera, and kept until ENRA moves a
center that matters to it (issue 17: a heartbeat then costs the same in a 10×10 as in a 32×32
network); the receivers, their order and the random draws are those of testing every camera
per message.
"""

from __future__ import annotations

import numpy as np

from acn_mw.config.scenario import ScenarioConfig
from acn_mw.layer1_comm.channels import SYNC


class VirtualNetwork:
    def __init__(self, scenario: ScenarioConfig, centers: np.ndarray, rng: np.random.Generator):
        self.range = scenario.transmission_factor * scenario.actuation_radius_m
        self.latency = (scenario.latency_min_s, scenario.latency_max_s)
        self.loss_c2c = scenario.loss_c2c
        self.loss_perceiver = scenario.loss_perceiver
        self.centers = np.array(centers, dtype=float)
        self.rng = rng
        self.sent = self.delivered = self.dropped_c2c = 0
        self.requests_delivered = self.dropped_perceiver = 0
        self._sync_listeners: dict[int, set[int]] = {}  # sender → cameras listening to its sync key
        self.link_faults = None  # a LinkFaults of a fault schedule, or None
        self._receivers: dict[int, np.ndarray] = {}  # sender → the other cameras in range, in id order

    def _within(self, x: float, y: float, reach: float) -> np.ndarray:
        c = self.centers
        return np.flatnonzero((c[:, 0] - x) ** 2 + (c[:, 1] - y) ** 2 <= reach * reach)

    def move(self, node: int, x: float, y: float) -> None:
        """A camera's center of movement changed (ENRA). The senders whose receivers it may change —
        itself, and those in range of its old or its new center (distance is symmetric) — are
        found again at their next message."""
        reach = self.range * 1.001  # a margin: forgetting one more sender costs a scan, missing one a wrong list
        stale = {node, *self._within(*self.centers[node], reach).tolist(), *self._within(x, y, reach).tolist()}
        self.centers[node] = (x, y)
        for sender in stale:
            self._receivers.pop(sender, None)

    def _in_range(self, sender: int) -> np.ndarray:
        """The other cameras whose center lies within range of the sender's, in id order."""
        receivers = self._receivers.get(sender)
        if receivers is None:
            c = self.centers
            d2 = (c[:, 0] - c[sender, 0]) ** 2 + (c[:, 1] - c[sender, 1]) ** 2
            receivers = np.flatnonzero(d2 <= self.range * self.range)
            receivers = self._receivers[sender] = receivers[receivers != sender]
        return receivers

    def listen_sync(self, node: int, senders: frozenset[int]) -> None:
        """Camera ``node`` now hears exactly these cameras' sync keys."""
        for listeners in self._sync_listeners.values():
            listeners.discard(node)
        for sender in senders:
            self._sync_listeners.setdefault(sender, set()).add(node)

    def broadcast(self, sender: int, channel: str, t: float = 0.0) -> list[tuple[int, float]]:
        """Receivers of one message from ``sender`` on ``channel`` sent at ``t`` and each one's
        latency, after loss."""
        if channel == SYNC:
            receivers = np.array(sorted(self._sync_listeners.get(sender, ())), dtype=np.int64)
        else:
            receivers = self._in_range(sender)
        self.sent += 1
        if receivers.size == 0:
            return []
        if self.loss_c2c > 0:
            kept = self.rng.random(receivers.size) >= self.loss_c2c
            self.dropped_c2c += int(receivers.size - kept.sum())
            receivers = receivers[kept]
        latencies = self.rng.uniform(*self.latency, receivers.size)
        out = list(zip(receivers.tolist(), latencies.tolist()))
        if self.link_faults:
            out = [(j, latency + extra) for j, latency in out
                   if (extra := self.link_faults.effect(t, sender, j)) is not None]
        self.delivered += len(out)
        return out

    def request_latency(self) -> float:
        return float(self.rng.uniform(*self.latency))

    def kept_requests(self, payloads: list[bytes]) -> list[bytes]:
        """The target requests to one receiver that survive the perceiver channel, in order."""
        if self.loss_perceiver <= 0:
            self.requests_delivered += len(payloads)  # no draw: all of them (issue 17: no mask)
            return list(payloads)
        kept = self.rng.random(len(payloads)) >= self.loss_perceiver
        survivors = [data for data, keep in zip(payloads, kept.tolist()) if keep]
        self.dropped_perceiver += len(payloads) - len(survivors)
        self.requests_delivered += len(survivors)
        return survivors
