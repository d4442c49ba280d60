"""Takeover of a gone camera's targets (issue 14, beyond the thesis), sans-IO.

When a camera goes (its liveliness token withdrawn, or its heartbeat's time to live over) its
neighbours release the targets it had scheduled (:meth:`TargetCache.release_camera`). DRofACN
alone would leave such a target free until it walks close enough to some camera for a pose
reached *just in time* (Alg. 3 l. 10–17: the capture is at the camera's arrival) — on the
thesis's grid, where the actuation discs only touch, that is seconds away. Instead, the camera
that will have the target first claims it at once and waits for it:

- every camera that hears of the release ranks the cameras it knows whose actuation disc the
  target's predicted straight path still enters — itself and its neighbours, by their centers
  of movement and radii from their heartbeats — by the predicted time of entry (ties: the
  lower id, as Alg. 2 l. 17 settles ties);
- the camera ranked ``r`` claims the target, if it is IDLE and nobody has claimed it
  meanwhile, ``r`` scheduling periods after the release: the first-ranked at once, the next
  one a period later in case the first is busy (its claim would have been heard by then);
- a claim is a TIM ``scheduled = 1`` as Alg. 3 l. 24 sends, and a drive to a *waiting pose*:
  the pose manager's best pose for the target as predicted at its entry (or later, up to its
  exit), reached early; there the camera waits, and once a pose is found just in time
  (the ordinary Alg. 3 l. 10–17 evaluation) it goes on exactly as DRofACN does. A claim whose
  target's predicted path no longer enters the disc is released.

A camera ranked first that is busy — on its way to a capture, or capturing — claims the
target at once too when the target will enter its disc only after its current task is done
(the capture's predicted end): it *queues* it, says so with the same TIM ``scheduled = 1``,
finishes its task, then drives to the waiting pose as above. Before, it claimed only once idle —
seconds after the release while nobody else would take the target (issue 14: the slow
takeovers of the 6×6 kill runs were such). A queued target another camera wins, or one
observed meanwhile, is dropped; one whose path no longer enters the disc is released.

A camera that knew the target but whose disc its path misses tells the cameras around that it
is released (a TIM ``scheduled = 0`` naming the gone camera): the camera the target will reach
may never have heard of it — it was far from its perceiver — and would take it only when it
comes near (the slow freeze takeovers of the 6×6 runs, 11–18 s). A camera that hears such a
release for a camera it knows gone ranks itself as above.

When no waiting pose is found yet (the target's predicted entry is beyond the pose manager's
reach from here), the claim stands and the camera waits where it is: the ordinary evaluation
runs every scheduling period and drives it once a pose is found just in time.

Two cameras that both claim (each ranked first among the cameras it knows) are settled by
Alg. 2's rule: the lower id keeps it, the other yields.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from acn_mw.layer2_positioning.mapping_engine import MappingEngine
from acn_mw.layer2_positioning.pose_manager import PoseChoice, PoseManager
from acn_mw.layer3_coordination.target_cache import TargetRecord, disc_crossing

WAIT_STEP_S = 0.5
"""Spacing of the instants, from the predicted entry to the exit, at which a waiting pose is sought."""
MAX_WAIT_STEPS = 40
"""At most this many instants are tried (20 s of the target's path at 0.5 s)."""


@dataclass(frozen=True, slots=True)
class Disc:
    """A camera's actuation range: its center of movement and radius, m."""

    camera_id: int
    x: float
    y: float
    radius: float


@dataclass(slots=True)
class Offer:
    """A released target this camera may claim: from ``claim_at`` (local s) on, if still free;
    ``alone``: no other live camera's disc is on its path."""

    target_id: int
    claim_at: float
    alone: bool = False


def crossing(rec: TargetRecord, now: float, disc: Disc) -> tuple[float, float] | None:
    """When the target's predicted straight path is inside ``disc``: (entry, exit), local s,
    entry not before ``now``; None if it never is (again)."""
    if not rec.has_velocity:
        return None
    if rec.vx == 0.0 and rec.vy == 0.0:
        x, y = rec.position_at(now)
        inside = (x - disc.x) ** 2 + (y - disc.y) ** 2 <= disc.radius * disc.radius
        return (now, math.inf) if inside else None
    window = disc_crossing(rec, (disc.x, disc.y), disc.radius)
    if window is None or window[1] < now:
        return None
    return max(window[0], now), window[1]


def rank(rec: TargetRecord, now: float, own: Disc, others: list[Disc]) -> int | None:
    """This camera's place among the cameras the target will reach (0: first), by predicted
    entry time, ties to the lower id; None if its path misses this camera's disc."""
    mine = crossing(rec, now, own)
    if mine is None:
        return None
    key = (mine[0], own.camera_id)
    ahead = 0
    for disc in others:
        if disc.camera_id == own.camera_id:
            continue
        theirs = crossing(rec, now, disc)
        if theirs is not None and (theirs[0], disc.camera_id) < key:
            ahead += 1
    return ahead


def waiting_pose(poses: PoseManager, mapping: MappingEngine, rec: TargetRecord, now: float,
                 camera: tuple[float, float, float, float, float], own: Disc) -> PoseChoice | None:
    """The pose the camera drives to at once and waits at: the pose manager's best pose for the
    target as predicted at the first instant from its entry into ``own`` that has one."""
    window = crossing(rec, now, own)
    if window is None:
        return None
    t_in, t_out = window
    t = t_in
    for _ in range(MAX_WAIT_STEPS):
        if t > t_out:
            break
        x, y = rec.position_at(t)
        choices = poses.best_poses(t, camera, mapping, np.array([x]), np.array([y]), np.array([rec.vx]),
                                   np.array([rec.vy]))
        if choices:
            return choices[0]
        t += WAIT_STEP_S
    return None


def holding_pose(poses: PoseManager, mapping: MappingEngine, rec: TargetRecord, now: float,
                 camera: tuple[float, float, float, float, float], own: Disc) -> PoseChoice:
    """The pose a claiming camera drives to: the waiting pose, or — none found yet — where it
    is now (it waits there for the ordinary evaluation to find a pose just in time)."""
    choice = waiting_pose(poses, mapping, rec, now, camera, own)
    if choice is not None:
        return choice
    return PoseChoice(0, 0.0, camera[0], camera[1], camera[4], now)
