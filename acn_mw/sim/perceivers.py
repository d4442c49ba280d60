"""Perceiver nodes (thesis §3.2): proximity sensors at every center of movement.

Every 1/f_p seconds — all perceivers at the same instants, being synchronised by NTP (§3.2) —
each perceiver reports every salient target within its sensing radius as a target request
TR = (ID, p, t_occ) (Eq. 3.6). Its position estimate is the true position corrupted by a
localization error uniform in a disc of radius h (§3.2.2), drawn per request.
"""

from __future__ import annotations

import numpy as np

from acn_mw.layer1_comm.wire import NO_CAMERA, TIM
from acn_mw.sim.targets import TargetPopulation

I32_MIN, I32_MAX = -(2**31), 2**31 - 1


class Perceivers:
    def __init__(self, positions: np.ndarray, sensing_radius: float, loc_error: float,
                 rng: np.random.Generator):
        self.positions = np.asarray(positions, dtype=float)
        self.sensing_radius = sensing_radius
        self.loc_error = loc_error
        self.rng = rng

    def sample(self, t: float, targets: TargetPopulation, wanted: set[int]) -> dict[int, tuple[np.ndarray, ...]]:
        """Requests at ``t`` of the perceivers in ``wanted``: {perceiver: (ids, x, y)}."""
        ids = targets.salient_active(t)
        if ids.size == 0 or not wanted:
            return {}
        x, y, _, _ = targets.state(ids, t)
        out: dict[int, tuple[np.ndarray, ...]] = {}
        r2 = self.sensing_radius**2
        for p in sorted(wanted):
            px, py = self.positions[p]
            near = (x - px) ** 2 + (y - py) ** 2 <= r2
            if not near.any():
                continue
            sel = ids[near]
            mx, my = x[near], y[near]
            if self.loc_error > 0:
                r = self.loc_error * np.sqrt(self.rng.random(sel.size))
                a = self.rng.uniform(0.0, 2 * np.pi, sel.size)
                mx = mx + r * np.cos(a)
                my = my + r * np.sin(a)
            out[p] = (sel, mx, my)
        return out

    def requests(self, t: float, targets: TargetPopulation, wanted: set[int], t_occ_ms: int) -> dict[int, list[bytes]]:
        """The 30-byte TIMs each perceiver in ``wanted`` publishes at ``t`` (DESIGN.md §4), stamped
        ``t_occ_ms`` on the perceivers' clock: {perceiver: [payload, …]}."""
        out = {}
        for p, (ids, xs, ys) in self.sample(t, targets, wanted).items():
            x_mm = np.clip(np.round(xs * 1000.0), I32_MIN, I32_MAX).astype(np.int64).tolist()
            y_mm = np.clip(np.round(ys * 1000.0), I32_MIN, I32_MAX).astype(np.int64).tolist()
            out[p] = [TIM(i, NO_CAMERA, x, y, 0, 0, t_occ_ms, 0, 0).encode() for i, x, y in zip(ids.tolist(), x_mm, y_mm)]
        return out
