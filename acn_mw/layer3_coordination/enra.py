"""ENRA, the reconfiguration of the center of movement (thesis §5.2.6, Alg. 7), sans-IO.

Every target request or TIM whose position falls in the potential actuation range A_rpot —
the centers of movement the camera may take, within n_d·a_r of its deployment point — adds to
the event matrix E: 0.9 where the position lies in a neighbour's actuation range (creating
spatial redundancy), 0.1 elsewhere (coverage) (Alg. 7 l. 15–20). Every TTU the events are
accumulated into U, the weighted mean of each row and of each column of U is taken, and the
new center of movement is (mean of the row means, mean of the column means) (l. 24–33);
Fig. 5.6. As Alg. 7 is written, the row (column) means are averaged with equal weight over
the rows (columns) that hold any events, and U keeps accumulating over the whole run.

Beyond the thesis (``drofacn.enra_separation`` > 0): the new center keeps at least that many
actuation radii from every neighbour's center of movement. Two cameras that see the same events
— the two columns of an even grid on either side of a narrow band — otherwise both move onto
it and sit on top of each other, leaving the band's stretches between rows uncovered (measured:
6×6 at a 2.5 m band, TAR 0.703 → 0.471). The center is pushed out of each neighbour's disc of
that radius, along the line from the neighbour through the camera's current center, and kept
within the potential range n_d·a_r of its deployment point.

Beyond the thesis (``drofacn.enra_min_gain`` > 0): a move must pay for itself. Alg. 7's
weights pull a center toward its neighbours' ranges (redundancy), which costs coverage — on a
uniform 6×6 at 6 ToIs/s, TAR 0.757 → 0.655 with ENRA. The events counted so far (unweighted)
that fall in the camera's actuation range and in no neighbour's are its *own* coverage; the
center moves only if the new one's own coverage exceeds the current one's by that share.

Beyond the thesis (``drofacn.enra_gain_z`` > 0): the gain must also stand out of the counting
noise, by that many standard deviations of a Poisson count (sqrt of the two counts' sum). A
share alone moved centers on a single event in the first TTU of a run (own 0 → 1: an infinite
gain), and more moves followed: on uniform traffic the centers
drifted 0.53 a_r on average (up to 1.4 a_r) and TAR fell 0.904 → 0.807 (6×6, 6 ToIs/s, 200 s;
docs/results.md).

Beyond the thesis (``drofacn.enra_gain_on = "targets"``, robust): the gain rule counts the
*targets* whose requests fell in a range — every request of the camera's perceiver, observed
targets' too, each target once — instead of Alg. 7's events, the requests and TIMs of targets
not yet observed, counted each time. Events pile up where no camera captures: in the gaps between
the discs, and early in a run (the area fills from its edges) where traffic has not yet come;
on uniform traffic (6×6, 6 ToIs/s, seed 1) an interior camera moved 1.3 a_r after 40 s on 32
events against none in its home disc, and moved back 80 s later, and an edge camera moved 0.9
a_r: TAR 0.880 → 0.854. A target gives a request a second for the tens of seconds it takes to
cross a range, so a count of requests is far noisier than its Poisson deviation says;
counted in targets, the z test of ``enra_gain_z`` means what it says (robust: z = 3 on
targets; it was 5 on events). Traffic is flat on uniform traffic, so no move gains, and
concentrated in entry bands, so the moves there still pay (docs/results.md).
"""

from __future__ import annotations

import math

import numpy as np

from acn_mw.config.node import NodeConfig


TRAFFIC_MEMORY = 65_536
"""``enra_gain_on = "targets"`` weighs the last this many requests in the potential range (1 MB;
tens of minutes of traffic at the thesis's rates), so a long-running node's memory stays bounded."""


class Enra:
    def __init__(self, cfg: NodeConfig):
        e = cfg.enra
        self.ttu_s = e.ttu_s
        self.w_redundancy, self.w_coverage = e.weight_redundancy, e.weight_coverage
        self.home = (float(cfg.actuation.center[0]), float(cfg.actuation.center[1]))
        self.center = self.home
        self.radius = e.node_distance * cfg.actuation.actuation_radius_m
        self.cell = e.cell_m
        k = int(np.ceil(self.radius / self.cell))
        self._k = k
        offsets = np.arange(-k, k + 1) * self.cell
        self.xs = self.home[0] + offsets  # column coordinates
        self.ys = self.home[1] + offsets  # row coordinates
        gx, gy = np.meshgrid(offsets, offsets)
        self.inside = gx * gx + gy * gy <= self.radius * self.radius + 1e-9
        self.E = np.zeros_like(gx)
        self.U = np.zeros_like(gx)
        self.N = np.zeros_like(gx)  # the events, unweighted (enra_min_gain)
        self._size = 2 * k + 1
        # enra_gain_on = "targets": the last TRAFFIC_MEMORY requests' targets and cells of E (flat)
        self._seen_tids = np.zeros(TRAFFIC_MEMORY, dtype=np.int64)
        self._seen_cells = np.zeros(TRAFFIC_MEMORY, dtype=np.int64)
        self._seen = 0  # requests counted so far
        self.cx, self.cy = self.home[0] + gx, self.home[1] + gy
        self.actuation_radius = cfg.actuation.actuation_radius_m
        self.min_gain = cfg.drofacn.settings().enra_min_gain
        self.gain_z = cfg.drofacn.settings().enra_gain_z
        self.count_targets = cfg.drofacn.settings().enra_gain_on == "targets"
        self._due: float | None = None
        self.separation = cfg.drofacn.settings().enra_separation * cfg.actuation.actuation_radius_m

    def start(self, now: float) -> None:
        self._due = now + self.ttu_s  # Alg. 7 l. 2

    def get_timer(self) -> float | None:
        return self._due

    def observe(self, x: float, y: float, in_neighbour_range: bool) -> None:
        """Alg. 7 l. 15–20: count an event at (x, y) m."""
        cell = self._cell(x, y)
        if cell is not None:
            self.E[cell] += self.w_redundancy if in_neighbour_range else self.w_coverage
            self.N[cell] += 1.0

    def traffic(self, x: float, y: float, target_id: int) -> None:
        """A perceiver's request of target ``target_id`` at (x, y) m, observed or not: the
        traffic the gain rule counts with ``enra_gain_on = "targets"`` (the last
        ``TRAFFIC_MEMORY`` of them)."""
        cell = self._cell(x, y)
        if cell is not None:
            slot = self._seen % TRAFFIC_MEMORY
            self._seen_tids[slot], self._seen_cells[slot] = target_id, cell[0] * self._size + cell[1]
            self._seen += 1

    def _cell(self, x: float, y: float) -> tuple[int, int] | None:
        """The cell of E holding (x, y), None outside the potential range."""
        col = int(round((x - self.home[0]) / self.cell)) + self._k
        row = int(round((y - self.home[1]) / self.cell)) + self._k
        if 0 <= row < self._size and 0 <= col < self._size and self.inside[row, col]:
            return row, col
        return None

    def handle_timer(self, now: float, neighbours: list[tuple[float, float]] = ()) -> tuple[float, float] | None:
        """Alg. 7 l. 23–36; returns the new center of movement, or None if there were no events.
        ``neighbours``: their centers of movement, kept apart from by ``enra_separation``."""
        if self._due is None or now < self._due:
            return None
        self._due = now + self.ttu_s
        self.U += self.E  # l. 24–26
        self.E[:] = 0.0
        row_w = self.U.sum(axis=1)
        col_w = self.U.sum(axis=0)
        rows, cols = row_w > 0, col_w > 0
        if not rows.any():
            return None
        X = (self.U[rows] @ self.xs) / row_w[rows]  # l. 27–29: weighted mean x of each row
        Y = (self.U[:, cols].T @ self.ys) / col_w[cols]  # l. 30–32: weighted mean y of each column
        center = (float(X.mean()), float(Y.mean()))  # l. 33
        if self.separation > 0 and neighbours:
            center = self._apart(center, neighbours)
        if (self.min_gain > 0 or self.gain_z > 0) and not self._worth_it(center, neighbours):
            return None
        self.center = center
        return self.center

    def _worth_it(self, center: tuple[float, float], neighbours: list[tuple[float, float]]) -> bool:
        """The gain rule: the new range's own events exceed the current one's by ``enra_min_gain``
        of them, and by ``enra_gain_z`` standard deviations of the counts' Poisson noise — so a
        handful of events (the first seconds of a run) or a noisy difference (uniform traffic)
        moves nothing."""
        own_new, own_now = self.own_count(center, neighbours), self.own_count(self.center, neighbours)
        gain = own_new - own_now
        return gain > self.min_gain * own_now and gain > self.gain_z * math.sqrt(own_new + own_now)

    def own_count(self, center: tuple[float, float], neighbours: list[tuple[float, float]]) -> float:
        """What the gain rule weighs for a range around ``center``: the events counted so far
        inside it and in no neighbour's range (all taken to have this camera's actuation
        radius) — or, with ``enra_gain_on = "targets"``, the targets with a request there."""
        r2 = self.actuation_radius**2
        mine = (self.cx - center[0]) ** 2 + (self.cy - center[1]) ** 2 <= r2
        for nx, ny in neighbours:
            mine &= (self.cx - nx) ** 2 + (self.cy - ny) ** 2 > r2
        if not self.count_targets:
            return float(self.N[mine].sum())
        n = min(self._seen, TRAFFIC_MEMORY)
        inside = mine.ravel()[self._seen_cells[:n]]
        return float(np.unique(self._seen_tids[:n][inside]).size)

    def _apart(self, center: tuple[float, float], neighbours: list[tuple[float, float]]) -> tuple[float, float]:
        """Push ``center`` out of each neighbour's disc of radius ``separation`` (a few rounds, for
        several neighbours), kept within the potential range of the deployment point."""
        x, y = center
        for _ in range(4):
            moved = False
            for nx, ny in neighbours:
                dx, dy = x - nx, y - ny
                d = math.hypot(dx, dy)
                if d >= self.separation:
                    continue
                if d < 1e-9:  # on top of it: step away toward where the camera is now, or its home
                    dx, dy = self.center[0] - nx, self.center[1] - ny
                    if math.hypot(dx, dy) < 1e-9:
                        dx, dy = self.home[0] - nx, self.home[1] - ny
                    d = math.hypot(dx, dy)
                    if d < 1e-9:
                        continue
                x, y = nx + dx / d * self.separation, ny + dy / d * self.separation
                moved = True
            r = math.hypot(x - self.home[0], y - self.home[1])
            if r > self.radius:
                x, y = self.home[0] + (x - self.home[0]) / r * self.radius, self.home[1] + (y - self.home[1]) / r * self.radius
            if not moved:
                break
        return (x, y)
