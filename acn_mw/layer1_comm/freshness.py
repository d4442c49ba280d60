"""Freshness of camera TIMs: a replayed or reordered TIM is stale (issue 14, beyond the thesis), sans-IO.

A TIM carries ``t_occ``, the instant its information is of (thesis §4.2.3). A camera's claim
(``scheduled = 1``) and its later release (``scheduled = 0``) of one target may carry the same
``t_occ`` when no new request came in between, so a copy of the claim put again after the
release — a replay, or the claim overtaken by its release on a delayed link — would look
valid and take the target again, for a camera that no longer wants it. The rule:

- **sending**: a camera's TIMs about one target carry strictly increasing ``t_occ``
  (:meth:`Freshness.stamp` moves one that would not by 1 ms past the last one sent — 1 ms of a
  walker's path, far below the wire's mm and the perceivers' error — and gives it that last
  one's position and velocity, so a TIM built earlier and sent later never tells an older
  position under a newer ``t_occ``; the camera core first brings such a TIM up to its target
  cache's newest state);
- **receiving**: a TIM from sender ``s`` about target ``i`` whose ``t_occ`` is not later than the
  last one heard from ``s`` about ``i`` is stale (:meth:`Freshness.fresh`) and dropped.

``t_occ`` is ms since midnight (DESIGN.md §6), so "later" is modulo a day: up to half a day
ahead. A pair not heard of for ``memory_s`` is forgotten (memory stays bounded), so a replay
older than that passes this rule; the target cache's own rules (a target observed, a
tombstone) still hold then.
"""

from __future__ import annotations

from dataclasses import replace

from acn_mw.layer1_comm.wire import MS_PER_DAY, TIM

HALF_DAY_MS = MS_PER_DAY // 2


def later(a_ms: int, b_ms: int) -> bool:
    """Whether wire time ``a_ms`` is after ``b_ms`` (both ms since midnight; up to half a day ahead)."""
    return 0 < (a_ms - b_ms) % MS_PER_DAY < HALF_DAY_MS


class Freshness:
    """Last ``t_occ`` per (sender, target) heard and per target sent; see the module's rule."""

    def __init__(self, memory_s: float):
        self.memory_s = memory_s
        self._heard: dict[int, tuple[int, float]] = {}  # sender · 2³² + target → (t_occ_ms, when)
        self._sent: dict[int, tuple[TIM, float]] = {}  # target → (the last TIM sent, when)
        self._forget_at = memory_s

    def fresh(self, now: float, sender: int, tim: TIM) -> bool:
        """Whether ``tim`` from ``sender`` is newer than every TIM heard from it about that
        target; a fresh one becomes the newest."""
        key = (sender << 32) + tim.target_id  # one int, not a pair (issue 17: 400,000 keys at 16×16)
        last = self._heard.get(key)
        if last is not None and not later(tim.t_occ_ms, last[0]):
            return False
        self._heard[key] = (tim.t_occ_ms, now)
        self._forget(now)
        return True

    def stamp(self, now: float, tim: TIM) -> TIM:
        """``tim`` as sent: if it is not newer than the last one sent about that target, with that
        one's state 1 ms on (its own camera, observed and scheduled)."""
        last = self._sent.get(tim.target_id)
        if last is not None and not later(tim.t_occ_ms, last[0].t_occ_ms):
            told = last[0]
            tim = replace(tim, x_mm=told.x_mm, y_mm=told.y_mm, vx_mm_s=told.vx_mm_s, vy_mm_s=told.vy_mm_s,
                          t_occ_ms=(told.t_occ_ms + 1) % MS_PER_DAY)
        self._sent[tim.target_id] = (tim, now)
        return tim

    def _forget(self, now: float) -> None:
        if now < self._forget_at:
            return
        self._forget_at = now + self.memory_s / 2
        horizon = now - self.memory_s
        self._heard = {k: v for k, v in self._heard.items() if v[1] >= horizon}
        self._sent = {k: v for k, v in self._sent.items() if v[1] >= horizon}
