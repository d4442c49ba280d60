"""The virtual network of the simulator (thesis §3.1; DESIGN.md §7).

One-hop broadcast between cameras: a message reaches every camera whose center of movement
lies within the transmission range of the sender's, each after its own latency drawn from
δ_lat = U[latency_min, latency_max] (bounded jitter, §3.1), and each receiver loses it with
probability ``loss_c2c``. The perceiver channel is separate, with its own loss ``loss_perceiver``
per target request and receiver. ACFSync mode-2 messages go, like the daemon's subscriptions
to ``acn/<net>/sync/<id>``, to the cameras that listen to the sender's sync key (its view
neighbours), with the camera-to-camera loss. Drops are counted.

Who is in range is found on a uniform grid of cells one transmission range wide (the centers
of the cells around the sender's, then the exact distance test), so a message costs the same
in a 10×10 as in a 32×32 network; the receivers, their order and the random draws are those of
testing every camera.
"""

from __future__ import annotations

import math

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
        self._cell_m = self.range if self.range > 0 else 1.0
        self._cells: dict[tuple[int, int], set[int]] = {}  # cell → cameras whose center lies in it
        self._cell_of = [self._cell(x, y) for x, y in self.centers.tolist()]
        for node, cell in enumerate(self._cell_of):
            self._cells.setdefault(cell, set()).add(node)

    def _cell(self, x: float, y: float) -> tuple[int, int]:
        return math.floor(x / self._cell_m), math.floor(y / self._cell_m)

    def move(self, node: int, x: float, y: float) -> None:
        """A camera's center of movement changed (ENRA)."""
        self.centers[node] = (x, y)
        cell = self._cell(x, y)
        if cell != self._cell_of[node]:
            self._cells[self._cell_of[node]].discard(node)
            self._cells.setdefault(cell, set()).add(node)
            self._cell_of[node] = cell

    def _in_range(self, sender: int) -> np.ndarray:
        """The other cameras whose center lies within range of the sender's, in id order."""
        c = self.centers
        sx, sy = c[sender]
        reach = self.range * 1.001  # a margin so that rounding in the cell index never misses one
        (i0, j0), (i1, j1) = self._cell(sx - reach, sy - reach), self._cell(sx + reach, sy + reach)
        nearby = [node for i in range(i0, i1 + 1) for j in range(j0, j1 + 1) for node in self._cells.get((i, j), ())]
        candidates = np.array(sorted(nearby), dtype=np.int64)
        d2 = (c[candidates, 0] - sx) ** 2 + (c[candidates, 1] - sy) ** 2
        receivers = candidates[d2 <= self.range * self.range]
        return receivers[receivers != sender]

    def listen_sync(self, node: int, senders: frozenset[int]) -> None:
        """Camera ``node`` now hears exactly these cameras' sync keys."""
        for listeners in self._sync_listeners.values():
            listeners.discard(node)
        for sender in senders:
            self._sync_listeners.setdefault(sender, set()).add(node)

    def broadcast(self, sender: int, channel: str) -> list[tuple[int, float]]:
        """Receivers of one message from ``sender`` on ``channel`` and each one's latency, after loss."""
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
        self.delivered += receivers.size
        return list(zip(receivers.tolist(), latencies.tolist()))

    def request_latency(self) -> float:
        return float(self.rng.uniform(*self.latency))

    def keep_requests(self, count: int) -> np.ndarray:
        """Which of ``count`` target requests to one receiver survive the perceiver channel."""
        if self.loss_perceiver <= 0:
            kept = np.ones(count, dtype=bool)
        else:
            kept = self.rng.random(count) >= self.loss_perceiver
        self.dropped_perceiver += int(count - kept.sum())
        self.requests_delivered += int(kept.sum())
        return kept
