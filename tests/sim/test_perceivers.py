"""The simulated perceivers' requests (issue 17): encoded in one numpy pass, they are the bytes
the TIM of the wire module encodes, and decode back to the same fields; the spatial search
finds the targets a scan of every target finds."""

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
