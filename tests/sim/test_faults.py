"""Fault schedules in the simulator, and the ledger of what followed them (issue 14)."""

import json

import pytest

from acn_mw.commands import main
from acn_mw.config.faults import Fault, FaultSchedule
from acn_mw.config.scenario import ScenarioConfig
from acn_mw.layer1_comm.channels import TIM_CAMERA
from acn_mw.layer1_comm.wire import NO_CAMERA, TIM
from acn_mw.config.node import ZenohSection
from acn_mw.sim.faults import FaultLedger, grid_neighbours, picked
from acn_mw.sim.simulation import Simulation

# A loaded 3×3 network (a_r = 12.5 m), 2 ToIs/s.
LOADED = dict(grid=3, area_m=75.0, rate=2.0, duration_s=70.0, warmup_s=10.0, seed=2)


def tim(target, camera, scheduled=1, observed=0):
    return TIM(target, camera, 0, 0, 0, 0, 0, observed, scheduled)


def test_the_ledger_finds_who_held_what_and_who_took_it():
    ledger = FaultLedger()
    ledger.tim(1.0, 4, tim(10, 4))
    ledger.tim(1.5, 5, tim(10, 5))  # loses the tie: 4 keeps it
    ledger.tim(2.0, 4, tim(11, 4))
    ledger.tim(2.5, 4, tim(11, 4, scheduled=0))  # released
    ledger.tim(3.0, 4, tim(12, 4))
    ledger.tim(3.5, 3, tim(12, 3))  # 3 wins
    ledger.tim(4.0, 4, tim(13, 4))
    assert ledger.holders_at(5.0) == {10: 4, 12: 3, 13: 4}
    ledger.tim(5.3, 5, tim(10, 5, observed=1))
    kill = Fault(at_s=5, kind="kill", nodes=[4])
    held = ledger.followed(kill, 5.0, None)["held"]
    assert held[0] == {"camera": 4, "target": 10, "takeover_s": pytest.approx(0.3), "by": 5, "outcome": "taken",
                       "captured": True}
    assert held[1]["target"] == 13 and held[1]["outcome"] == "not taken" and held[1]["takeover_s"] is None
    assert held[1]["captured"] is False


def test_the_ledger_counts_targets_captured_twice_around_a_freeze():
    ledger = FaultLedger({4: {5}, 5: {4}, 8: set()})
    ledger.tim(1.0, 4, tim(20, 4))
    ledger.tim(12.0, 5, tim(20, 5))  # taken over during the freeze
    ledger.tim(13.0, 5, tim(20, 5, observed=1))
    ledger.tim(16.0, 4, tim(20, 4, observed=1))  # …and captured again after it: a duplicate
    ledger.tim(12.0, 8, tim(21, 8, observed=1))  # far away: not counted here
    ledger.tim(17.0, 4, tim(21, 4, observed=1))
    freeze = Fault(at_s=5, kind="freeze", nodes=[4], duration_s=10)
    out = ledger.followed(freeze, 5.0, 15.0)
    assert out["duplicates_after"] == 1 and out["held"][0]["by"] == 5


def test_grid_neighbours_are_the_cameras_in_transmission_range():
    near = grid_neighbours(ScenarioConfig(grid=3, area_m=75.0))
    assert near[4] == set(range(9)) - {4} and near[0] == {1, 3, 4}


def test_pick_holder_takes_the_camera_with_the_most_targets_away_from_the_killed():
    fault = Fault(at_s=1, kind="kill", pick="holder")
    near = {0: {1}, 1: {0, 2}, 2: {1}, 3: set()}
    assert picked(fault, {10: 2, 11: 2, 12: 3}, set(), set(), near).nodes == [2]
    assert picked(fault, {10: 2, 12: 3}, set(), set(), near).nodes == [2]  # a tie: the lower id
    assert picked(fault, {10: 2, 11: 2, 12: 3}, set(), {1}, near).nodes == [3]  # 2 is next to killed 1
    assert picked(fault, {10: 2, 11: 2, 12: 3}, {3}, {1}, near) is None


def test_holder_kills_in_the_simulator_hit_cameras_holding_a_target():
    schedule = FaultSchedule(fault=[{"at_s": t, "kind": "kill", "pick": "holder"} for t in (25, 35, 45)])
    report = Simulation(ScenarioConfig(**LOADED), faults=schedule).run()
    hit = [f for f in report["faults"] if "error" not in f]
    assert hit and all(len(f["nodes"]) == 1 and f["pick"] == "holder" and f["held"] for f in hit)
    assert all(f["error"] == "no camera held a target" and f["held"] == [] for f in report["faults"]
               if "error" in f)
    assert report["stuck_scheduled"] == 0 and report["takeover"]["kill"]["held"] >= len(hit)


def camera_tims(sim, k):
    return [(t, tim) for t, sender, tim in sim.faults.ledger.tims if sender == k]


def test_a_killed_camera_is_silent_and_its_neighbours_hear_it_go():
    sim = Simulation(ScenarioConfig(**LOADED), faults=FaultSchedule(fault=[{"at_s": 30, "kind": "kill", "nodes": [4]}]))
    report = sim.run()
    assert camera_tims(sim, 4) and all(t < 30.0 for t, _ in camera_tims(sim, 4))
    assert all(4 in core.gone for k, core in enumerate(sim.cores) if k != 4)
    assert report["stuck_scheduled"] == 0
    (kill,) = report["faults"]
    assert kill["ran_at_s"] == 30.0 and "held" in kill
    assert set(report) >= {"faults", "takeover", "stuck_scheduled"}


def test_a_frozen_camera_catches_up_and_a_long_freeze_withdraws_its_token():
    lease = ZenohSection().lease_s
    schedule = FaultSchedule(fault=[{"at_s": 20, "kind": "freeze", "nodes": [4], "duration_s": 1},
                                    {"at_s": 35, "kind": "freeze", "nodes": [4], "duration_s": lease + 1}])
    sim = Simulation(ScenarioConfig(**LOADED), faults=schedule)
    report = sim.run()
    end = 35 + lease + 1
    times = [t for t, _ in camera_tims(sim, 4)]
    assert not any(20.0 <= t < 21.0 or 35.0 <= t < end for t in times) and any(t >= end for t in times)
    # After the long one only (stopped whole > 3/4 lease − a period; within the TTL, 10 s).
    assert sim.cores[4].takeover["came_back"] == 1
    assert report["gave_up"] == {"frozen": 1, "others": 0, "long_gaps_others": 0}
    short, long = report["faults"]
    assert short["ended_at_s"] == 21.0 and long["ended_at_s"] == end and long["duplicates_after"] == 0
    assert 4 not in sim.cores[0].gone  # its heartbeats came back


def test_link_faults_act_in_the_virtual_network():
    cut = {"at_s": 20, "kind": "partition", "groups": [[0, 1, 2], [3, 4, 5]], "duration_s": 30}
    sim = Simulation(ScenarioConfig(**LOADED), faults=FaultSchedule(fault=[cut]))
    report = sim.run()
    assert report["faults"][0]["dropped"] > 0 and sim.network.link_faults.dropped[0] == report["faults"][0]["dropped"]
    lose_all = {"at_s": 0, "kind": "loss", "nodes": [4], "duration_s": 70, "p": 1.0}
    sim = Simulation(ScenarioConfig(**LOADED), faults=FaultSchedule(fault=[lose_all]))
    sim.run()
    assert sim.cores[4].received[TIM_CAMERA] == 0 and sim.cores[4].received["hb"] == 0
    assert sim.cores[0].received["hb"] > 0


def test_same_schedule_same_seed_same_report():
    schedule = FaultSchedule(fault=[{"at_s": 20, "kind": "kill", "nodes": [1]},
                                    {"at_s": 25, "kind": "delay", "nodes": [3], "duration_s": 20, "delay_ms": 300,
                                     "jitter_ms": 100}])
    a, b = (Simulation(ScenarioConfig(**LOADED), faults=schedule).run() for _ in range(2))
    a.pop("wall_seconds"), b.pop("wall_seconds")
    assert a == b


def test_acn_sim_faults_on_the_command_line(tmp_path, capsys):
    schedule = tmp_path / "f.toml"
    schedule.write_text('[[fault]]\nat_s = 30\nkind = "kill"\nnodes = [4]\n')
    out = tmp_path / "r.json"
    flags = ["--grid", "3x3", "--area", "75", "--rate", "1", "--duration", "50", "--warmup", "10", "--quiet"]
    assert main(["sim", *flags, "--faults", str(schedule), "--json", str(out)]) == 0
    report = json.loads(out.read_text())
    assert report["faults"][0]["kind"] == "kill" and report["stuck_scheduled"] == 0
    schedule.write_text('[[fault]]\nat_s = 30\nkind = "router_restart"\n')
    assert main(["sim", *flags, "--faults", str(schedule)]) == 2
    assert "router_restart faults are not supported" in capsys.readouterr().err
    schedule.write_text('[[fault]]\nat_s = 30\nkind = "kill"\nnodes = [9]\n')
    assert main(["sim", *flags, "--faults", str(schedule)]) == 2
    assert "camera 9 is not in this network of 9 cameras" in capsys.readouterr().err
    assert main(["sim", *flags, "--json", str(tmp_path / "nowhere" / "r.json")]) == 2
    assert "directory" in capsys.readouterr().err and not (tmp_path / "nowhere").exists()


def test_an_interrupted_run_reports_what_it_counted_marked_partial():
    def interrupt(t):
        if t >= 30.0:
            raise KeyboardInterrupt

    report = Simulation(ScenarioConfig(**LOADED)).run(interrupt)
    assert report["partial"] is True and "interrupted at t = 30" in report["why"]
    assert 30.0 <= report["sim_seconds"] < 32.0 and report["targets"] >= 0


@pytest.mark.multiprocess
def test_ctrl_c_on_acn_sim_writes_a_partial_report(tmp_path):
    import select
    import signal
    import subprocess
    import sys
    import time

    out = tmp_path / "r.json"
    proc = subprocess.Popen([sys.executable, "-m", "acn_mw", "sim", "--grid", "10x10", "--duration", "800",
                             "--json", str(out)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    # The progress line's first write ("acn sim: 0% …") says the run has started; a fixed
    # sleep instead let a busy host's SIGINT land during the imports, before any report existed.
    ready, _, _ = select.select([proc.stderr], [], [], 120.0)
    assert ready, "acn sim never started"
    first = proc.stderr.readline()
    time.sleep(1.0)
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=60)
    stderr = first + stderr
    assert proc.returncode == 130, stderr
    report = json.loads(out.read_text())
    assert report["partial"] is True and report["sim_seconds"] < 800 and "PARTIAL" in stdout
