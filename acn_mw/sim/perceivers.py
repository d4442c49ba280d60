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
_TARGET = 2**32 - 1
"""The target's bits of a (perceiver, target) code."""


class Perceivers:
    """The perceivers at ``positions``; with ``relay``, the observed state they hold and hand over.

    What they know is kept as numpy arrays, searched per sample rather than walked per target
    (issue 17: at 32×32 a Python loop over every (perceiver, target) pair of the targets known
    to be observed took a tenth of the run): the pairs (target, a perceiver that knows it is
    observed) as sorted codes ``perceiver · 2³² + target`` (a sample's pairs come ordered so, which
    keeps the search cheap), and the camera first heard to
    observe each target. A target that has left the area is never sensed again, so its entries
    are dropped (``t`` never goes back from one call to the next)."""

    PRUNE_EVERY_S = 10.0
    """How often (simulated s) the entries of targets that have left the area are dropped."""

    def __init__(self, positions: np.ndarray, sensing_radius: float, loc_error: float,
                 rng: np.random.Generator, relay: bool = False):
        self.positions = np.asarray(positions, dtype=float)
        self.sensing_radius = sensing_radius
        self.loc_error = loc_error
        self.rng = rng
        self.relay = relay
        self._count = len(self.positions)
        self._every = list(range(self._count))
        self._known = np.empty(0, dtype=np.int64)  # sorted codes of the pairs (target, perceiver that knows)
        self._observer_ids = np.empty(0, dtype=np.int64)  # targets with an observer, sorted
        self._observer_cams = np.empty(0, dtype=np.int64)  # the camera first heard to observe each
        self._heard: list[tuple[int, int, np.ndarray]] = []  # (target, camera, perceivers) not yet folded in
        self._prune_at = 0.0
        self._near_camera: dict[tuple[float, float, float], np.ndarray] = {}
        """(x, y, reach) of a camera's center → the perceivers within reach (issue 17: a test of every
        perceiver for every observed TIM grew with the network; a center moves only with ENRA)."""

    def hear_observed(self, target_id: int, camera_id: int, x: float, y: float, reach: float) -> None:
        """A camera centred at (x, y) m said ``target_id`` is observed: the perceivers within
        ``reach`` of it learn so."""
        if not self.relay:
            return
        key = (x, y, reach)
        near = self._near_camera.get(key)
        if near is None:
            d2 = (self.positions[:, 0] - x) ** 2 + (self.positions[:, 1] - y) ** 2
            near = np.flatnonzero(d2 <= reach * reach)
            if len(self._near_camera) >= 4 * self._count:  # centers ENRA left, or not numbers (NaN)
                self._near_camera.clear()
            self._near_camera[key] = near
        if near.size:
            self._heard.append((target_id, camera_id, near))

    def knowers(self, target_id: int) -> set[int]:
        """The perceivers that know ``target_id`` is observed."""
        self._fold_heard()
        return set((self._known[(self._known & _TARGET) == target_id] >> 32).tolist())

    def observer(self, target_id: int) -> int | None:
        """The camera first heard to observe ``target_id`` (None: none heard)."""
        self._fold_heard()
        k = int(np.searchsorted(self._observer_ids, target_id))
        found = k < self._observer_ids.size and self._observer_ids[k] == target_id
        return int(self._observer_cams[k]) if found else None

    def _fold_heard(self) -> None:
        """What :meth:`hear_observed` heard since the last sample, into the arrays, in the order
        heard: a target's observer is the first camera heard (a later one does not replace it)."""
        if not self._heard:
            return
        heard, self._heard = self._heard, []
        self._add_pairs(np.concatenate([(near << 32) + target for target, _, near in heard]))
        targets, first = np.unique(np.array([target for target, _, _ in heard], dtype=np.int64), return_index=True)
        new = ~_member(self._observer_ids, targets)
        if new.any():
            cams = np.array([camera for _, camera, _ in heard], dtype=np.int64)[first[new]]
            at = np.searchsorted(self._observer_ids, targets[new])
            self._observer_ids = np.insert(self._observer_ids, at, targets[new])
            self._observer_cams = np.insert(self._observer_cams, at, cams)

    def _add_pairs(self, codes: np.ndarray) -> None:
        codes = np.unique(codes)
        codes = codes[~_member(self._known, codes)]
        if codes.size:
            self._known = np.insert(self._known, np.searchsorted(self._known, codes), codes)

    def _prune(self, t: float, targets: TargetPopulation) -> None:
        """Drop the entries of targets that have left the area by ``t`` (or are none of the
        population: a stranger's id), which no later sample can sense."""
        if t < self._prune_at:
            return
        self._prune_at = t + self.PRUNE_EVERY_S
        exit_ = targets.exit
        for_now = lambda ids: (ids < exit_.size) & (exit_[np.minimum(ids, exit_.size - 1)] > t)  # noqa: E731
        if self._known.size:
            self._known = self._known[for_now(self._known & _TARGET)]
        if self._observer_ids.size:
            keep = for_now(self._observer_ids)
            self._observer_ids, self._observer_cams = self._observer_ids[keep], self._observer_cams[keep]

    def _hand_over(self, codes: np.ndarray, row: np.ndarray, targets: int) -> None:
        """Perceivers sensing a target one of them knows to be observed learn it too: ``codes`` are
        the (target, sensing perceiver) pairs of this sample, ``row`` each pair's target (of
        ``targets``). Each target's own set is updated from its own sensing perceivers, so the
        order of the targets does not matter."""
        knows = _member(self._known, codes)
        if not knows.any():
            return
        reached = np.zeros(targets, dtype=bool)
        reached[row[knows]] = True
        self._add_pairs(codes[reached[row] & ~knows])

    def _sample_all(self, t: float, targets: TargetPopulation,
                    wanted: set[int]) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None:
        """Every request at ``t`` of the perceivers in ``wanted``, hand-over done: (perceiver, id,
        x, y) per request, by perceiver then id; None if there are none."""
        ids = targets.salient_active(t)
        if ids.size == 0 or not wanted:
            return None
        x, y, _, _ = targets.state(ids, t)
        order = sorted(wanted)
        every = None
        if self.relay:
            self._fold_heard()
            self._prune(t, targets)
            if self._known.size:
                every = _pairs(self.positions, self._every, x, y, self.sensing_radius)
                self._hand_over((every[0] << 32) + ids[every[1]], every[1], ids.size)
        if every is not None and len(order) == self._count:
            pair, row = every  # every perceiver is wanted: the pairs are the same
        else:
            pair, row = _pairs(self.positions, order, x, y, self.sensing_radius)
            pair = np.asarray(order, dtype=np.int64)[pair]
        sel, mx, my = ids[row], x[row], y[row]
        if self.loc_error > 0 and row.size:
            # The draws one perceiver after another would take — its radii, then its angles — in one
            # call: the request j of a perceiver whose requests start at s uses draws s + j and
            # s + j + n (n: that perceiver's requests).
            starts = np.flatnonzero(np.r_[True, pair[1:] != pair[:-1]])
            counts = np.diff(np.r_[starts, pair.size])
            at = np.arange(pair.size) + np.repeat(starts, counts)
            draws = self.rng.random(2 * pair.size)
            r = self.loc_error * np.sqrt(draws[at])
            a = 2 * np.pi * draws[at + np.repeat(counts, counts)]
            mx = mx + r * np.cos(a)
            my = my + r * np.sin(a)
        return pair, sel, mx, my

    def sample(self, t: float, targets: TargetPopulation, wanted: set[int]) -> dict[int, tuple[np.ndarray, ...]]:
        """Requests at ``t`` of the perceivers in ``wanted``: {perceiver: (ids, x, y)}."""
        flat = self._sample_all(t, targets, wanted)
        if flat is None:
            return {}
        pair, sel, mx, my = flat
        found, first = np.unique(pair, return_index=True)
        return {p: part for p, part in zip(found.tolist(), zip(*(np.split(v, first[1:]) for v in (sel, mx, my))))}

    def requests(self, t: float, targets: TargetPopulation, wanted: set[int], t_occ_ms: int) -> dict[int, list[bytes]]:
        """The 30-byte TIMs each perceiver in ``wanted`` publishes at ``t`` (DESIGN.md §4), stamped
        ``t_occ_ms`` on the perceivers' clock: {perceiver: [payload, …]}. A request of a target its
        perceiver knows to be observed says so: observed and scheduled, by the camera first heard
        to observe it."""
        flat = self._sample_all(t, targets, wanted)
        if flat is None:
            return {}
        # Every perceiver's requests encoded in one pass (issue 17: one pass per perceiver cost
        # its numpy overhead 1,024 times a sample at 32×32), then cut back into perceivers.
        pair, ids, x, y = flat
        x_mm = np.clip(np.round(x * 1000.0), I32_MIN, I32_MAX).astype(np.int64)
        y_mm = np.clip(np.round(y * 1000.0), I32_MIN, I32_MAX).astype(np.int64)
        observed = camera = None
        if self.relay and self._known.size:
            observed = _member(self._known, (pair << 32) + ids)
            camera = np.full(ids.size, NO_CAMERA, dtype=np.int64)
            camera[observed] = self._observer_cams[np.searchsorted(self._observer_ids, ids[observed])]
        payloads = encode_requests(ids, x_mm, y_mm, t_occ_ms, camera, observed)
        found, first = np.unique(pair, return_index=True)
        ends = np.r_[first[1:], pair.size].tolist()
        return {p: payloads[a:b] for p, a, b in zip(found.tolist(), first.tolist(), ends)}


def _member(sorted_codes: np.ndarray, codes: np.ndarray) -> np.ndarray:
    """Whether each of ``codes`` is in ``sorted_codes`` (ascending)."""
    if sorted_codes.size == 0:
        return np.zeros(codes.size, dtype=bool)
    at = np.minimum(np.searchsorted(sorted_codes, codes), sorted_codes.size - 1)
    return sorted_codes[at] == codes


def _pairs(positions: np.ndarray, perceivers: list[int], x: np.ndarray, y: np.ndarray,
           radius: float) -> tuple[np.ndarray, np.ndarray]:
    """Every (perceiver, target) with the target at (x, y) within ``radius`` of the perceiver, as
    two arrays — the perceiver's index in ``perceivers`` and the target's index — ordered by
    perceiver, then target: the pairs a test of every target against every perceiver finds, by
    the same arithmetic, but found on a grid of square cells one radius wide, all perceivers at
    once (issue 17: at 32×32, 1,024 perceivers and ~13,000 salient targets)."""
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
    return pair[ranked], target[ranked]


# The TIM's layout (acn_mw.layer1_comm.wire.TIM_STRUCT, ">IIiiiiIBB") as a packed numpy record.
_TIM_RECORD = np.dtype([(name, code) for name, code in zip(TIM.RANGES, (">u4", ">u4", ">i4", ">i4", ">i4", ">i4",
                                                                         ">u4", "u1", "u1"))])
assert _TIM_RECORD.itemsize == TIM_STRUCT.size


def encode_requests(ids: np.ndarray, x_mm: np.ndarray, y_mm: np.ndarray, t_occ_ms: int,
                    camera: np.ndarray | None = None, observed: np.ndarray | None = None) -> list[bytes]:
    """The 30-byte TIMs of target requests (no velocity), in one numpy pass: the bytes
    ``TIM(id, NO_CAMERA, x, y, 0, 0, t_occ_ms, 0, 0).encode()`` gives — or, where ``observed``,
    ``TIM(id, camera, x, y, 0, 0, t_occ_ms, 1, 1)`` (a camera id heard in a TIM) —, without
    building a message per request (issue 17: 40,000 requests/s at 32×32)."""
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
    records["camera_id"] = NO_CAMERA if camera is None else camera
    records["t_occ_ms"] = t_occ_ms
    if observed is not None:
        records["observed"] = observed
        records["scheduled"] = observed
    raw = records.tobytes()
    size = _TIM_RECORD.itemsize
    return [raw[k:k + size] for k in range(0, len(raw), size)]
