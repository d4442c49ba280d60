"""The pose manager (thesis §4.2.4, Fig. 4.4; Alg. 3 l. 10–17): the best pose for a target.

For every candidate point p_j of the actuation range the camera would arrive at
t_p = now + arrival(p_j); the target's position at t_p is predicted linearly (Alg. 3 l. 12)
and the imaging quality Q(p_j, p_tr) of Eq. 5.4 evaluated — the heat map of Fig. 4.4. The
best point whose predicted target position lies in A_r is the target's pose.

Exact pruning, so the heat map need not be computed where it cannot matter: Q > q_min needs
(d, β) inside the ellipse c1·d² + c2·β² > ln q_min, so the camera must stand ahead of the
target within a lateral distance L = max_d d·sin β_max(d) of its predicted path (about 1.05 m
for the defaults). Points outside that corridor are skipped; the result is the same as
evaluating all points, for every pose the scheduler could accept. The corridor's points are
found row by row of the grid (:func:`corridor_points`), so the points far from every path are
never touched: on a small overloaded network (4 cameras of a_r = 25 m, 7,845 points, tens of
targets each) that test was a third of the run.

Beyond the thesis, for a target tracked by a Kalman filter (``cov`` given): the pose manager
plans for the *distribution* of the prediction. At each pose's capture instant the predicted
position and velocity carry the filter's covariance carried forward to that instant
(:func:`~acn_mw.layer2_positioning.prediction.covariance_at`); the distance d and the view
angle β then vary with their first-order sensitivities (σ_d² = σ_p²; σ_β² = σ_p²/d² + σ_v²/|v|²
+ 2 cos β · c_pv/(d·|v|), the bearing of the target seen from the camera and its heading both
move), and the success probability is P(c1·d² + c2·β² > ln q_min), i.e. P(|β| < B·√(1 − (d/D)²))
for a Gaussian β, averaged over d's Gaussian error by five-point Gauss–Hermite quadrature, times
the probability that the target lies inside the view's span (α/2 against the bearing's σ_p/d). A pose counts
only with a success probability of at least ``success_probability``; a prediction far ahead
is uncertain, so captures are taken where it is still good. A camera that re-plans its pose as
requests arrive captures with a prediction at most one request period old: ``horizon_s``
caps how far ahead of the covariance's time the uncertainty is carried. Without ``cov`` every pose's
probability is 1 where the predicted Q exceeds q_min — the thesis's rule.

A head with a zoom (``zoom`` = (hold_m, zoom_max), :mod:`~acn_mw.layer2_positioning.quality`)
is judged at its planned zoom: d becomes the effective distance d/z (Eq. 4.1's reach grows
z-fold), the corridor is the one of its longest focal length, and a pose carries its planned
magnification.

Which pose is a target's (``value``): ``quality`` — the highest predicted Q (Alg. 3 l. 15–17,
ties: the earliest capture); ``throughput`` — the earliest capture that is likely enough (ties:
the likelier), since any capture above q_min counts and a shorter drive frees the camera sooner.
Beyond that, for a target faster than the camera (``FAST_SPEED_RATIO``) ``slack_s`` > 0 takes
its highest-Q likely pose captured at most ``slack_s`` after its earliest one (issue 12): on the
target-speed sweep (2×2, 15 m/s) the earliest poses (Q ≈ 0.78) had a camera capture half as many
targets as the thesis's rule — a camera that cannot catch up with such targets gains little from
a capture a second sooner, and the later, head-on pose leaves it further along the target's way.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from acn_mw.layer2_positioning.geometry import bearing_deg, view_angle_deg
from acn_mw.layer2_positioning.mapping_engine import MappingEngine
from acn_mw.layer2_positioning.prediction import covariance_at
from acn_mw.layer2_positioning.quality import planned_zoom, zoomed_distance, zoomed_distance2
from acn_mw.layer0_sensing.motion import pan_time

DEG = 180.0 / math.pi
# Five-point Gauss–Hermite quadrature for expectations over N(0, 1): the float64 values of
# numpy.polynomial.hermite_e.hermegauss(5), weights divided by their sum (a test checks them),
# written out so that a node does not load numpy.polynomial and LAPACK for them (1.8 MB).
_NODES = np.array([-2.8569700138728056, -1.355626179974266, 0.0, 1.355626179974266, 2.8569700138728056])
_WEIGHTS = np.array([0.011257411327720677, 0.22207592200561257, 0.5333333333333335, 0.22207592200561257,
                     0.011257411327720677])
_GAUSS_HERMITE = tuple(zip(_NODES.tolist(), _WEIGHTS.tolist()))
_SMALL = 16
"""Up to this many poses :meth:`PoseManager.success_probability` computes in Python floats:
below it numpy's per-call cost (some 70 calls) is most of the work."""


_ERFC = math.erfc
_MINUS_SQRT1_2 = -math.sqrt(0.5)


def normal_cdf(x: np.ndarray) -> np.ndarray:
    """Φ(x), the standard normal CDF, element-wise: ½·erfc(−x/√2) with the standard library's
    erfc (about 1e-16 absolute), so a node needs no SciPy (``scipy.special.ndtr``, +14.7 MB)."""
    x = np.asarray(x, dtype=float)
    return 0.5 * np.array([_ERFC(v) for v in (x * _MINUS_SQRT1_2).ravel().tolist()]).reshape(x.shape)


@lru_cache(maxsize=64)
def corridor_half_width(c1: float, c2: float, q_min: float) -> float:
    """Largest sideways offset of a camera from a target's path that can still give Q > q_min
    (remembered: every camera of a simulated network asks it with the same values)."""
    log_q = math.log(q_min)
    d_lim = math.sqrt(log_q / c1)
    d = np.linspace(0.0, d_lim, 4001)
    beta = np.sqrt(np.maximum((log_q - c1 * d * d) / c2, 0.0))
    return float(np.max(d * np.sin(np.radians(np.minimum(beta, 90.0))))) * 1.001 + 1e-6


FAST_SPEED_RATIO = 1.2
"""A target is *fast* when it moves faster than this many times the camera's top speed: the camera
cannot catch up with it, so where it ends a capture matters more than a capture a few seconds sooner
(``slack_s``; issue 12, measured in docs/experiments/drofacn/target-speed.md)."""

_ONLY_FIRST = np.zeros(1, dtype=np.int64)
"""``keep`` for a call of one target (read only)."""
_SLACK = 1e-9
"""m: what the row-by-row search of :func:`corridor_points` adds to every bound, against rounding."""
_FULL_TEST_PAIRS = 12_000
"""Up to this many (target, point) pairs :func:`corridor_points` tests them all (measured: the
row-by-row search's ~40 numpy calls cost more than the full test of one target against the
headline's 1,961 points, less from about 12,000 pairs on)."""


def corridor_points(mapping: MappingEngine, tx: np.ndarray, ty: np.ndarray, ux: np.ndarray, uy: np.ndarray,
                    keep: np.ndarray, corridor: float) -> tuple[np.ndarray, np.ndarray]:
    """The (target, point) pairs of the targets ``keep`` (ascending) and the points of
    ``mapping`` that lie ahead of the target (along ≥ 0) within ``corridor`` of its path (u the
    unit heading), in ``np.nonzero`` order — the same pairs as testing every point, found
    without touching the others: per grid row, the points that can pass lie between two x
    values (:class:`~acn_mw.layer2_positioning.mapping_engine.GridRows`), taken one column wider
    on each side; only those are tested, with the same arithmetic as the full test. Below
    ``_FULL_TEST_PAIRS`` (target, point) pairs testing them all costs less than the search."""
    if keep.size * mapping.px.size <= _FULL_TEST_PAIRS:
        rel_x = mapping.px[None, :] - tx[keep, None]
        rel_y = mapping.py[None, :] - ty[keep, None]
        along = ux[keep, None] * rel_x + uy[keep, None] * rel_y
        lateral = np.abs(ux[keep, None] * rel_y - uy[keep, None] * rel_x)
        ti, pj = np.nonzero((lateral <= corridor) & (along >= 0.0))
        return keep[ti], pj
    rows = mapping.rows
    cx, cy = mapping.center
    ox, oy = tx[keep, None] - cx, ty[keep, None] - cy  # the targets from the center
    a, b = ux[keep, None], uy[keep, None]
    d_y = rows.offsets[None, :] - oy  # (targets, rows): each row's y from the target
    # |a·dy − b·dx| ≤ L: dx between (a·dy ∓ L)/b, or any dx where b is (nearly) 0
    width = np.abs(ox) + mapping.actuation_radius + rows.step  # beyond any |dx| a row can hold
    flat = np.abs(b) <= 1e-12
    b_safe = np.where(flat, 1.0, b)
    c = a * d_y
    lim = corridor + _SLACK
    lat1, lat2 = (c - lim) / b_safe, (c + lim) / b_safe
    lo = np.where(flat, -np.inf, np.minimum(lat1, lat2))
    hi = np.where(flat, np.inf, np.maximum(lat1, lat2))
    empty = flat & (np.abs(c) > lim + np.abs(b) * width)
    # a·dx + b·dy ≥ 0: dx beyond −b·dy/a, or every dx (or none) where a is (nearly) 0
    upright = np.abs(a) <= 1e-12
    bound = -b * d_y / np.where(upright, 1.0, a)
    lo = np.where(~upright & (a > 0), np.maximum(lo, bound - _SLACK), lo)
    hi = np.where(~upright & (a < 0), np.minimum(hi, bound + _SLACK), hi)
    empty |= upright & (b * d_y < -np.abs(a) * width - _SLACK)
    # dx → grid columns (x offset from the center over the step), one wider on each side
    reach = (rows.offsets.size + 1) * rows.step
    col_lo = np.floor(np.clip(lo + ox, -reach, reach) / rows.step).astype(np.int64) - 1
    col_hi = np.ceil(np.clip(hi + ox, -reach, reach) / rows.step).astype(np.int64) + 1
    col_lo = np.maximum(col_lo, rows.lo[None, :])
    col_hi = np.minimum(col_hi, rows.hi[None, :])
    counts = np.where(empty, 0, np.maximum(col_hi - col_lo + 1, 0)).ravel()
    total = int(counts.sum())
    if total == 0:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    first = (rows.start[None, :] + col_lo - rows.lo[None, :]).ravel()
    ends = np.cumsum(counts)
    pj = np.repeat(first - ends + counts, counts) + np.arange(total)
    ti = np.repeat(np.repeat(keep, rows.offsets.size), counts)
    rel_x = mapping.px[pj] - tx[ti]
    rel_y = mapping.py[pj] - ty[ti]
    along = ux[ti] * rel_x + uy[ti] * rel_y
    lateral = np.abs(ux[ti] * rel_y - uy[ti] * rel_x)
    hit = (lateral <= corridor) & (along >= 0.0)
    return ti[hit], pj[hit]


@dataclass(frozen=True, slots=True)
class PoseChoice:
    """The best pose found for one target."""

    target_index: int
    quality: float
    x: float
    y: float
    orientation_deg: float
    capture_time: float
    probability: float = 1.0
    zoom: float = 1.0
    """The planned magnification (1: fixed optics)."""


class PoseManager:
    def __init__(self, c1: float, c2: float, q_min: float, pan_rate: float, span_deg: float = 48.0,
                 value: str = "quality", success_probability: float = 0.9, process_noise: float = 0.0,
                 horizon_s: float = math.inf, zoom: tuple[float, float] | None = None, slack_s: float = 0.0):
        self.c1, self.c2, self.q_min, self.pan_rate = c1, c2, q_min, pan_rate
        self.horizon_s = horizon_s
        self.slack_s = slack_s
        self.half_span_rad = math.radians(span_deg) / 2
        self.value, self.p_min, self.q = value, success_probability, process_noise
        self.zoom = zoom
        # the longest focal length reaches furthest: its corridor holds every zoom's
        self.corridor = corridor_half_width(c1 / (1.0 if zoom is None else zoom[1]) ** 2, c2, q_min)
        self.distance_limit = math.sqrt(math.log(q_min) / c1)  # D: Q = q_min at β = 0
        self.angle_limit = math.sqrt(math.log(q_min) / c2)  # B: Q = q_min at d = 0

    def success_probability(self, d2, beta_deg, speed, tau, cov) -> np.ndarray:
        """P(capture succeeds) for targets whose predicted (d², β) at the capture instant, τ s after
        ``cov``'s time, are given; ``cov``: (p00, p01, p11) per target (see the module's doc)."""
        if d2.size <= _SMALL and self.zoom is None:
            return self._success_probability_small(d2, beta_deg, speed, tau, cov)
        pp, pv, vv = covariance_at(cov[0], cov[1], cov[2], tau, self.q)
        d = np.sqrt(np.maximum(d2, 1e-6))
        v = np.maximum(speed, 1e-3)
        cos_b = np.cos(np.radians(beta_deg))
        sigma_b = np.sqrt(np.maximum(pp / (d * d) + vv / (v * v) + 2.0 * cos_b * pv / (d * v), 1e-18)) * DEG
        sigma_p = np.sqrt(np.maximum(pp, 1e-18))
        # Q > q_min ⇔ (d/D)² + (β/B)² < 1; over the distance's error (Gauss–Hermite), the view
        # angle must stay within ±B·√(1 − (d/D)²).
        # All five nodes in one (5, n) pass; the rows are then summed in node order.
        dk = zoomed_distance(np.maximum(d + _NODES[:, None] * sigma_p, 0.0), self.zoom)
        limit = self.angle_limit * np.sqrt(np.maximum(1.0 - dk * dk / self.distance_limit**2, 0.0))
        # One pass of Φ over the three arguments: its cost is per element, not per call.
        n = d.size
        phi = normal_cdf(np.concatenate((((limit - beta_deg) / sigma_b).ravel(), ((-limit - beta_deg) / sigma_b).ravel(),
                                         self.half_span_rad * d / sigma_p)))
        upper, lower = phi[:5 * n].reshape(5, n), phi[5 * n:10 * n].reshape(5, n)
        terms = _WEIGHTS[:, None] * (upper - lower)
        p_quality = terms[0] + terms[1] + terms[2] + terms[3] + terms[4]
        p_view = 2.0 * phi[10 * n:] - 1.0
        return p_quality * p_view

    def _success_probability_small(self, d2, beta_deg, speed, tau, cov) -> np.ndarray:
        """:meth:`success_probability` (no zoom) for a few poses, element by element in Python
        floats: the same IEEE operations in the same order, so the same bits (``tau**3`` stays
        numpy's power, the one operation whose result differs from Python's), at a tenth of
        the numpy calls — a replan asks it for batches of four poses (issue 17)."""
        q, erfc, s = self.q, _ERFC, _MINUS_SQRT1_2
        a_lim, d_lim2, half_span = self.angle_limit, self.distance_limit**2, self.half_span_rad
        out = []
        for d2_i, b, sp, t, t3, p00, p01, p11 in zip(d2.tolist(), beta_deg.tolist(), speed.tolist(), tau.tolist(),
                                                     (tau**3).tolist(), cov[0].tolist(), cov[1].tolist(),
                                                     cov[2].tolist()):
            pp = p00 + t * (2.0 * p01 + t * p11) + q * t3 / 3.0  # covariance_at, term by term
            pv = p01 + t * p11 + q * t * t / 2.0
            vv = p11 + q * t
            d = math.sqrt(max(d2_i, 1e-6))
            v = max(sp, 1e-3)
            cos_b = math.cos(math.radians(b))
            sigma_b = math.sqrt(max(pp / (d * d) + vv / (v * v) + 2.0 * cos_b * pv / (d * v), 1e-18)) * DEG
            sigma_p = math.sqrt(max(pp, 1e-18))
            p_quality = 0.0
            for k, (node, weight) in enumerate(_GAUSS_HERMITE):
                dk = max(d + node * sigma_p, 0.0)
                limit = a_lim * math.sqrt(max(1.0 - dk * dk / d_lim2, 0.0))
                term = weight * (0.5 * erfc((limit - b) / sigma_b * s) - 0.5 * erfc((-limit - b) / sigma_b * s))
                p_quality = term if k == 0 else p_quality + term
            out.append(p_quality * (2.0 * (0.5 * erfc(half_span * d / sigma_p * s)) - 1.0))
        return np.array(out)

    def _earliest_likely(self, ti: np.ndarray, t_cap: np.ndarray, d2: np.ndarray, beta_deg: np.ndarray,
                         speed: np.ndarray, cov: tuple[np.ndarray, np.ndarray, np.ndarray],
                         threshold: float) -> list[tuple[int, float]]:
        """``throughput`` under uncertainty: per target (ascending ``ti``), the pair (index, success
        probability) of its earliest pose at least ``threshold`` likely — ties in time: the likelier,
        then the first. The same pick as ranking every pose, but the probability is computed only
        where the pick needs it: in capture-time order, a growing batch of every undecided target's
        poses at a time (one call for all targets: the probability is element by element), until
        a likely pose, then for every pose tied with it in time (usually the first pose already is)."""

        def probability(k: np.ndarray) -> np.ndarray:
            return self.success_probability(d2[k], beta_deg[k], speed[k], np.minimum(t_cap[k], self.horizon_s),
                                            tuple(c[ti[k]] for c in cov))

        order = np.lexsort((t_cap, ti))  # by target, then capture time (stable: ties keep their order)
        if ti[0] == ti[-1]:  # one target (a replan, or one in range): its batches one by one, fewer calls
            done, size = 0, 4
            while done < order.size:
                part = order[done:done + size]
                p = probability(part)
                passing = np.flatnonzero(p >= threshold)
                if passing.size:
                    first = int(passing[0])
                    times = t_cap[order[done + first:]]
                    tied = int(np.searchsorted(times, times[0], side="right"))  # poses at its capture time
                    p = p[first:first + tied]
                    if p.size < tied:
                        p = np.concatenate((p, probability(order[done + part.size:done + first + tied])))
                    best = int(np.argmax(p))  # the likeliest; ties: the first (the order is stable)
                    return [(int(order[done + first + best]), float(p[best]))]
                done, size = done + size, size * 4
            return []
        ranked = ti[order]
        starts = np.flatnonzero(np.concatenate(([True], ranked[1:] != ranked[:-1])))
        ends = np.append(starts[1:], ranked.size)
        times = t_cap[order]
        picks: dict[int, tuple[int, float]] = {}  # block → pick
        blocks = np.arange(starts.size)  # the undecided ones
        done, size = 0, 4
        while blocks.size:
            lo = starts[blocks] + done
            counts = np.minimum(ends[blocks] - lo, size)
            total = int(counts.sum())
            offsets = np.cumsum(counts)
            at = np.repeat(lo - offsets + counts, counts) + np.arange(total)  # positions in ``order``
            p = probability(order[at])
            passing = np.flatnonzero(p >= threshold)
            owner = np.repeat(np.arange(blocks.size), counts)[passing]  # the batch's block of each
            first = np.concatenate(([True], owner[1:] != owner[:-1])) if passing.size else passing.astype(bool)
            for i, j in zip(passing[first].tolist(), owner[first].tolist()):
                b, seg_end = int(blocks[j]), int(offsets[j])
                pos = int(at[i])  # the first likely pose; then the poses at its capture time
                tied = int(np.searchsorted(times[pos:ends[b]], times[pos], side="right"))
                if tied > seg_end - i:  # the batch ended inside the tie
                    group = np.concatenate((p[i:seg_end], probability(order[pos + seg_end - i:pos + tied])))
                else:
                    group = p[i:i + tied]
                best = int(np.argmax(group))  # the likeliest; ties: the first (the order is stable)
                picks[b] = (int(order[pos + best]), float(group[best]))
            decided = np.zeros(blocks.size, dtype=bool)
            decided[owner] = True
            blocks = blocks[~decided & (ends[blocks] > lo + counts)]
            done, size = done + size, size * 4
        return [picks[b] for b in sorted(picks)]

    def _best_within_slack(self, picks: list[tuple[int, float]], fast: np.ndarray, ti: np.ndarray, q: np.ndarray,
                           t_cap: np.ndarray, d2: np.ndarray, beta_deg: np.ndarray, speed: np.ndarray,
                           cov: tuple[np.ndarray, np.ndarray, np.ndarray], threshold: float) -> list[tuple[int, float]]:
        """``throughput`` with ``slack_s``: the pose of each picked target that is ``fast`` (by target
        index) becomes its highest-quality pose at least ``threshold`` likely whose capture is at most
        ``slack_s`` after its earliest likely one (ties: the earliest, then the likelier); the others
        keep their pick. ``picks``: (pose, probability) ascending by target."""
        first = np.array([j for j, _ in picks])
        redo = first[fast[ti[first]]]
        if redo.size == 0:
            return picks
        earliest = np.full(int(ti.max()) + 1, -np.inf)
        earliest[ti[redo]] = t_cap[redo]
        k = np.flatnonzero(t_cap <= earliest[ti] + self.slack_s)  # the fast targets' windows only
        p = self.success_probability(d2[k], beta_deg[k], speed[k], np.minimum(t_cap[k], self.horizon_s),
                                     tuple(c[ti[k]] for c in cov))
        likely = p >= threshold  # their earliest likely pose is among them
        k, p = k[likely], p[likely]
        order = np.lexsort((-p, t_cap[k], -q[k], ti[k]))
        ranked = ti[k][order]
        best = order[np.concatenate(([True], ranked[1:] != ranked[:-1]))]
        better = dict(zip(ti[k[best]].tolist(), zip(k[best].tolist(), p[best].tolist())))
        return [better.get(int(ti[j]), (j, pj)) for j, pj in picks]

    def best_poses(self, now: float, camera: tuple[float, float, float, float, float], mapping: MappingEngine,
                   tx: np.ndarray, ty: np.ndarray, tvx: np.ndarray, tvy: np.ndarray,
                   cov: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
                   p_min: float | None = None) -> list[PoseChoice]:
        """Best pose per target with Q > q_min, targets given by their position at ``now``.

        ``camera``: (x, y, vx, vy, orientation) of the camera now; ``mapping``: its candidate
        points and drive model; ``tx, ty, tvx, tvy``: targets' predicted positions at ``now``
        and velocities (m/s); ``cov``: their Kalman covariance blocks at ``now``, to plan for the
        uncertainty (``p_min`` instead of ``success_probability`` as the least probability).
        """
        (cx, cy), radius = mapping.center, mapping.actuation_radius
        speed = np.hypot(tvx, tvy)
        if tx.size == 1:
            # One target (a replan, or one in reach): the same arithmetic in Python floats, and
            # its values broadcast as scalars below — element by element the same operations.
            x0, y0, vx, vy, v = tx.item(), ty.item(), tvx.item(), tvy.item(), speed.item()
            moving = v > 0
            u_x, u_y = (vx / v, vy / v) if moving else (0.0, 0.0)
            to_cx, to_cy = cx - x0, cy - y0
            if not (moving and abs(u_x * to_cy - u_y * to_cx) <= radius and u_x * to_cx + u_y * to_cy >= -radius):
                return []
            keep = _ONLY_FIRST
            ux, uy = np.array([u_x]), np.array([u_y])
        else:
            moving = speed > 0
            safe_speed = np.where(moving, speed, 1.0)
            ux = np.where(moving, tvx / safe_speed, 0.0)
            uy = np.where(moving, tvy / safe_speed, 0.0)
            # A target whose path misses A_r, or has left it behind, has no pose: skip it early.
            to_cx, to_cy = cx - tx, cy - ty
            passes = moving & (np.abs(ux * to_cy - uy * to_cx) <= radius) & (ux * to_cx + uy * to_cy >= -radius)
            keep = np.flatnonzero(passes)
            if keep.size == 0:
                return []
        px, py = mapping.px, mapping.py
        ti, pj = corridor_points(mapping, tx, ty, ux, uy, keep, self.corridor)
        if ti.size == 0:
            return []
        drive = mapping.drive_times(camera[0], camera[1], camera[2], camera[3], pj)
        orientation_deg = camera[4]
        cam_x, cam_y = px[pj], py[pj]
        t_cap = drive
        if tx.size != 1:
            vx, vy = tvx[ti], tvy[ti]
            x0, y0 = tx[ti], ty[ti]
        # The head must also have turned to face the target (one refinement: the turn is short).
        for _ in range(2):
            fx, fy = x0 + vx * t_cap, y0 + vy * t_cap
            facing = bearing_deg(cam_x, cam_y, fx, fy)
            t_cap = np.maximum(drive, pan_time(orientation_deg, facing, self.pan_rate))
        fx, fy = x0 + vx * t_cap, y0 + vy * t_cap
        d2 = (fx - cam_x) ** 2 + (fy - cam_y) ** 2
        beta = view_angle_deg(fx, fy, vx, vy, cam_x, cam_y)
        q = np.exp(self.c1 * zoomed_distance2(d2, self.zoom) + self.c2 * beta * beta)
        in_range = (fx - cx) ** 2 + (fy - cy) ** 2 <= radius**2
        ok = in_range & (q > self.q_min)
        if not ok.any():
            return []
        ti, q, cam_x, cam_y, t_cap, d2 = ti[ok], q[ok], cam_x[ok], cam_y[ok], t_cap[ok], d2[ok]
        if cov is not None and self.value == "throughput":
            threshold = self.p_min if p_min is None else p_min
            picks = self._earliest_likely(ti, t_cap, d2, beta[ok], speed[ti], cov, threshold)
            if not picks:
                return []
            if self.slack_s > 0:
                fast = speed > FAST_SPEED_RATIO * mapping.v_max
                picks = self._best_within_slack(picks, fast, ti, q, t_cap, d2, beta[ok], speed[ti], cov, threshold)
            k = np.array([k for k, _ in picks])  # the picked poses' facing and zoom only
            facing, zoom = bearing_deg(cam_x[k], cam_y[k], fx[ok][k], fy[ok][k]), planned_zoom(np.sqrt(d2[k]), self.zoom)
            return [
                PoseChoice(int(ti[j]), float(q[j]), float(cam_x[j]), float(cam_y[j]), float(f),
                           now + float(t_cap[j]), p, float(z))
                for (j, p), f, z in zip(picks, facing, zoom)
            ]
        facing = bearing_deg(cam_x, cam_y, fx[ok], fy[ok])
        if cov is None:
            prob = np.ones(q.size)
        else:
            prob = self.success_probability(d2, beta[ok], speed[ti],
                                            np.minimum(t_cap, self.horizon_s), tuple(c[ti] for c in cov))
            likely = prob >= (self.p_min if p_min is None else p_min)
            if not likely.any():
                return []
            ti, q, cam_x, cam_y, t_cap, facing, prob, d2 = (a[likely] for a in (ti, q, cam_x, cam_y, t_cap, facing,
                                                                                prob, d2))
        zoom = planned_zoom(np.sqrt(d2), self.zoom)
        fast = speed[ti] > FAST_SPEED_RATIO * mapping.v_max if self.slack_s > 0 else None
        if self.value == "throughput" and fast is not None and fast.any():
            # a fast target: the best quality at most slack_s after its earliest capture (ties: the
            # earliest, the likelier); the others as below
            earliest = np.full(int(ti.max()) + 1, np.inf)
            np.minimum.at(earliest, ti, t_cap)
            key = np.where(fast, np.where(t_cap <= earliest[ti] + self.slack_s, -q, np.inf), 0.0)
            order = np.lexsort((-prob, t_cap, key, ti))
        elif self.value == "throughput":
            order = np.lexsort((-prob, t_cap, ti))  # the earliest likely capture (ties: the likelier)
        else:
            order = np.lexsort((t_cap, -q, ti))  # the highest quality (ties: the earliest capture)
        ranked = ti[order]
        first = order[np.concatenate(([True], ranked[1:] != ranked[:-1]))]
        return [
            PoseChoice(int(ti[k]), float(q[k]), float(cam_x[k]), float(cam_y[k]), float(facing[k]),
                       now + float(t_cap[k]), float(prob[k]), float(zoom[k]))
            for k in first
        ]


WAIT_SHARE = 0.6
"""An idle camera waits this share of the distance limit D ahead of a target's entry into A_r
(Q = q_min^0.36 ≈ 0.90 head-on for the defaults, with room for the prediction's error)."""


def entry_pose(center: tuple[float, float], radius: float, distance_limit: float,
                 x: float, y: float, vx: float, vy: float) -> tuple[float, float, float, float] | None:
    """Where an idle camera waits for a target now at (x, y) moving at (vx, vy) that has not yet
    entered the actuation range (center, radius): on its predicted path, ``WAIT_SHARE``·D past
    the entry point (at most half the chord), facing the target — head-on (β = 0), captured
    as it enters. Returns (x, y, orientation°, seconds to the entry), or None when the target
    is inside already, moving away or passing by."""
    speed2 = vx * vx + vy * vy
    dx, dy = x - center[0], y - center[1]
    c = dx * dx + dy * dy - radius * radius
    b = dx * vx + dy * vy
    if speed2 == 0.0 or c <= 0.0 or b >= 0.0:
        return None
    disc = b * b - speed2 * c
    if disc <= 0.0:
        return None
    speed = math.sqrt(speed2)
    t_in = (-b - math.sqrt(disc)) / speed2
    ux, uy = vx / speed, vy / speed
    ahead = min(WAIT_SHARE * distance_limit, math.sqrt(disc) / speed)  # the chord is 2·√disc/|v|
    ex, ey = x + vx * t_in, y + vy * t_in
    return ex + ux * ahead, ey + uy * ahead, math.degrees(math.atan2(-uy, -ux)), t_in
