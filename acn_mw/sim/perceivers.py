"""Perceiver nodes (thesis §3.2): proximity sensors at every center of movement.

Every 1/f_p seconds — all perceivers at the same instants, being synchronised by NTP (§3.2) —
each perceiver reports every salient target within its sensing radius as a target request
TR = (ID, p, t_occ) (Eq. 3.6). Its position estimate is the true position corrupted by a
localization error uniform in a disc of radius h (§3.2.2), drawn per request.

Beyond the thesis (``drofacn.observed_by_perceivers``): perceivers *relay the observed state*.
A perceiver hears the observed TIMs of the cameras within transmission range of it
(:meth:`Perceivers.hear_observed`), and perceivers that sense the same target at a sampling
instant share what they know of it — the hand-over that gives a target one id across the
perceivers (DESIGN.md §4) carries its observed flag along. A request of a target known to be
observed says so (observed = 1, the observer's camera id), so a camera the target walks to next
learns it was captured even where no chain of cameras connects the two (ENRA opens such gaps).
"""

from __future__ import annotations

import numpy as np

from acn_mw.layer1_comm.wire import NO_CAMERA, TIM
from acn_mw.sim.targets import TargetPopulation

I32_MIN, I32_MAX = -(2**31), 2**31 - 1


class Perceivers:
    def __init__(self, positions: np.ndarray, sensing_radius: float, loc_error: float,
                 rng: np.random.Generator, relay_targets: int = 0):
        self.positions = np.asarray(positions, dtype=float)
        self.sensing_radius = sensing_radius
        self.loc_error = loc_error
        self.rng = rng
        self.relay = relay_targets > 0
        self.knows = np.zeros((len(self.positions), relay_targets), dtype=bool)  # [perceiver, target]
        self.observer = np.full(relay_targets, NO_CAMERA, dtype=np.int64)

    def hear_observed(self, target_id: int, camera_id: int, x: float, y: float, reach: float) -> None:
        """A camera centred at (x, y) m said ``target_id`` is observed: the perceivers within
        ``reach`` of it learn so."""
        if not self.relay or not 0 <= target_id < self.observer.size:
            return
        near = (self.positions[:, 0] - x) ** 2 + (self.positions[:, 1] - y) ** 2 <= reach * reach
        self.knows[near, target_id] = True
        if self.observer[target_id] == NO_CAMERA:
            self.observer[target_id] = camera_id

    def sample(self, t: float, targets: TargetPopulation, wanted: set[int]) -> dict[int, tuple[np.ndarray, ...]]:
        """Requests at ``t`` of the perceivers in ``wanted``: {perceiver: (ids, x, y)}."""
        ids = targets.salient_active(t)
        if ids.size == 0 or not wanted:
            return {}
        x, y, _, _ = targets.state(ids, t)
        out: dict[int, tuple[np.ndarray, ...]] = {}
        r2 = self.sensing_radius**2
        if self.relay:
            sensing = ((x[None, :] - self.positions[:, :1]) ** 2 + (y[None, :] - self.positions[:, 1:]) ** 2) <= r2
            known = self.knows[:, ids]
            shared = (known & sensing).any(axis=0)  # the hand-over among perceivers seeing the target
            if shared.any():
                self.knows[:, ids] = known | (sensing & shared)
        for p in sorted(wanted):
            px, py = self.positions[p]
            near = sensing[p] if self.relay else (x - px) ** 2 + (y - py) ** 2 <= r2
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
            if self.relay and self.knows[p, ids].any():
                seen = self.knows[p, ids].tolist()
                cams = self.observer[ids].tolist()
                out[p] = [TIM(i, c if o else NO_CAMERA, x, y, 0, 0, t_occ_ms, int(o), int(o)).encode()
                          for i, x, y, o, c in zip(ids.tolist(), x_mm, y_mm, seen, cams)]
            else:
                out[p] = [TIM(i, NO_CAMERA, x, y, 0, 0, t_occ_ms, 0, 0).encode()
                          for i, x, y in zip(ids.tolist(), x_mm, y_mm)]
        return out
