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

from acn_mw.codec import EncodeError
from acn_mw.layer1_comm.wire import NO_CAMERA, TIM, TIM_STRUCT
from acn_mw.sim.targets import TargetPopulation

I32_MIN, I32_MAX = -(2**31), 2**31 - 1


class Perceivers:
    def __init__(self, positions: np.ndarray, sensing_radius: float, loc_error: float,
                 rng: np.random.Generator, relay: bool = False):
        self.positions = np.asarray(positions, dtype=float)
        self.sensing_radius = sensing_radius
        self.loc_error = loc_error
        self.rng = rng
        self.relay = relay
        self.known: dict[int, set[int]] = {}  # target → the perceivers that know it is observed
        self.observer: dict[int, int] = {}  # target → the camera that observed it

    def hear_observed(self, target_id: int, camera_id: int, x: float, y: float, reach: float) -> None:
        """A camera centred at (x, y) m said ``target_id`` is observed: the perceivers within
        ``reach`` of it learn so."""
        if not self.relay:
            return
        d2 = (self.positions[:, 0] - x) ** 2 + (self.positions[:, 1] - y) ** 2
        near = np.flatnonzero(d2 <= reach * reach).tolist()
        if near:
            self.known.setdefault(target_id, set()).update(near)
            self.observer.setdefault(target_id, camera_id)

    def _hand_over(self, ids: np.ndarray, x: np.ndarray, y: np.ndarray) -> None:
        """Perceivers sensing a target one of them knows to be observed learn it too."""
        known = self.known
        hit = np.array([k for k, tid in enumerate(ids.tolist()) if tid in known], dtype=np.int64)
        if hit.size == 0:
            return
        # The perceivers sensing each of them, found on a grid of cells (issue 17: a test of every
        # such target against every perceiver cost 50 ms a sample at 32×32); each target's own set
        # is updated from its own sensing perceivers, so the order of the targets does not matter.
        every = list(range(len(self.positions)))
        sensed_by: dict[int, list[int]] = {}
        for p, rows in _near_each(self.positions, every, x[hit], y[hit], self.sensing_radius).items():
            for row in rows.tolist():
                sensed_by.setdefault(row, []).append(p)
        for row, seen_by in sensed_by.items():
            knowers = known[int(ids[hit[row]])]
            if knowers.intersection(seen_by):
                knowers.update(seen_by)

    def _mark_observed(self, p: int, ids: np.ndarray, x_mm: np.ndarray, y_mm: np.ndarray, t_occ_ms: int,
                       payloads: list[bytes]) -> None:
        """Re-encode the requests of perceiver ``p`` of targets it knows to be observed. The values
        are those :func:`encode_requests` checked (and a camera id heard in a TIM), so they are
        packed without building a message (issue 17: ``known`` only grows, and this runs per
        perceiver and sample)."""
        known, pack = self.known, TIM_STRUCT.pack
        for k, tid in enumerate(ids.tolist()):
            knowers = known.get(tid)
            if knowers is not None and p in knowers:
                payloads[k] = pack(tid, self.observer[tid], int(x_mm[k]), int(y_mm[k]), 0, 0, t_occ_ms, 1, 1)

    def sample(self, t: float, targets: TargetPopulation, wanted: set[int]) -> dict[int, tuple[np.ndarray, ...]]:
        """Requests at ``t`` of the perceivers in ``wanted``: {perceiver: (ids, x, y)}."""
        ids = targets.salient_active(t)
        if ids.size == 0 or not wanted:
            return {}
        x, y, _, _ = targets.state(ids, t)
        if self.relay and self.known:
            self._hand_over(ids, x, y)
        out: dict[int, tuple[np.ndarray, ...]] = {}
        near_each = _near_each(self.positions, sorted(wanted), x, y, self.sensing_radius)
        for p in sorted(wanted):
            near = near_each.get(p)
            if near is None:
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
        samples = self.sample(t, targets, wanted)
        if not samples:
            return {}
        # Every perceiver's requests encoded in one pass (issue 17: one pass per perceiver cost
        # its numpy overhead 1,024 times a sample at 32×32), then cut back into perceivers.
        ids = np.concatenate([sample[0] for sample in samples.values()])
        x_mm = np.clip(np.round(np.concatenate([sample[1] for sample in samples.values()]) * 1000.0),
                       I32_MIN, I32_MAX).astype(np.int64)
        y_mm = np.clip(np.round(np.concatenate([sample[2] for sample in samples.values()]) * 1000.0),
                       I32_MIN, I32_MAX).astype(np.int64)
        payloads = encode_requests(ids, x_mm, y_mm, t_occ_ms)
        out = {}
        start = 0
        for p, sample in samples.items():
            end = start + sample[0].size
            out[p] = payloads[start:end]
            if self.relay and self.known:
                self._mark_observed(p, ids[start:end], x_mm[start:end], y_mm[start:end], t_occ_ms, out[p])
            start = end
        return out


def _near_each(positions: np.ndarray, perceivers: list[int], x: np.ndarray, y: np.ndarray,
                radius: float) -> dict[int, np.ndarray]:
    """For each perceiver, the indices (ascending) of the targets at (x, y) within ``radius`` of it,
    perceivers with none left out — the targets a test of every target against every perceiver
    finds, by the same arithmetic, but found on a grid of square cells one radius wide, all
    perceivers at once (issue 17: at 32×32, 1,024 perceivers and ~13,000 salient targets)."""
    size = radius if radius > 0 else 1.0
    reach = radius * 1.001  # a margin so that rounding in the cell index never misses a target
    i, j = np.floor(x / size).astype(np.int64), np.floor(y / size).astype(np.int64)
    i0, j0 = int(i.min()), int(j.min())
    columns = int(j.max()) - j0 + 1
    key = (i - i0) * columns + (j - j0)
    order = np.argsort(key, kind="stable")
    keys = key[order]
    px, py = positions[perceivers, 0], positions[perceivers, 1]
    # Each perceiver's rows of cells (i) and its span of columns (j), clipped to the targets'.
    i_lo = np.maximum(np.floor((px - reach) / size).astype(np.int64), i0)
    i_hi = np.minimum(np.floor((px + reach) / size).astype(np.int64), int(i.max()))
    j_lo = np.maximum(np.floor((py - reach) / size).astype(np.int64), j0)
    j_hi = np.minimum(np.floor((py + reach) / size).astype(np.int64), int(j.max()))
    rows = np.where(j_lo <= j_hi, np.maximum(i_hi - i_lo + 1, 0), 0)
    owner = np.repeat(np.arange(len(perceivers)), rows)  # one entry per (perceiver, row)
    row = i_lo[owner] + np.arange(owner.size) - np.repeat(np.cumsum(rows) - rows, rows)
    base = (row - i0) * columns - j0
    starts = np.searchsorted(keys, base + j_lo[owner], side="left")
    lengths = np.searchsorted(keys, base + j_hi[owner], side="right") - starts
    # Every (perceiver, candidate target) pair, then the exact test.
    pair = np.repeat(owner, lengths)
    slot = np.repeat(starts - (np.cumsum(lengths) - lengths), lengths) + np.arange(int(lengths.sum()))
    target = order[slot]
    inside = (x[target] - px[pair]) ** 2 + (y[target] - py[pair]) ** 2 <= radius**2
    pair, target = pair[inside], target[inside]
    ranked = np.lexsort((target, pair))
    pair, target = pair[ranked], target[ranked]
    found, first = np.unique(pair, return_index=True)
    return {perceivers[k]: part for k, part in zip(found.tolist(), np.split(target, first[1:]))}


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
