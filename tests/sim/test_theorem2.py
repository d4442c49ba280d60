"""Theorem 2 (§5.2.5) as a property: no target is captured twice in a loss-free network.

A seeded generator draws the scenarios (``acn sweep theorem2`` draws a few hundred of the same
kind): each case fixes a grid size (2–7, odd and even), ENRA on or off and the path's shape so
that every combination is met, and draws the rest — the area per camera, the load (light to
past saturation), the entry band, the localization error (0–1 m), the targets' speed and the
perceivers' range. Every capture of the run counts, the warm-up's too.
"""

import numpy as np
import pytest

from acn_mw.sim.experiments.drofacn import duplicates_of, sim_command, theorem2_scenario

CASES = [(grid, enra, path) for grid in range(2, 8) for enra, path in ((False, "straight"), (True, "parabolic"))]
CASES += [(4, True, "straight"), (7, False, "parabolic")]


@pytest.mark.parametrize("case", range(len(CASES)))
def test_no_target_is_captured_twice_in_a_random_loss_free_scenario(case):
    grid, enra, path = CASES[case]
    rng = np.random.default_rng(1000 + case)
    scenario = theorem2_scenario(rng, int(rng.integers(0, 2**31)), grid=grid, enra=enra, trajectory=path,
                                 duration_s=45.0)
    result = duplicates_of(scenario)
    assert result["captured_twice_any"] == 0, sim_command(scenario)


def test_the_scenarios_cover_what_theorem_2_must_hold_for():
    """The sweep's generator reaches every kind of scenario the property is claimed over."""
    rng = np.random.default_rng(1)
    drawn = [theorem2_scenario(rng, 0) for _ in range(200)]
    assert {s.grid for s in drawn} == set(range(2, 8))
    assert {s.enra.enabled for s in drawn} == {True, False}
    assert {s.trajectory for s in drawn} == {"straight", "parabolic"}
    assert min(s.loc_error_m for s in drawn) == 0.0 and max(s.loc_error_m for s in drawn) > 0.9
    assert any(s.spread_m is not None and s.spread_m < 10 for s in drawn)
    per_camera = [s.rate / s.grid * s.actuation_radius_m / 12.5 for s in drawn]
    assert min(per_camera) < 0.1 and max(per_camera) > 3.0  # light to well past the headline's 1.5
