"""Perceiver nodes (thesis §3.2): proximity sensors at every center of movement.

Every 1/f_p seconds — all perceivers at the same instants, being synchronised by NTP (§3.2) —
each perceiver reports every salient target within its sensing radius as a target request
TR = (ID, p, t_occ) (Eq. 3.6). Its position estimate is the true position corrupted by a
localization error uniform in a disc of radius h (§3.2.2), drawn per request.
"""

from __future__ import annotations

import math

import numpy as np

from acn_mw.codec import EncodeError
from acn_mw.layer1_comm.wire import NO_CAMERA, TIM, TIM_STRUCT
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
        cells = _Cells(x, y, self.sensing_radius)
        for p in sorted(wanted):
            px, py = self.positions[p]
            near = cells.around(px, py)
            near = near[(x[near] - px) ** 2 + (y[near] - py) ** 2 <= r2]
            if near.size == 0:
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
            x_mm = np.clip(np.round(xs * 1000.0), I32_MIN, I32_MAX).astype(np.int64)
            y_mm = np.clip(np.round(ys * 1000.0), I32_MIN, I32_MAX).astype(np.int64)
            out[p] = encode_requests(ids, x_mm, y_mm, t_occ_ms)
        return out


class _Cells:
    """Targets on a grid of square cells one sensing radius wide, so that a perceiver looks only at
    those of the cells around it (issue 17: at 32×32, 1,024 perceivers and ~13,000 salient
    targets) rather than at every target; :meth:`around` returns indices in ascending order, a
    superset of those within the radius, which the exact test then selects as before."""

    def __init__(self, x: np.ndarray, y: np.ndarray, radius: float):
        self.size = radius if radius > 0 else 1.0
        self.reach = radius * 1.001  # a margin so that rounding in the cell index never misses one
        i, j = np.floor(x / self.size).astype(np.int64), np.floor(y / self.size).astype(np.int64)
        self.i0, self.i1, self.j0, self.j1 = int(i.min()), int(i.max()), int(j.min()), int(j.max())
        self.columns = self.j1 - self.j0 + 1
        key = (i - self.i0) * self.columns + (j - self.j0)
        self.order = np.argsort(key, kind="stable")
        self.keys = key[self.order]

    def around(self, px: float, py: float) -> np.ndarray:
        rows = np.arange(max(math.floor((px - self.reach) / self.size), self.i0),
                         min(math.floor((px + self.reach) / self.size), self.i1) + 1)
        j_lo = max(math.floor((py - self.reach) / self.size), self.j0)
        j_hi = min(math.floor((py + self.reach) / self.size), self.j1)
        if rows.size == 0 or j_lo > j_hi:
            return np.zeros(0, dtype=np.int64)
        base = (rows - self.i0) * self.columns
        starts = np.searchsorted(self.keys, base + (j_lo - self.j0), side="left")
        ends = np.searchsorted(self.keys, base + (j_hi - self.j0), side="right")
        return np.sort(np.concatenate([self.order[a:b] for a, b in zip(starts.tolist(), ends.tolist())]))


# The TIM's layout (acn_mw.layer1_comm.wire.TIM_STRUCT, ">IIiiiiIBB") as a packed numpy record.
_TIM_RECORD = np.dtype([(name, code) for name, code in zip(TIM.RANGES, (">u4", ">u4", ">i4", ">i4", ">i4", ">i4",
                                                                         ">u4", "u1", "u1"))])
assert _TIM_RECORD.itemsize == TIM_STRUCT.size


def encode_requests(ids: np.ndarray, x_mm: np.ndarray, y_mm: np.ndarray, t_occ_ms: int) -> list[bytes]:
    """The 30-byte TIMs of target requests (no camera, no velocity, not observed or scheduled), in
    one numpy pass: the bytes ``TIM(id, NO_CAMERA, x, y, 0, 0, t_occ_ms, 0, 0).encode()`` gives,
    without building a message per request (issue 17: 40,000 requests/s at 32×32)."""
    values = {"target_id": ids, "x_mm": x_mm, "y_mm": y_mm}
    for name, v in values.items():
        lo, hi = TIM.RANGES[name]
        if v.size and not (lo <= int(v.min()) and int(v.max()) <= hi):
            raise EncodeError(f"TIM.{name}: a value outside {lo} … {hi}")
    lo, hi = TIM.RANGES["t_occ_ms"]
    if not lo <= t_occ_ms <= hi:
        raise EncodeError(f"TIM.t_occ_ms: {t_occ_ms} outside {lo} … {hi}")
    records = np.zeros(ids.size, dtype=_TIM_RECORD)
    for name, v in values.items():
        records[name] = v
    records["camera_id"] = NO_CAMERA
    records["t_occ_ms"] = t_occ_ms
    raw = records.tobytes()
    size = _TIM_RECORD.itemsize
    return [raw[k:k + size] for k in range(0, len(raw), size)]
