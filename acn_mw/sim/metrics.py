"""The evaluation of a run: the report of DESIGN.md §8 (thesis §6.1).

Counted targets became salient after the warm-up and left the area before the end. A capture
counts when its image processing finished; it is successful when the plant's ground-truth
judgement at the capture instant said so. Load is each camera's fraction of the counted span
spent outside IDLE, averaged over cameras; both runners (``acn sim`` and ``acn world``) tell
it from the camera's drive commands, which mark every DRofACN transition out of IDLE and back
(Alg. 4–6): a ``MoveTo`` leaves IDLE, a ``Stop`` or the end of image processing returns to it.
"""

from __future__ import annotations

from collections import defaultdict

import numpy as np

from acn_mw.config.scenario import ScenarioConfig
from acn_mw.sim.plant import Judgement
from acn_mw.sim.targets import TargetPopulation

REPORT_KEYS = (
    "targets", "observed", "tar", "captures_per_target", "duplicate_captures",
    "detection_time_mean_s", "detection_time_std_s", "load", "imaging_quality_mean",
    "sim_seconds", "wall_seconds", "scenario",
)


class Metrics:
    def __init__(self, scenario: ScenarioConfig, targets: TargetPopulation, cameras: int):
        self.scenario = scenario
        self.targets = targets
        self.t0, self.t1 = scenario.warmup_s, scenario.duration_s
        self.successes: dict[int, list[tuple[float, float]]] = defaultdict(list)  # id → [(done, q)]
        self.captures = 0
        self.failed_captures = 0
        self._busy_since: list[float | None] = [None] * cameras
        self._ended: list[tuple[float, float] | None] = [None] * cameras  # the last busy span, not yet counted
        self._busy = np.zeros(cameras)

    def capture_done(self, camera: int, judgement: Judgement, done: float) -> None:
        self.captures += 1
        if judgement.success:
            self.successes[judgement.target_id].append((done, judgement.quality))
        else:
            self.failed_captures += 1

    def state_changed(self, camera: int, t: float, busy: bool) -> None:
        """Camera ``camera`` leaves IDLE (``busy``) or returns to it at ``t``; repeats are no-ops, and
        an IDLE of no duration (a new task at the instant the last one ended) is no gap: a busy
        span is counted once it is followed by a real IDLE (or the run ends)."""
        since, ended = self._busy_since[camera], self._ended[camera]
        if busy and since is None:
            if ended is not None and ended[1] == t:
                self._busy_since[camera] = ended[0]  # the same busy span goes on
            else:
                if ended is not None:
                    self._add_busy(camera, *ended)
                self._busy_since[camera] = t
            self._ended[camera] = None
        elif not busy and since is not None:
            self._ended[camera] = (since, t)
            self._busy_since[camera] = None

    def _add_busy(self, camera: int, a: float, b: float) -> None:
        lo, hi = max(a, self.t0), min(b, self.t1)
        if hi > lo:
            self._busy[camera] += hi - lo

    def so_far(self, t: float) -> dict:
        """The run as of scenario time ``t``, for a live display: every capture finished so far
        (the warm-up's too), the targets that became salient after the warm-up (seen), and the
        TAR among those of them that have left the area — the report's ``tar`` once the run ends."""
        tg = self.targets
        seen = (tg.salient >= self.t0) & (tg.salient <= t)
        left = np.flatnonzero(seen & (tg.exit <= t))
        observed = sum(1 for i in left if self.successes.get(int(i)))
        return {"captures": self.captures, "failed_captures": self.failed_captures,
                "targets_seen": int(seen.sum()), "targets_left": int(left.size), "observed_left": observed,
                "tar": observed / left.size if left.size else None,
                "duplicate_captures": sum(1 for i in np.flatnonzero(seen) if len(self.successes.get(int(i), ())) > 1)}

    def report(self, wall_seconds: float) -> dict:
        for camera, (since, ended) in enumerate(zip(self._busy_since, self._ended)):
            if ended is not None:
                self._add_busy(camera, *ended)
            if since is not None:
                self._add_busy(camera, since, self.t1)
        tg = self.targets
        counted = np.flatnonzero((tg.salient >= self.t0) & (tg.exit <= self.t1))
        observed = [int(i) for i in counted if self.successes.get(int(i))]
        captures = sum(len(self.successes[i]) for i in observed)
        detection = np.array([min(done for done, _ in self.successes[i]) - tg.salient[i] for i in observed])
        qualities = [q for i in observed for _, q in self.successes[i]]
        n = int(counted.size)
        return {
            "targets": n,
            "observed": len(observed),
            "tar": len(observed) / n if n else 0.0,
            "captures_per_target": captures / len(observed) if observed else 0.0,
            "duplicate_captures": sum(1 for i in observed if len(self.successes[i]) > 1),
            "detection_time_mean_s": float(detection.mean()) if detection.size else 0.0,
            "detection_time_std_s": float(detection.std()) if detection.size else 0.0,
            "load": float(self._busy.mean() / (self.t1 - self.t0)) if self.t1 > self.t0 else 0.0,
            "imaging_quality_mean": float(np.mean(qualities)) if qualities else 0.0,
            "sim_seconds": self.t1,
            "wall_seconds": wall_seconds,
            "scenario": self.scenario.model_dump(mode="json"),
        }
