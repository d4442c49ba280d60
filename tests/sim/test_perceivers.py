"""The simulated perceivers: requests of the targets they sense, and the observed state they relay."""

import numpy as np

from acn_mw.config.grid import grid_centers
from acn_mw.config.scenario import ScenarioConfig
from acn_mw.layer1_comm.wire import NO_CAMERA, TIM
from acn_mw.sim.perceivers import Perceivers
from acn_mw.sim.targets import TargetPopulation


def world(relay: bool):
    s = ScenarioConfig(grid=4, area_m=100.0, rate=0.3, duration_s=300.0, warmup_s=0.0)
    tg = TargetPopulation.generate(s, np.random.default_rng(3))
    perceivers = Perceivers(grid_centers(4, 100.0), 25.0, 0.0, np.random.default_rng(4), len(tg) if relay else 0)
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
