"""The bounds of target acquisition: a clairvoyant planner and the reachability bound (issue 12).

Both know every trajectory of the run in advance — what no camera network can — and so
bracket the optimum that DRofACN is measured against:

- :class:`ClairvoyantPlanner` (``acn sim --policy oracle``) is a centralized greedy planner:
  whenever a camera is free it takes, among the targets nobody has yet, the one it can capture
  soonest, and drives there with the same drive (v_max, acceleration, pan rate; the plant's
  :class:`~acn_mw.layer0_sensing.motion.Trajectory`), keeping to its actuation range; it may
  arrive early and wait. Every capture is judged by the plant's ground truth
  (:func:`~acn_mw.sim.plant.judge_capture`) and counted by the same
  :class:`~acn_mw.sim.metrics.Metrics`, so its report is that of ``acn sim``. Being a
  schedule that is actually carried out, its TAR is **achievable**: a lower bound of the best
  any policy could do with these cameras.
- :func:`reachability_bound` is an **upper** bound: the targets that some camera could capture
  at all — at an instant after the target's first request (no policy learns of it sooner), from
  a pose in its actuation range with Q above q_min and the target in view — if that camera were
  free and already standing there. No contention, no travel: what no policy can capture is
  outside it.

A target is captured only from the first perceiver sampling instant after it became salient (a
ToI, §6.2.1) — no policy can learn of it sooner — and before it leaves the area.
"""

from __future__ import annotations

import heapq
import time
from collections.abc import Callable

import numpy as np

from acn_mw.config.grid import grid_centers, node_config
from acn_mw.config.scenario import ScenarioConfig
from acn_mw.layer0_sensing.motion import Trajectory, pan_time, travel_times
from acn_mw.layer2_positioning.geometry import bearing_deg
from acn_mw.layer2_positioning.quality import quality_of_view
from acn_mw.sim.metrics import Metrics
from acn_mw.sim.plant import CameraOptics, judge_capture
from acn_mw.sim.seeds import streams
from acn_mw.sim.targets import TargetPopulation

STEP_S = 0.25
"""The time grid on which capture instants are searched, s."""
HORIZON_S = 20.0
"""How far ahead a free camera looks for its next capture, s."""
RETRY_S = 0.5
"""A camera with nothing to capture looks again this much later, s."""
AHEAD_M = np.arange(0.5, 8.0, 0.5)
"""Distances ahead of a target at which candidate poses lie, m (up to d_max = 7.9 m)."""
ASIDE_M = np.array([-0.8, -0.4, 0.0, 0.4, 0.8])
"""Sideways offsets of the candidate poses from the target's path, m (within the quality corridor)."""


def _offsets(depth_m: float) -> tuple[np.ndarray, np.ndarray]:
    ahead = AHEAD_M[AHEAD_M < depth_m]
    a, b = np.meshgrid(ahead, ASIDE_M)
    return a.ravel(), b.ravel()


def first_request_times(scenario: ScenarioConfig, targets: TargetPopulation) -> np.ndarray:
    """The first perceiver sampling instant at or after each target became salient."""
    period = 1.0 / scenario.perceiver_rate_hz
    return np.ceil(targets.salient / period - 1e-9) * period


class ClairvoyantPlanner:
    """``--policy oracle``: the greedy clairvoyant schedule of every camera of the grid."""

    def __init__(self, scenario: ScenarioConfig):
        self.scenario = scenario
        rng = streams(scenario.seed)
        self.targets = TargetPopulation.generate(scenario, rng.targets)
        n = scenario.cameras
        self.configs = [node_config(scenario, k) for k in range(n)]
        self.optics = [CameraOptics.of(cfg) for cfg in self.configs]
        self.centers = grid_centers(scenario.grid, scenario.area_m)
        self.radius = scenario.actuation_radius_m
        act = self.configs[0].actuation
        self.v_max, self.accel, self.pan_rate = act.v_max_m_s, act.acceleration_m_s2, act.pan_rate_deg_s
        self.mobile = act.kind == "mobile"
        self.drives = [Trajectory(float(x), float(y), 0.0, self.v_max, self.accel, self.pan_rate, self.mobile)
                       for x, y in self.centers]
        self.observation_s = scenario.timers.observation_s
        self.metrics = Metrics(scenario, self.targets, n)
        self.taken = np.zeros(len(self.targets), dtype=bool)
        self.first_request = first_request_times(scenario, self.targets)
        optics = self.optics[0]
        self.ahead, self.aside = _offsets(optics.depth_m)
        self.planned = 0

    # --- one camera's next capture -------------------------------------------------------

    def _plan(self, k: int, now: float) -> tuple[int, float, float, float, float] | None:
        """The capture camera ``k``, free at ``now``, can make soonest: (target, t, x, y, facing)."""
        tg, optics = self.targets, self.optics[k]
        cx, cy = self.centers[k]
        ids = tg.active(now)
        ids = ids[~self.taken[ids] & (self.first_request[ids] <= now + HORIZON_S)]
        if ids.size == 0:
            return None
        x, y, _, _ = tg.state(ids, now)
        reach = self.radius + optics.depth_m + tg.speed[ids] * HORIZON_S
        ids = ids[(x - cx) ** 2 + (y - cy) ** 2 <= reach * reach]
        if ids.size == 0:
            return None
        times = now + STEP_S * np.arange(1, int(HORIZON_S / STEP_S) + 1)
        ti, tt = np.repeat(ids, times.size), np.tile(times, ids.size)
        alive = (tt >= self.first_request[ti]) & (tt < tg.exit[ti])
        ti, tt = ti[alive], tt[alive]
        if ti.size == 0:
            return None
        px, py, vx, vy = tg.state(ti, tt)
        speed = np.maximum(np.hypot(vx, vy), 1e-9)
        ux, uy = vx / speed, vy / speed
        # Candidate poses: ahead of the target on its path, within the quality corridor.
        qx = px[:, None] + ux[:, None] * self.ahead[None, :] - uy[:, None] * self.aside[None, :]
        qy = py[:, None] + uy[:, None] * self.ahead[None, :] + ux[:, None] * self.aside[None, :]
        inside = (qx - cx) ** 2 + (qy - cy) ** 2 <= self.radius**2
        rows, cols = np.nonzero(inside)
        if rows.size == 0:
            return None
        qx, qy = qx[rows, cols], qy[rows, cols]
        tx, ty, tvx, tvy, t_cap, tid = px[rows], py[rows], vx[rows], vy[rows], tt[rows], ti[rows]
        q = quality_of_view(qx, qy, tx, ty, tvx, tvy, optics.c1, optics.c2)
        good = q > optics.q_min * (1 + 1e-6)
        if not good.any():
            return None
        qx, qy, tx, ty, t_cap, tid = qx[good], qy[good], tx[good], ty[good], t_cap[good], tid[good]
        drive = self.drives[k]
        x0, y0, vx0, vy0 = drive.position(now)
        facing = bearing_deg(qx, qy, tx, ty)
        if self.mobile:
            dx, dy = qx - x0, qy - y0
            dist = np.hypot(dx, dy)
            v_along = np.where(dist > 0, (vx0 * dx + vy0 * dy) / np.maximum(dist, 1e-12), 0.0)
            ready = travel_times(dist, v_along, self.v_max, self.accel)
        else:
            ready = np.where(np.hypot(qx - x0, qy - y0) < 1e-6, 0.0, np.inf)
        ready = np.maximum(ready, pan_time(drive.orientation(now), facing, self.pan_rate))
        feasible = now + ready <= t_cap + 1e-9
        if not feasible.any():
            return None
        order = np.flatnonzero(feasible)
        best = order[np.lexsort((ready[order], t_cap[order]))[0]]  # the soonest capture, then the shortest drive
        return int(tid[best]), float(t_cap[best]), float(qx[best]), float(qy[best]), float(facing[best])

    # --- running ---------------------------------------------------------------------------

    def run(self, on_progress: Callable[[float], None] | None = None) -> dict:
        started = time.perf_counter()
        end = self.scenario.duration_s
        free = [(0.0, k) for k in range(len(self.drives))]
        heapq.heapify(free)
        next_report = 1.0
        while free:
            now, k = heapq.heappop(free)
            if now > end:
                break
            if on_progress is not None and now >= next_report:
                on_progress(now)
                next_report = now + 1.0
            plan = self._plan(k, now)
            if plan is None:
                heapq.heappush(free, (now + RETRY_S, k))
                continue
            tid, t_cap, x, y, facing = plan
            self.taken[tid] = True
            self.planned += 1
            drive = self.drives[k]
            drive.move_to(now, x, y, facing)
            self.metrics.state_changed(k, now, True)
            cx, cy, _, _ = drive.position(t_cap)
            judgement = judge_capture(self.optics[k], self.targets, tid, t_cap, cx, cy, drive.orientation(t_cap))
            done = t_cap + self.observation_s
            if done <= end:
                self.metrics.capture_done(k, judgement, done)
            self.metrics.state_changed(k, done, False)
            heapq.heappush(free, (done, k))
        return self.metrics.report(time.perf_counter() - started)


def reachability_bound(scenario: ScenarioConfig, in_range: bool = False) -> dict:
    """The share of counted targets some camera could capture at all (see the module's doc).

    ``in_range`` adds Alg. 3's rule that the target be inside the camera's actuation range at
    the capture. Returns the bound and, per counted target, whether it is reachable."""
    rng = streams(scenario.seed)
    tg = TargetPopulation.generate(scenario, rng.targets)
    cfg = node_config(scenario, 0)
    optics = CameraOptics.of(cfg)
    centers = grid_centers(scenario.grid, scenario.area_m)
    radius = scenario.actuation_radius_m
    ahead, aside = _offsets(optics.depth_m)
    first = first_request_times(scenario, tg)
    counted = np.flatnonzero((tg.salient >= scenario.warmup_s) & (tg.exit <= scenario.duration_s))
    reachable = np.zeros(counted.size, dtype=bool)
    cell = scenario.area_m / scenario.grid
    for n, i in enumerate(counted.tolist()):
        ts = np.arange(first[i], tg.exit[i], STEP_S)
        if ts.size == 0:
            continue
        x, y, vx, vy = tg.state(np.full(ts.size, i), ts)
        speed = np.maximum(np.hypot(vx, vy), 1e-9)
        ux, uy = vx / speed, vy / speed
        qx = (x[:, None] + ux[:, None] * ahead - uy[:, None] * aside).ravel()
        qy = (y[:, None] + uy[:, None] * ahead + ux[:, None] * aside).ravel()
        tx, ty = np.repeat(x, ahead.size), np.repeat(y, ahead.size)
        tvx, tvy = np.repeat(vx, ahead.size), np.repeat(vy, ahead.size)
        good = quality_of_view(qx, qy, tx, ty, tvx, tvy, optics.c1, optics.c2) > optics.q_min * (1 + 1e-6)
        if not good.any():
            continue
        qx, qy, tx, ty = qx[good], qy[good], tx[good], ty[good]
        # A camera's actuation disc is inscribed in its grid cell: only the cell's camera can stand there.
        gi = np.clip((qx // cell).astype(int), 0, scenario.grid - 1)
        gj = np.clip((qy // cell).astype(int), 0, scenario.grid - 1)
        c = centers[gj * scenario.grid + gi]
        ok = (qx - c[:, 0]) ** 2 + (qy - c[:, 1]) ** 2 <= radius * radius
        if in_range:
            ok &= (tx - c[:, 0]) ** 2 + (ty - c[:, 1]) ** 2 <= radius * radius
        reachable[n] = bool(ok.any())
    return {"bound": float(reachable.mean()) if counted.size else 0.0, "targets": int(counted.size),
            "reachable": int(reachable.sum()), "counted_ids": counted, "reachable_mask": reachable}


def simulate_oracle(scenario: ScenarioConfig, on_progress: Callable[[float], None] | None = None) -> dict:
    """Run the clairvoyant planner on ``scenario``: the report of DESIGN.md §8."""
    return ClairvoyantPlanner(scenario).run(on_progress)
