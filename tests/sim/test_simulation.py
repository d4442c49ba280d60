"""The discrete-event simulator: Theorem 2, determinism, the report of DESIGN.md §8."""

import numpy as np
import pytest

from acn_mw.config.scenario import ScenarioConfig
from acn_mw.layer3_coordination.actions import AdjustClock
from acn_mw.sim.metrics import REPORT_KEYS
from acn_mw.sim.simulation import Simulation, simulate

# A loaded 4×4 network: a_r = 12.5 m as in the thesis's 10×10, 3 ToIs/s on a 100 m square.
LOADED_4X4 = dict(grid=4, area_m=100.0, rate=3.0, duration_s=120.0, warmup_s=30.0)


def without_wall(report):
    return {k: v for k, v in report.items() if k != "wall_seconds"}


# Three seeds in the default run; tests/sim/test_theorem2.py varies grids, ENRA, paths and noise.
@pytest.mark.parametrize("seed", [*range(3), *(pytest.param(s, marks=pytest.mark.slow) for s in range(3, 10))])
def test_theorem_2_no_target_captured_twice_without_loss(seed):
    report = simulate(ScenarioConfig(**LOADED_4X4, seed=seed))
    assert report["targets"] > 100 and report["observed"] > 0.6 * report["targets"]
    assert report["load"] > 0.4
    assert report["duplicate_captures"] == 0
    assert report["captures_per_target"] == 1.0


def test_total_camera_to_camera_loss_breaks_the_observation_condition():
    report = simulate(ScenarioConfig(**LOADED_4X4, seed=0, loss_c2c=1.0))
    assert report["duplicate_captures"] > 10
    assert report["captures_per_target"] > 1.3


def test_no_coordination_captures_twice_too():
    report = simulate(ScenarioConfig(**LOADED_4X4, seed=0, policy="nocoord"))
    assert report["duplicate_captures"] > 10


def test_same_seed_same_report_other_seed_other_report():
    scenario = ScenarioConfig(grid=3, area_m=75.0, rate=1.0, duration_s=80.0, warmup_s=20.0, seed=7)
    a, b = simulate(scenario), simulate(scenario)
    assert without_wall(a) == without_wall(b)
    c = simulate(scenario.model_copy(update={"seed": 8}))
    assert without_wall(c) != without_wall(a)


def test_report_has_exactly_the_design_keys():
    scenario = ScenarioConfig(grid=2, area_m=50.0, rate=0.5, duration_s=60.0, warmup_s=10.0)
    report = simulate(scenario)
    assert tuple(report) == REPORT_KEYS
    assert report["scenario"]["grid"] == 2 and report["sim_seconds"] == 60.0
    assert 0.0 <= report["tar"] <= 1.0 and 0.0 <= report["load"] <= 1.0


def test_total_perceiver_loss_means_no_target_is_seen():
    report = simulate(ScenarioConfig(**LOADED_4X4, seed=1, loss_perceiver=1.0))
    assert report["targets"] > 0 and report["observed"] == 0 and report["tar"] == 0.0


def test_successful_captures_really_exceed_q_min():
    sim = Simulation(ScenarioConfig(grid=3, area_m=75.0, rate=1.0, duration_s=80.0, warmup_s=10.0, seed=3))
    report = sim.run()
    qualities = [q for caps in sim.metrics.successes.values() for _, q in caps]
    assert qualities and min(qualities) > 0.75
    assert report["imaging_quality_mean"] == pytest.approx(
        np.mean([q for i, caps in sim.metrics.successes.items() for _, q in caps
                  if sim.targets.salient[i] >= 10.0 and sim.targets.exit[i] <= 80.0]))


@pytest.mark.slow
def test_cameras_with_a_beacon_in_view_resynchronise_their_clocks():
    """ACFSync in the simulator: four cameras up to 0.3 s off and drifting, a beacon in every
    view (mode 1, found by the clock task's beacon watch): after 12 s each clock is within a
    millisecond of true time — the same clock task as the daemon's, stepping the simulated clocks."""
    scenario = ScenarioConfig(grid=2, area_m=50.0, rate=0.0, duration_s=12.0, warmup_s=1.0, seed=1,
                              clocks={"offset_max_s": 0.3, "drift_max_ppm": 10.0, "views": "beacon"})
    sim = Simulation(scenario)
    report = sim.run()
    clocks = report["clocks"]
    assert clocks["error_start_max_ms"] > 100.0
    assert clocks["steps"] == 4 and clocks["error_end_max_ms"] < 1.0, clocks
    assert all(core.clock_task.last_mode == "beacon" for core in sim.cores)


def test_given_clock_offsets_are_the_cameras_local_time():
    scenario = ScenarioConfig(grid=2, area_m=50.0, rate=0.5, duration_s=20.0, warmup_s=5.0)
    sim = Simulation(scenario, clock_offsets_s=[0.0, 0.0, 0.0, 0.25], clock_drifts_ppm=[0.0, 0.0, 0.0, 100.0])
    report = sim.run()
    assert sim.clocks[3].now() == pytest.approx(20.0 * (1 + 100e-6) + 0.25)
    assert sim.cores[3].clock_task is None  # no views: the offset stays
    assert report["clocks"]["error_end_max_ms"] == pytest.approx(252.0)


def test_a_run_quiets_the_collector_and_gives_it_back_as_it_found_it():
    """During a run the set-up is frozen and the young generation collected less often (issue
    17); after it — interrupted or not — the process's collector is as before, and the report is
    the one of a run with the collector untouched."""
    import gc

    from acn_mw.sim import simulation

    scenario = ScenarioConfig(grid=3, area_m=75.0, rate=1.0, duration_s=40.0, warmup_s=10.0, seed=3)
    before = gc.get_threshold()
    seen = []
    sim = Simulation(scenario)
    quiet = sim.run(on_progress=lambda now: seen.append((gc.get_threshold()[0], gc.get_freeze_count())))
    assert gc.get_threshold() == before and gc.get_freeze_count() == 0
    assert seen and all(t == simulation.YOUNG_THRESHOLD and frozen > 0 for t, frozen in seen)
    plain = Simulation(scenario)
    plain.loop.run(scenario.duration_s)  # the event loop alone: no collector settings
    assert without_wall(quiet) == without_wall(plain.metrics.report(0.0))

    def interrupt(now):
        raise KeyboardInterrupt

    assert Simulation(scenario).run(on_progress=interrupt)["partial"] is True
    assert gc.get_threshold() == before and gc.get_freeze_count() == 0



class EveryDeadlineConverted(Simulation):
    """The driver as before issue 17's cut: the core's deadline converted to simulated time after
    every input, whether or not it moved."""

    def _service(self, k: int) -> None:
        self._deadline[k] = None
        super()._service(k)


def armed_timers(sim: Simulation) -> list:
    """Every timer the driver arms, as (when, at, args), recorded while ``sim`` runs."""
    armed, schedule = [], sim.loop.schedule

    def recording(t, priority, callback, *args):
        if callback == sim._on_timer:
            armed.append((sim.loop.now, t, args))
        schedule(t, priority, callback, *args)

    sim.loop.schedule = recording
    return armed


def test_the_driver_skips_a_deadline_that_did_not_move_and_arms_every_timer_as_before():
    """After an input the simulator converts the core's deadline to simulated time only when it
    moved or the camera's clock changed (issue 17): on clocks off and drifting, with targets
    coming, every timer is armed at the same instant in the same order, and the report is the
    same, as converting after every input; after a clock step the timer is armed anew."""
    scenario = ScenarioConfig(grid=3, area_m=60.0, rate=3.0, duration_s=60.0, warmup_s=5.0, seed=3,
                              clocks={"offset_max_s": 0.3, "drift_max_ppm": 40.0})
    runs = []
    for cls in (Simulation, EveryDeadlineConverted):
        sim = cls(scenario)
        armed = armed_timers(sim)
        runs.append((sim.run(), armed, sim))
    (fast, fast_armed, sim), (every, every_armed, _) = runs
    assert fast_armed == every_armed and len(fast_armed) > 500
    fast.pop("wall_seconds"), every.pop("wall_seconds")
    assert fast == every and fast["targets"] > 10
    before = sim._timer_at[4]
    sim._adjust_clock(4, AdjustClock(-0.25, "beacon", -0.25))  # the clock task's step: the same deadline, 0.25 s later
    sim._service(4)
    assert sim._timer_at[4] == pytest.approx(before + 0.25 / sim.clocks[4].rate)
