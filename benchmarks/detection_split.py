"""Where DRofACN's detection time goes (issue 12 item 1): ``acn sim`` watched from outside.

For every counted, observed target the time from becoming salient to its first successful
capture's end is split into consecutive spans, from the simulator's own events (no core is
changed):

- ``heard``: salient → the second request any camera received (the velocity's; nothing can be
  scheduled before it);
- ``outside``: → the first instant (ground truth, 0.1 s steps) the target is inside some
  camera's actuation range, when that is later (and before the claim: a camera may claim a
  target about to enter);
- ``unclaimed``: → the first claim (TIM scheduled = 1) of the camera that captured it: waiting
  for a free camera or a reachable pose; sampled every 0.25 s, the time it lay unclaimed in the
  range of at least one IDLE camera (``unclaimed_idle_camera``: no pose found yet, or the
  scheduling period) or only in busy cameras' ranges (``unclaimed_all_busy``);
- ``drive``: → the capture instant (the camera's arrival at its pose);
- ``processing``: → the end of image processing (timers.observation_s).

It also counts the targets claimed by another camera first (handed over) and prints the mean
of each span, the mean detection time (the report's) and its share per span.

    python benchmarks/detection_split.py [acn sim flags] [--json OUT]
"""

from __future__ import annotations

import argparse
import json
import sys
from collections import defaultdict

import numpy as np

from acn_mw.commands.sim import add_arguments
from acn_mw.config.flags import scenario_from_args
from acn_mw.config.grid import grid_centers
from acn_mw.config.scenario import ScenarioConfig
from acn_mw.layer1_comm.channels import TIM_CAMERA
from acn_mw.layer1_comm.wire import TIM
from acn_mw.layer3_coordination.states import State
from acn_mw.sim.engine import BOOKKEEPING
from acn_mw.sim.simulation import Simulation

SPANS = ("heard", "outside", "unclaimed", "drive", "processing")
STEP_S = 0.25


class WatchedSimulation(Simulation):
    """The simulator, recording requests heard, claims sent and captures taken (true time)."""

    def __init__(self, scenario: ScenarioConfig):
        super().__init__(scenario)
        self.requests: dict[int, list[float]] = defaultdict(list)  # target → delivery instants (first two)
        self.claims: dict[int, dict[int, float]] = defaultdict(dict)  # target → camera → latest claim
        self.first_claim: dict[int, tuple[float, int]] = {}  # target → (instant, camera)
        self.capture_at: dict[tuple[int, int], float] = {}  # (camera, target) → capture instant
        self.captured_by: dict[int, tuple[int, float]] = {}  # target → (camera, end of processing)
        self.idle_wait: dict[int, float] = defaultdict(float)  # target → s unclaimed near an IDLE camera
        self.busy_wait: dict[int, float] = defaultdict(float)  # target → s unclaimed near busy cameras only
        self.loop.schedule(scenario.warmup_s, BOOKKEEPING, self._watch)

    def _watch(self) -> None:
        """Every STEP_S: each heard, unclaimed, uncaptured target inside some actuation range
        counts STEP_S of waiting near an IDLE camera, or near busy ones only."""
        t = self.loop.now
        ids = self.targets.salient_active(t)
        ids = np.array([i for i in ids.tolist() if len(self.requests.get(i, ())) == 2 and not self.claims.get(i)
                        and i not in self.captured_by], dtype=np.int64)
        if ids.size:
            x, y, _, _ = self.targets.state(ids, t)
            drofacn = [core.layer3.drofacn for core in self.cores]
            cx = np.array([d.mapping.center[0] for d in drofacn])
            cy = np.array([d.mapping.center[1] for d in drofacn])
            idle = np.array([d.state is State.IDLE for d in drofacn])
            inside = (x[:, None] - cx[None, :]) ** 2 + (y[:, None] - cy[None, :]) ** 2 <= self.scenario.actuation_radius_m ** 2
            for i, row in zip(ids.tolist(), inside):
                if (row & idle).any():
                    self.idle_wait[i] += STEP_S
                elif row.any():
                    self.busy_wait[i] += STEP_S
        if t + STEP_S <= self.scenario.duration_s:
            self.loop.schedule(t + STEP_S, BOOKKEEPING, self._watch)

    def _deliver_requests(self, k: int, perceiver: int, batch: list[bytes]) -> None:
        t = self.loop.now
        for data in batch:
            seen = self.requests[TIM.decode(data).target_id]
            if len(seen) < 2 and (not seen or seen[-1] < t):
                seen.append(t)
        super()._deliver_requests(k, perceiver, batch)

    def _transmit(self, k: int, action) -> None:
        if action.channel == TIM_CAMERA:
            tim = TIM.decode(action.data)
            if tim.scheduled and not tim.observed and tim.camera_id == k:
                claims = self.claims[tim.target_id]
                if k not in claims:
                    claims[k] = self.loop.now
                self.first_claim.setdefault(tim.target_id, (self.loop.now, k))
            elif not tim.scheduled and not tim.observed and tim.camera_id == k:
                self.claims[tim.target_id].pop(k, None)  # released: a later claim starts anew
        super()._transmit(k, action)

    def _capture(self, k: int, action) -> None:
        self.capture_at[(k, action.target_id)] = self.loop.now
        super()._capture(k, action)

    def _capture_done(self, k: int, action) -> None:
        judgement = self._pending[k]
        if judgement is not None and judgement.success:
            self.captured_by.setdefault(judgement.target_id, (k, self.loop.now))
        super()._capture_done(k, action)


def first_in_range(sim: Simulation, ids: np.ndarray, step: float = 0.1) -> np.ndarray:
    """The first instant after becoming salient each target is inside some actuation range."""
    sc = sim.scenario
    centers = np.asarray(grid_centers(sc.grid, sc.area_m))
    tg = sim.targets
    out = np.full(ids.size, np.nan)
    t = tg.salient[ids].copy()
    pending = np.ones(ids.size, bool)
    while pending.any():
        live = np.flatnonzero(pending)
        x, y, _, _ = tg.state(ids[live], t[live])
        d2 = (x[:, None] - centers[None, :, 0]) ** 2 + (y[:, None] - centers[None, :, 1]) ** 2
        inside = (d2 <= sc.actuation_radius_m ** 2).any(axis=1)
        out[live[inside]] = t[live[inside]]
        pending[live[inside]] = False
        later = live[~inside]
        t[later] += step
        pending[later[t[later] > tg.exit[ids[later]]]] = False
    return out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_arguments(parser)
    args = parser.parse_args()
    scenario = scenario_from_args(args, ScenarioConfig())
    sim = WatchedSimulation(scenario)
    report = sim.run()
    tg = sim.targets
    counted = np.flatnonzero((tg.salient >= scenario.warmup_s) & (tg.exit <= scenario.duration_s))
    observed = np.array([i for i in counted if int(i) in sim.captured_by], dtype=np.int64)
    missed = np.array([i for i in counted if int(i) not in sim.captured_by], dtype=np.int64)
    in_range = first_in_range(sim, observed)
    spans = {name: [] for name in SPANS}
    handed_over = 0
    for i, entered in zip(observed.tolist(), in_range.tolist()):
        camera, done = sim.captured_by[i]
        capture = sim.capture_at[(camera, i)]
        salient = float(tg.salient[i])
        heard = sim.requests[i][-1] if sim.requests[i] else salient
        claim = sim.claims[i].get(camera, capture)
        first = sim.first_claim.get(i, (claim, camera))
        handed_over += first[1] != camera
        entered = heard if entered != entered else min(max(heard, entered), claim)  # NaN: never inside
        marks = [salient, heard, entered, claim, capture, done]
        for name, a, b in zip(SPANS, marks, marks[1:]):
            spans[name].append(b - a)
    means = {name: float(np.mean(v)) if v else 0.0 for name, v in spans.items()}
    total = sum(means.values())
    out = {"tar": report["tar"], "targets": report["targets"], "observed": report["observed"],
           "duplicate_captures": report["duplicate_captures"],
           "detection_time_mean_s": report["detection_time_mean_s"], "spans_s": means,
           "spans_sum_s": total, "handed_over": handed_over,
           "unclaimed_idle_camera_s": float(np.mean([sim.idle_wait.get(i, 0.0) for i in observed.tolist()])),
           "unclaimed_all_busy_s": float(np.mean([sim.busy_wait.get(i, 0.0) for i in observed.tolist()])),
           "missed_unclaimed_idle_camera_s": float(np.mean([sim.idle_wait.get(i, 0.0) for i in missed.tolist()]))
           if missed.size else 0.0,
           "missed_unclaimed_all_busy_s": float(np.mean([sim.busy_wait.get(i, 0.0) for i in missed.tolist()]))
           if missed.size else 0.0,
           "unclaimed_p50_p90_s": [float(np.percentile(spans["unclaimed"], q)) for q in (50, 90)] if observed.size else [],
           "wall_seconds": report["wall_seconds"]}
    if args.json:
        with open(args.json, "w", encoding="utf-8") as f:
            json.dump(out, f, indent=1)
    print(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
