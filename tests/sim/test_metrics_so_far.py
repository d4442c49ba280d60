"""The world's run so far (``Metrics.so_far``, shown live by ``acn up``) ends where the report does."""

from acn_mw.config.scenario import LOCAL_DEFAULTS, ScenarioConfig
from acn_mw.sim.metrics import Metrics
from acn_mw.sim.plant import Judgement
from acn_mw.sim.seeds import streams
from acn_mw.sim.targets import TargetPopulation


def test_so_far_grows_and_ends_at_the_report():
    scenario = ScenarioConfig(**dict(LOCAL_DEFAULTS, grid=2, area_m=50.0, rate=1.0, duration_s=90.0, warmup_s=20.0))
    targets = TargetPopulation.generate(scenario, streams(4).targets)
    metrics = Metrics(scenario, targets, scenario.cameras)
    # Every other target is captured 3 s after it became salient (target 1 twice), one capture fails.
    events = sorted((float(targets.salient[i]) + 3.0, i) for i in range(0, len(targets), 2))
    events.append((float(targets.salient[1]) + 4.0, 1))
    events.append((float(targets.salient[1]) + 5.0, 1))
    seen = []
    for t, i in sorted(events):
        metrics.capture_done(0, Judgement(int(i), t, 0.9, True), t)
        seen.append(metrics.so_far(t))
    metrics.capture_done(1, Judgement(3, 50.0, 0.1, False), 50.0)
    end = metrics.so_far(scenario.duration_s)
    report = metrics.report(1.0)
    assert [s["targets_seen"] for s in seen] == sorted(s["targets_seen"] for s in seen)
    assert end["captures"] == len(events) + 1 and end["failed_captures"] == 1
    assert end["targets_left"] == report["targets"] > 0
    assert end["tar"] == report["tar"] and end["observed_left"] == report["observed"]
    assert end["duplicate_captures"] == (1 if targets.salient[1] >= scenario.warmup_s else 0)
    assert metrics.so_far(0.0)["tar"] is None and metrics.so_far(0.0)["targets_seen"] == 0
