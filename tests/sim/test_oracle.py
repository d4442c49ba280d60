"""The bounds of acquisition (issue 12 item 4): the clairvoyant planner and the reachability bound."""

import json
import subprocess
import sys

import pytest

from acn_mw.config.scenario import ScenarioConfig
from acn_mw.sim.metrics import REPORT_KEYS
from acn_mw.sim.oracle import ClairvoyantPlanner, reachability_bound
from acn_mw.sim.simulation import simulate

SMALL = dict(grid=3, area_m=75.0, rate=1.5, duration_s=120.0, warmup_s=30.0, seed=4)


@pytest.fixture(scope="module")
def figures():
    s = ScenarioConfig(**SMALL)
    planner = ClairvoyantPlanner(s.model_copy(update={"policy": "oracle"}))
    return s, planner, planner.run(), reachability_bound(s), simulate(s)


def test_the_planner_reports_as_acn_sim_and_captures_each_target_once(figures):
    s, planner, oracle, _, _ = figures
    assert set(REPORT_KEYS) <= set(oracle)
    assert oracle["duplicate_captures"] == 0 and oracle["observed"] > 0
    # Its captures are judged by the plant's ground truth: each was a real success above q_min.
    qualities = [q for caps in planner.metrics.successes.values() for _, q in caps]
    assert qualities and min(qualities) > s.quality.q_min


def test_drofacn_lies_between_the_bounds(figures):
    _, _, oracle, bound, drofacn = figures
    assert oracle["targets"] == drofacn["targets"] == bound["targets"]
    assert drofacn["tar"] <= bound["bound"]
    assert oracle["tar"] <= bound["bound"]
    assert oracle["tar"] >= drofacn["tar"] - 0.05  # the clairvoyant schedule is not beaten by much, if at all


def test_acn_sim_policy_oracle_and_acn_bound():
    flags = ["--grid", "2x2", "--area", "50", "--rate", "0.5", "--duration", "60", "--warmup", "10", "--quiet"]
    sim = subprocess.run([sys.executable, "-m", "acn_mw", "sim", *flags, "--policy", "oracle", "--json", "-"],
                         capture_output=True, text=True, timeout=120)
    assert sim.returncode == 0, sim.stderr
    assert json.loads(sim.stdout)["scenario"]["policy"] == "oracle"
    bound = subprocess.run([sys.executable, "-m", "acn_mw", "bound", *flags, "--json", "-"],
                           capture_output=True, text=True, timeout=120)
    assert bound.returncode == 0, bound.stderr
    figures = json.loads(bound.stdout)
    assert figures["oracle"]["tar"] <= figures["reachability_bound"]["tar"]
    bad = subprocess.run([sys.executable, "-m", "acn_mw", "bound", "--grid", "2x2", "--enra"],
                         capture_output=True, text=True, timeout=60)
    assert bad.returncode == 2 and "--enra" in bad.stderr and "Traceback" not in bad.stderr
