"""The simulated perceivers' requests (issue 17): encoded in one numpy pass, they are the bytes
the TIM of the wire module encodes, and decode back to the same fields; the spatial search
finds the targets a scan of every target finds; the observed state they relay (issue 12)."""

import numpy as np
import pytest

from acn_mw.codec import EncodeError
from acn_mw.config.grid import grid_centers
from acn_mw.config.scenario import ScenarioConfig
from acn_mw.layer1_comm.wire import MS_PER_DAY, NO_CAMERA, TIM
from acn_mw.sim.perceivers import Perceivers, encode_requests
from acn_mw.sim.targets import TargetPopulation

I32 = (-(2**31), 2**31 - 1)


def test_requests_encoded_in_one_pass_are_the_wires_tim_bytes_both_ways():
    rng = np.random.default_rng(3)
    ids = np.concatenate([[0, 2**32 - 1], rng.integers(0, 2**32, 200)])
    x = np.concatenate([[I32[0], I32[1]], rng.integers(*I32, 200)])
    y = np.concatenate([[I32[1], 0], rng.integers(*I32, 200)])
    for t_occ in (0, 43_200_123, MS_PER_DAY - 1):
        got = encode_requests(ids, x, y, t_occ)
        want = [TIM(int(i), NO_CAMERA, int(a), int(b), 0, 0, t_occ, 0, 0).encode() for i, a, b in zip(ids, x, y)]
        assert got == want
        assert [TIM.decode(d) for d in got] == [TIM.decode(d) for d in want]
    assert encode_requests(np.array([], dtype=np.int64), np.array([]), np.array([]), 0) == []


@pytest.mark.parametrize("field, ids, x, t_occ", [
    ("target_id", [2**32], [0], 0), ("target_id", [-1], [0], 0), ("x_mm", [1], [2**31], 0),
    ("t_occ_ms", [1], [0], MS_PER_DAY),
])
def test_a_request_out_of_range_is_refused_naming_the_field(field, ids, x, t_occ):
    with pytest.raises(EncodeError, match=f"TIM.{field}"):
        encode_requests(np.array(ids, dtype=np.int64), np.array(x, dtype=np.int64), np.zeros(1, dtype=np.int64), t_occ)


@pytest.mark.parametrize("grid, loc_error", [(5, 0.0), (12, 3.0)])
def test_each_perceiver_reports_the_targets_a_scan_of_every_target_finds(grid, loc_error):
    scenario = ScenarioConfig(grid=grid, area_m=25.0 * grid, rate=1.5 * grid, duration_s=400.0, warmup_s=100.0,
                              trajectory="parabolic", seed=grid)
    targets = TargetPopulation.generate(scenario, np.random.default_rng(grid))
    centers = grid_centers(grid, scenario.area_m)
    radius = scenario.sensing_factor * scenario.actuation_radius_m
    perceivers = Perceivers(centers, radius, loc_error, np.random.default_rng(0))
    wanted = set(range(0, grid * grid, 2))
    for t in (50.0, 250.0, 399.0):
        ids = targets.salient_active(t)
        x, y, _, _ = targets.state(ids, t)
        got = perceivers.sample(t, targets, wanted)
        for p in sorted(wanted):
            near = ids[(x - centers[p][0]) ** 2 + (y - centers[p][1]) ** 2 <= radius**2]
            if near.size:
                assert got[p][0].tolist() == near.tolist()
            else:
                assert p not in got


# --- the relay of the observed state (drofacn.observed_by_perceivers) -------------------------


def world(relay: bool):
    s = ScenarioConfig(grid=4, area_m=100.0, rate=0.3, duration_s=300.0, warmup_s=0.0)
    tg = TargetPopulation.generate(s, np.random.default_rng(3))
    perceivers = Perceivers(grid_centers(4, 100.0), 25.0, 0.0, np.random.default_rng(4), relay=relay)
    return tg, perceivers


def requests_of(perceivers, tg, target, t):
    """{perceiver: TIM} of ``target`` at ``t``, all 16 perceivers listening."""
    out = {}
    for p, payloads in perceivers.requests(t, tg, set(range(16)), 0).items():
        for tim in map(TIM.decode, payloads):
            if tim.target_id == target:
                out[p] = tim
    return out


def test_the_observed_state_travels_with_the_target_across_the_perceivers():
    """A camera near the target says it is observed; the perceivers in its range learn it, and
    hand it over among themselves as the target walks on: every later request of it, from any
    perceiver — also ones 75 m away from that camera — says observed by that camera."""
    tg, perceivers = world(relay=True)
    target = int(np.argmax(np.where(tg.salient + 5 < tg.exit - 40, tg.exit - tg.salient, 0)))
    t0 = float(tg.salient[target]) + 5.0
    x, y, _, _ = tg.state(np.array([target]), t0)
    before = requests_of(perceivers, tg, target, t0)
    assert before and all(not tim.observed and tim.camera_id == NO_CAMERA for tim in before.values())
    perceivers.hear_observed(target, 9, float(x[0]), float(y[0]), 25.0)
    heard_by = set()
    for t in np.arange(t0 + 1.0, float(tg.exit[target]), 1.0):
        now = requests_of(perceivers, tg, target, float(t))
        assert all(tim.observed and tim.camera_id == 9 for tim in now.values())
        heard_by |= set(now)
    far = [p for p in heard_by if np.hypot(*(grid_centers(4, 100.0)[p] - (x[0], y[0]))) > 40.0]
    assert far  # the state reached perceivers the observer never heard from
    others = [i for i in range(len(tg)) if i != target and tg.salient[i] < t0 + 10 < tg.exit[i]]
    for i in others[:3]:
        assert all(not tim.observed for tim in requests_of(perceivers, tg, i, t0 + 10).values())


def test_without_the_relay_requests_are_never_marked_observed():
    tg, perceivers = world(relay=False)
    perceivers.hear_observed(0, 9, 50.0, 50.0, 200.0)
    t = float(tg.salient[0]) + 1.0
    assert all(not tim.observed for tim in requests_of(perceivers, tg, 0, t).values())


# --- one pass for every perceiver (issue 17: the same bytes and sets as one perceiver at a time) --


class OnePerceiverAtATime:
    """The reference: each perceiver tests every target and draws its own errors, the observed
    state is kept in dicts of sets, and the hand-over tests every known target against every
    perceiver (the code before the arrays of issue 17; it never forgets a target)."""

    def __init__(self, positions, radius, loc_error, rng):
        self.positions, self.radius, self.loc_error, self.rng = np.asarray(positions, float), radius, loc_error, rng
        self.known: dict[int, set[int]] = {}
        self.observer: dict[int, int] = {}

    def hear_observed(self, target_id, camera_id, x, y, reach):
        d2 = (self.positions[:, 0] - x) ** 2 + (self.positions[:, 1] - y) ** 2
        near = np.flatnonzero(d2 <= reach * reach).tolist()
        if near:
            self.known.setdefault(target_id, set()).update(near)
            self.observer.setdefault(target_id, camera_id)

    def requests(self, t, targets, wanted, t_occ):
        ids = targets.salient_active(t)
        if ids.size == 0 or not wanted:
            return {}
        x, y, _, _ = targets.state(ids, t)
        r2 = self.radius**2
        for k, tid in enumerate(ids.tolist()):
            knowers = self.known.get(tid)
            if knowers is not None:
                d2 = (x[k] - self.positions[:, 0]) ** 2 + (y[k] - self.positions[:, 1]) ** 2
                seen_by = np.flatnonzero(d2 <= r2).tolist()
                if knowers.intersection(seen_by):
                    knowers.update(seen_by)
        out = {}
        for p in sorted(wanted):
            near = np.flatnonzero((x - self.positions[p, 0]) ** 2 + (y - self.positions[p, 1]) ** 2 <= r2)
            if near.size == 0:
                continue
            mx, my = x[near], y[near]
            if self.loc_error > 0:
                r = self.loc_error * np.sqrt(self.rng.random(near.size))
                a = self.rng.uniform(0.0, 2 * np.pi, near.size)
                mx, my = mx + r * np.cos(a), my + r * np.sin(a)
            out[p] = []
            for tid, xm, ym in zip(ids[near].tolist(), np.round(mx * 1000.0).tolist(), np.round(my * 1000.0).tolist()):
                marked = p in self.known.get(tid, ())
                out[p].append(TIM(tid, self.observer[tid] if marked else NO_CAMERA, int(xm), int(ym), 0, 0, t_occ,
                                  int(marked), int(marked)).encode())
        return out


@pytest.mark.parametrize("grid, loc_error, trajectory", [(5, 0.0, "straight"), (9, 2.0, "parabolic"),
                                                         (6, 0.5, "straight")])
def test_all_perceivers_at_once_give_each_perceivers_own_requests_and_hand_over(grid, loc_error, trajectory):
    scenario = ScenarioConfig(grid=grid, area_m=25.0 * grid, rate=1.5 * grid, duration_s=300.0, warmup_s=0.0, seed=7,
                              trajectory=trajectory)
    targets = TargetPopulation.generate(scenario, np.random.default_rng(7))
    centers = grid_centers(grid, scenario.area_m)
    radius = scenario.sensing_factor * scenario.actuation_radius_m
    batched = Perceivers(centers, radius, loc_error, np.random.default_rng(1), relay=True)
    alone = OnePerceiverAtATime(centers, radius, loc_error, np.random.default_rng(1))
    some = set(range(0, grid * grid, 2)) | {grid * grid - 1}
    checked = marked = 0
    for step, t in enumerate(np.arange(30.0, 300.0, 5.0)):
        t = float(t)
        wanted = some if step % 3 else set(range(grid * grid))  # a part of the perceivers, or all of them
        t_occ = int(t * 1000)
        got = batched.requests(t, targets, wanted, t_occ)
        want = alone.requests(t, targets, wanted, t_occ)
        assert list(got) == list(want) and got == want
        checked += sum(map(len, got.values()))
        marked += sum(TIM.decode(d).observed for payloads in got.values() for d in payloads)
        ids = targets.salient_active(t)
        for tid in ids.tolist():
            assert batched.knowers(tid) == alone.known.get(tid, set())
            assert batched.observer(tid) == alone.observer.get(tid)
        if ids.size:  # some target is observed now and then, near some camera; twice, by two cameras
            tid, other, cam = int(ids[step % ids.size]), int(ids[7 * step % ids.size]), step % (grid * grid)
            for side in (batched, alone):
                side.hear_observed(tid, cam, *map(float, centers[cam]), 2 * radius)
                side.hear_observed(tid, cam + 1, *map(float, centers[(cam + 1) % (grid * grid)]), 2 * radius)
                side.hear_observed(other, cam, *map(float, centers[cam]), radius)
                side.hear_observed(2**32 - 1, 5, *map(float, centers[0]), radius)  # a stranger's id
                side.hear_observed(tid, 7, float("nan"), 0.0, radius)  # a camera whose center is not known
    assert checked > 1000 and marked > 150


def test_the_perceivers_forget_targets_that_have_left_the_area():
    """The observed state of a target that has left is dropped (no later sample senses it), so
    what the perceivers hold follows the targets in the area, not every target ever observed."""
    grid = 4
    s = ScenarioConfig(grid=grid, area_m=100.0, rate=1.0, duration_s=600.0, warmup_s=0.0)
    tg = TargetPopulation.generate(s, np.random.default_rng(5))
    centers = grid_centers(grid, 100.0)
    perceivers = Perceivers(centers, 25.0, 0.0, np.random.default_rng(4), relay=True)
    heard = set()
    for t in np.arange(1.0, 600.0, 1.0):
        for tid in tg.salient_active(float(t))[:3].tolist():
            perceivers.hear_observed(tid, 1, *map(float, centers[tid % 16]), 40.0)
            heard.add(tid)
        perceivers.requests(float(t), tg, set(range(16)), 0)
    kept = {tid for tid in heard if perceivers.knowers(tid)}
    assert len(heard) > 200
    assert kept and all(tg.exit[tid] > 599.0 - Perceivers.PRUNE_EVERY_S for tid in kept)
    assert all(perceivers.observer(tid) is None for tid in heard - kept)
