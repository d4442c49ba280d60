import heapq
import math

import numpy as np
import pytest

from acn_mw.layer3_coordination.target_cache import TargetCache, disc_crossing

from ..harness import request


def test_velocity_from_the_last_two_requests():
    cache = TargetCache(timeout_s=5.0)
    rec = cache.on_request(100.0, request(1, 0.0, 0.0, 100.0))
    assert not rec.has_velocity
    cache.on_request(101.0, request(1, 1.5, 0.0, 101.0))
    cache.on_request(101.0, request(1, 1.6, 0.0, 101.0))  # same instant from another perceiver: ignored
    assert rec.has_velocity and (rec.vx, rec.vy) == pytest.approx((1.5, 0.0))
    assert rec.position_at(103.0) == pytest.approx((4.5, 0.0))


def test_camera_tims_set_flags_and_lowest_id_wins():
    cache = TargetCache(timeout_s=5.0)
    cache.on_request(10.0, request(7, 0.0, 0.0, 10.0))
    rec = cache.on_camera_tim(10.1, request(7, 0.0, 0.0, 10.0, scheduled=1, camera_id=5))
    assert rec.scheduled and rec.camera_id == 5
    cache.on_camera_tim(10.1, request(7, 0.0, 0.0, 10.0, scheduled=1, camera_id=3))
    assert rec.camera_id == 3
    cache.on_camera_tim(10.2, request(7, 0.0, 0.0, 10.0, scheduled=0, camera_id=5))  # 5 releases: not the holder
    assert rec.scheduled and rec.camera_id == 3
    cache.on_camera_tim(10.3, request(7, 0.0, 0.0, 10.0, scheduled=0, camera_id=3))  # the holder releases
    assert not rec.scheduled
    cache.on_camera_tim(10.4, request(7, 0.0, 0.0, 10.0, observed=1, scheduled=1, camera_id=3))
    assert rec.observed
    cache.on_camera_tim(10.5, request(7, 0.0, 0.0, 10.0, scheduled=1, camera_id=1))
    assert rec.camera_id == 3  # observed is settled


def test_unknown_target_from_a_camera_is_added_with_its_estimate():
    cache = TargetCache(timeout_s=5.0)
    rec = cache.on_camera_tim(20.0, request(9, 5.0, 5.0, 19.5, observed=1, scheduled=1, camera_id=2, vx=1.5))
    assert rec.observed and rec.has_velocity and rec.position_at(20.5) == pytest.approx((6.5, 5.0))


def test_tombstone_keeps_an_observed_target_from_coming_back():
    cache = TargetCache(timeout_s=5.0)
    cache.on_request(0.0, request(4, 0.0, 0.0, 0.0))
    cache.on_request(1.0, request(4, 1.5, 0.0, 1.0))
    cache.delete(1.0, 4)
    assert 4 not in cache
    assert cache.on_request(2.0, request(4, 3.0, 0.0, 2.0)) is None
    assert 4 not in cache and cache.observed_record(4) is not None
    # Heard of no more and moving away from the camera: the tombstone goes too.
    assert cache.expire(20.0, center=(0.0, 0.0)) == []
    assert cache.observed_record(4) is None


def test_observed_knowledge_is_kept_while_the_target_approaches():
    cache = TargetCache(timeout_s=5.0, observed_memory_s=120.0)
    cache.on_camera_tim(0.0, request(3, -60.0, 0.0, 0.0, observed=1, scheduled=1, camera_id=1, vx=1.5))
    cache.on_request(0.0, request(8, -60.0, 0.0, 0.0))  # unobserved, never heard of again
    assert cache.expire(30.0, center=(0.0, 0.0)) == [8]
    assert 3 in cache  # still 15 m away and coming closer
    assert cache.expire(60.0, center=(0.0, 0.0)) == [3]  # it has passed the center: forgotten


def test_a_held_target_far_away_is_kept_while_it_approaches():
    """Takeover (issue 14): a target claimed ahead of time is unheard until it comes near."""
    cache = TargetCache(timeout_s=5.0, max_silence_s=30.0)
    for tid in (4, 5):
        cache.on_camera_tim(0.0, request(tid, -60.0, 0.0, 0.0, scheduled=1, camera_id=1, vx=1.5))
    assert cache.expire(10.0, center=(0.0, 0.0), held=(4,)) == [5]
    assert cache.expire(31.0, center=(0.0, 0.0), held=(4,)) == [4]  # beyond max_silence_s


def test_silent_target_inside_the_sensing_range_is_kept_for_lost_requests():
    cache = TargetCache(timeout_s=5.0, keep_radius=25.0, max_silence_s=30.0)
    cache.on_request(0.0, request(1, -20.0, 0.0, 0.0))
    cache.on_request(1.0, request(1, -18.5, 0.0, 1.0))  # walking +x through the center
    cache.on_request(1.0, request(2, -24.0, 0.0, 1.0))  # no velocity yet
    assert cache.expire(10.0, center=(0.0, 0.0)) == [2]
    assert cache.expire(20.0, center=(0.0, 0.0)) == []  # predicted at x = 10: still sensed
    assert cache.expire(31.5, center=(0.0, 0.0)) == [1]  # beyond max_silence_s


def test_a_neighbours_velocity_fills_in_for_our_missing_one():
    cache = TargetCache(timeout_s=5.0)
    rec = cache.on_request(10.0, request(2, 0.0, 0.0, 10.0))
    cache.on_camera_tim(10.5, request(2, 0.75, 0.0, 10.5, observed=1, scheduled=1, camera_id=4, vx=1.5))
    assert rec.has_velocity and rec.position_at(11.0) == pytest.approx((1.5, 0.0))


def test_a_target_forgotten_and_heard_again_is_not_taken_for_its_old_record():
    """Found by ``acn sweep localization`` (parabolic paths): an observed target's exit from A_r
    was in the heap under its record's version; the record expired before that exit, the
    target was heard again, and the new record's version — counted from 0 again — matched the
    old entry, which then named a record with no crossing at all."""
    cache = TargetCache(timeout_s=5.0, disc=((0.0, 0.0), 12.5))
    cache.on_request(0.0, request(4, 1.0, 0.0, 0.0))
    cache.on_request(1.0, request(4, 1.1, 0.0, 1.0))  # walking out of A_r at 0.1 m/s: exits at t = 115 s
    cache.on_camera_tim(1.5, request(4, 1.1, 0.0, 1.0, observed=1, scheduled=1, camera_id=2))
    assert cache.get(4).observed and cache.get(4).crossing[1] == pytest.approx(115.0)
    assert cache.expire(7.0, (0.0, 0.0)) == [4]  # silent, moving away: forgotten before its exit
    for t in (8.0, 9.0, 10.0):  # the same id heard again
        cache.on_request(t, request(4, 30.0 + t, 40.0, t))
    assert not cache.get(4).observed
    assert cache.leaving(114.8, 115.3) == []  # the old exit is stale, whatever the versions


def test_a_target_forgotten_for_good_and_heard_anew_without_a_velocity_leaves_no_stale_exit():
    """Found by the review of the one-entry exit heap: the old heap crashed here, its record's
    first prediction and the new record both counting version 0; the heap now names the target
    by id and its live entry by a cache-wide sequence, so the old entry is dropped."""
    cache = TargetCache(timeout_s=1.0, disc=((0.0, 0.0), 10.0))
    cache.on_camera_tim(0.0, request(7, 0.0, 0.0, 0.0, vx=1.0, observed=1, scheduled=1, camera_id=3))
    assert cache.get(7).crossing is not None
    cache.delete(0.0, 7)
    assert cache.expire(30.0, (0.0, 0.0)) == [] and cache.observed_record(7) is None  # tombstone gone
    cache.on_camera_tim(30.5, request(7, 0.0, 0.0, 30.5, camera_id=3))  # heard anew, no velocity yet
    assert cache.get(7).crossing is None
    assert cache.leaving(30.5, 50.0) == []
    assert cache._exits == []


def test_velocity_fitted_to_more_requests_averages_out_localization_error():
    """``fit_requests`` > 2 (beyond Alg. 3 l. 12): a least-squares line through the last requests.
    A target walking +x at 1.5 m/s, each request off by up to 20 cm (a uniform disc)."""
    rng = np.random.default_rng(4)
    caches = {n: TargetCache(timeout_s=5.0, fit_requests=n) for n in (2, 8)}
    errors = {n: [] for n in caches}
    for k in range(40):
        r, a = 0.2 * math.sqrt(rng.random()), rng.uniform(0, 2 * math.pi)
        x, y = 1.5 * k + r * math.cos(a), 10.0 + r * math.sin(a)
        for n, cache in caches.items():
            rec = cache.on_request(float(k), request(3, x, y, float(k)))
            if k >= 10:
                errors[n].append(math.hypot(rec.vx - 1.5, rec.vy))
    two, eight = (float(np.sqrt(np.mean(np.square(errors[n])))) for n in (2, 8))
    assert two > 3 * eight and eight < 0.03, (two, eight)
    rec = caches[8].get(3)
    assert rec.position_at(40.0) == pytest.approx((60.0, 10.0), abs=0.15)


def test_fitted_velocity_of_an_exact_line_is_the_two_point_one():
    cache = TargetCache(timeout_s=5.0, fit_requests=5)
    for k in range(6):
        rec = cache.on_request(float(k), request(5, 2.0 + 1.2 * k, -0.9 * k, float(k)))
    assert (rec.vx, rec.vy) == pytest.approx((1.2, -0.9)) and (rec.x, rec.y) == pytest.approx((8.0, -4.5))


def test_the_kalman_cache_averages_out_localization_error_and_knows_its_uncertainty():
    """``kalman`` (beyond Alg. 3 l. 12): every request fused by the constant-velocity filter. The
    same noisy walk as above: the velocity error shrinks well below the two-request rule's, and
    the covariance it reports shrinks with it and covers the actual error."""
    rng = np.random.default_rng(4)
    two = TargetCache(timeout_s=5.0)
    kalman = TargetCache(timeout_s=5.0, kalman=True, process_noise=0.001, measurement_std=0.1)
    errors, sigmas, two_errors = [], [], []
    for k in range(40):
        r, a = 0.2 * math.sqrt(rng.random()), rng.uniform(0, 2 * math.pi)
        x, y = 1.5 * k + r * math.cos(a), 10.0 + r * math.sin(a)
        rec = kalman.on_request(float(k), request(3, x, y, float(k)))
        old = two.on_request(float(k), request(3, x, y, float(k)))
        if k >= 10:
            errors.append(math.hypot(rec.vx - 1.5, rec.vy))
            two_errors.append(math.hypot(old.vx - 1.5, old.vy))
            sigmas.append(math.sqrt(rec.p11))
    rms = float(np.sqrt(np.mean(np.square(errors))))
    assert float(np.sqrt(np.mean(np.square(two_errors)))) > 3 * rms and rms < 0.05
    assert sigmas[-1] < sigmas[0] and rms < 3 * sigmas[-1] * math.sqrt(2)
    p00, p01, p11 = kalman.covariances([rec], 41.0)
    assert p00[0] > rec.p00 and p11[0] >= rec.p11  # carried forward, the uncertainty grows


def test_a_target_faster_than_the_camera_starts_from_its_two_requests_not_the_walkers_prior():
    """Kalman, issue 12: a 20 m/s target's first velocity (two requests 0.5 s apart) shrunk toward
    the prior's 0 put it 1.4 m off after 8 s; with ``fast_speed`` the two-point velocity is exact,
    and a walker still starts from the prior (the filter as before)."""
    fast = TargetCache(timeout_s=5.0, kalman=True, process_noise=0.001, fast_speed=6.0)
    prior = TargetCache(timeout_s=5.0, kalman=True, process_noise=0.001)
    for cache in (fast, prior):
        cache.on_request(0.0, request(1, 0.0, 10.0, 0.0))
        cache.on_request(0.5, request(1, 10.0, 10.0, 0.5))
        cache.on_request(0.0, request(2, 0.0, 20.0, 0.0))
        cache.on_request(0.5, request(2, 0.75, 20.0, 0.5))
    rec = fast.get(1)
    assert (rec.vx, rec.vy) == pytest.approx((20.0, 0.0), abs=1e-6)
    assert rec.position_at(8.5)[0] == pytest.approx(170.0, abs=1e-3)
    assert rec.p00 == pytest.approx(fast.r) and rec.p11 == pytest.approx(2 * fast.r / 0.25)
    assert prior.get(1).vx < 19.85  # the prior's shrink: what the fast start removes
    walker, same = fast.get(2), prior.get(2)
    assert (walker.vx, walker.p00, walker.p01, walker.p11) == (same.vx, same.p00, same.p01, same.p11)


class EveryExitPushed(TargetCache):
    """The exit heap as it was before issue 17's lazy heap: every prediction of an observed target
    pushed, under its record's version, and stale entries skipped when due — the oracle."""

    def _moved(self, rec):
        rec.version = next(self._seq)
        if rec.observed:
            rec.crossing = disc_crossing(rec, *self.disc)
            if rec.crossing is not None:
                heapq.heappush(self._exits, (rec.crossing[1], next(self._seq), rec.target_id, rec.version))

    def leaving(self, now, next_run):
        out = []
        while self._exits and self._exits[0][0] < next_run:
            t_out, _, tid, version = heapq.heappop(self._exits)
            rec = self.records.get(tid)
            if rec is not None and rec.version == version and rec.crossing[0] <= now <= t_out:
                out.append(rec)
        return out


@pytest.mark.parametrize("kalman", [False, True])
@pytest.mark.parametrize("seed", range(6))
def test_the_lazy_exit_heap_answers_leaving_as_a_heap_of_every_prediction(kalman, seed):
    """Noisy requests (exits that move earlier and later), neighbours' observed TIMs, ties in the
    exit time, deletions, expiry, targets heard again and a moved disc: the lazy exit heap
    (one live entry per record) gives every :meth:`leaving` the same records, in the same order,
    as the heap of every prediction; and it holds fewer entries."""
    rng = np.random.default_rng(seed)
    kw = dict(timeout_s=3.0, disc=((0.0, 0.0), 12.0), kalman=kalman, process_noise=0.05)
    lazy, every = TargetCache(**kw), EveryExitPushed(**kw)
    start = {tid: (rng.uniform(-20, 20), rng.uniform(-20, 20), rng.uniform(-1.5, 1.5), rng.uniform(-1.5, 1.5))
             for tid in range(30)}
    answered, most = 0, (0, 0)
    for step in range(400):
        t = 0.5 * step
        for cache in (lazy, every):
            cache._stamp = (-1, 0.0, 0.0)  # both convert the same stamp afresh
        for tid, (x0, y0, vx, vy) in start.items():
            if rng.random() < 0.3:
                continue  # a lost request
            noise = rng.normal(0.0, 0.3, 2)
            x, y = x0 + vx * t + noise[0], y0 + vy * t + noise[1]
            if tid % 7 == 0:
                x, y = x0 + vx * 10 * round(t / 10), y0  # moves in jumps: the same exit again and again
            tim = request(tid, x, y, t)
            observed = rng.random() < 0.2
            for cache in (lazy, every):
                cache.on_request(t, tim)
                if observed:
                    cache.on_camera_tim(t, request(tid, x, y, t, observed=1, scheduled=1, camera_id=3))
        if step % 50 == 17:
            center = (float(rng.uniform(-3, 3)), 0.0)
            for cache in (lazy, every):
                cache.set_disc(center, 12.0)
        if step % 9 == 4 and lazy.records:
            victim = sorted(lazy.records)[int(rng.integers(len(lazy.records)))]
            for cache in (lazy, every):
                cache.delete(t, victim)
        if step % 13 == 0:
            assert lazy.expire(t, (0.0, 0.0)) == every.expire(t, (0.0, 0.0))
        if step % 40 == 39:
            start.update({tid + 100 * step: (rng.uniform(-20, 20), 0.0, 1.0, 0.0) for tid in range(5)})
        next_run = t + 0.5 * int(rng.integers(1, 4))
        got = [rec.target_id for rec in lazy.leaving(t, next_run)]
        assert got == [rec.target_id for rec in every.leaving(t, next_run)], t
        answered += len(got)
        live = [tid for _, seq, tid in lazy._exits if tid in lazy.records and seq == lazy.records[tid].exit_seq]
        assert len(live) == len(set(live))  # one live entry per record
        most = (max(most[0], len(lazy._exits)), max(most[1], len(every._exits)))
    assert answered >= 10
    assert most[0] < most[1], most
