"""``acn up`` under faults (issue 14): a fault schedule played on the live processes,
supervision of a node killed from outside, and the network under mutual TLS and the router's
access control — real OS processes on loopback; a stranger's plain Zenoh client is not the
project's code."""

import json
import os
import signal
import subprocess
import sys
import time

import pytest
import zenoh

from acn_mw.config.tls import TlsSection
from acn_mw.layer1_comm.zenoh_io.session import free_tcp_port, wait_for_tcp, zenoh_config
from tests.in_process import acn_in_process

# A 2×2 network on 40 m (a_r = 10 m), busy enough that the cameras hold targets.
SCENARIO = ["--grid", "2x2", "--area", "40", "--rate", "2", "--warmup", "0", "--seed", "3", "--quiet"]


@pytest.fixture
def up(tmp_path):
    """Start ``acn up`` with the scenario and ``extra`` flags; killed at the end of the test
    whatever happened (its children follow it: parent-death signal)."""
    started = []

    def start(*extra, duration=24, name="run"):
        workdir = tmp_path / name
        report = tmp_path / ("report.json" if name == "run" else f"{name}.report.json")
        argv = [sys.executable, "-m", "acn_mw", "up", *SCENARIO, "--duration", str(duration), "--workdir",
                str(workdir), "--report", str(report), *extra]
        started.append(subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True))
        return workdir, started[-1]

    yield start
    for proc in started:
        proc.kill()
        proc.wait()


def finish(proc, tmp_path, workdir, timeout=150, name="run"):
    try:
        out, err = proc.communicate(timeout=timeout)
    finally:
        proc.kill()
    time.sleep(0.5)
    leftovers = subprocess.run(["pgrep", "-f", str(workdir)], capture_output=True, text=True).stdout.split()
    assert leftovers == [], "processes left behind"
    report = tmp_path / ("report.json" if name == "run" else f"{name}.report.json")
    return out, err, json.loads(report.read_text())


def wait_started(workdir, proc, timeout=60.0):
    deadline = time.monotonic() + timeout
    while not (workdir / "started.json").exists():
        assert proc.poll() is None and time.monotonic() < deadline, "scenario time never started"
        time.sleep(0.1)


@pytest.mark.multiprocess
def test_a_fault_schedule_plays_on_the_live_network_and_never_aborts_it(tmp_path, up):
    schedule = tmp_path / "faults.toml"
    schedule.write_text("""
[[fault]]
at_s = 5
kind = "delay"
nodes = [0]
duration_s = 4
delay_ms = 100

[[fault]]
at_s = 6
kind = "freeze"
nodes = [1]
duration_s = 3

[[fault]]
at_s = 10
kind = "kill"
nodes = [3]

[[fault]]
at_s = 14
kind = "router_restart"
""")
    workdir, proc = up("--faults", str(schedule))
    out, err, report = finish(proc, tmp_path, workdir)
    assert proc.returncode == 0, err
    assert not report.get("partial"), report.get("why")
    delay, freeze, kill, router = report["faults"]
    assert all(f["ran_at_s"] is not None and "error" not in f for f in report["faults"]), report["faults"]
    assert delay["delayed"] > 0 and delay["dropped"] == 0
    assert freeze["ended_at_s"] - freeze["ran_at_s"] == pytest.approx(3.0, abs=1.0)  # the launcher polls; a busy host
    assert freeze["duplicates_after"] == 0
    assert report["gave_up"]["frozen"] == 1  # stopped 3 s, past 3/4 of the lease
    assert report["gave_up"]["others"] == 0
    # The neighbours heard the killed camera go at once; whatever it held was taken or ran out.
    assert kill["heard_gone_s"] is not None and kill["heard_gone_s"] < 1.0
    for held in kill["held"]:
        assert held["outcome"] != "kept by its camera", held
    assert report["stuck_scheduled"] == 0
    # The killed camera stays dead: the supervisor does not bring it back.
    assert not [e for e in report["supervision"] if e["child"] == "node 3"], report["supervision"]
    # After the router restart every node's link came back and camera TIMs flowed again.
    # down_s is the router process's own restart (a Python start-up, slower on a loaded host);
    # the goal is on the time from then until camera TIMs flow again.
    assert "down_s" in router, router  # absent: the router did not come back before the run ended
    assert router["down_s"] < 10.0 and router["reconnected_s"] is not None
    assert router["tims_resumed_s"] is not None and router["tims_resumed_s"] < 5.0, router
    assert "faults 4 of 4 run" in out


@pytest.mark.multiprocess
def test_a_node_that_dies_is_started_again_and_rejoins(tmp_path, up):
    workdir, proc = up(duration=20)
    wait_started(workdir, proc)
    time.sleep(2.0)
    (pid,) = subprocess.run(["pgrep", "-f", f"{workdir}/cam1.toml"], capture_output=True,
                            text=True).stdout.split()
    os.kill(int(pid), signal.SIGKILL)
    out, err, report = finish(proc, tmp_path, workdir)
    assert proc.returncode == 0, err
    assert "node 1 exited with code -9; starting it again" in err
    assert [(e["child"], e["what"], e["code"]) for e in report["supervision"]] == [
        ("node 1", "died", -9), ("node 1", "restarted", None)]
    assert not report.get("partial")
    # The restarted node heard its neighbours (its stats are from its second life).
    stats = json.loads((workdir / "cam1.stats.json").read_text())
    assert stats["neighbours_seen"] == [0, 2, 3] and stats["received"].get("tim", 0) > 0, stats


@pytest.mark.multiprocess
def test_acn_up_secure_runs_the_network_with_mutual_tls_and_keeps_strangers_out(tmp_path, up):
    """…and gives the report a plain ``acn up`` of the same seed gives (run alongside it)."""
    endpoint = f"tls/127.0.0.1:{free_tcp_port()}"
    # 32 s: the report counts the targets that have left the area, the first after about 25 s.
    workdir, proc = up("--secure", "--router", endpoint, duration=32)
    plain_dir, plain = up("--router", f"tcp/127.0.0.1:{free_tcp_port()}", duration=32, name="plain")
    assert wait_for_tcp(endpoint, 30.0)
    certs = workdir / "certs"
    # A client without a certificate, and one over plain TCP, are refused.
    with pytest.raises(zenoh.ZError):
        zenoh.open(zenoh_config("client", connect=[endpoint], tls=TlsSection(ca=str(certs / "ca.pem"), mutual=False))).close()
    with pytest.raises(zenoh.ZError):
        zenoh.open(zenoh_config("client", connect=["tcp/" + endpoint.removeprefix("tls/")])).close()
    out, err, report = finish(proc, tmp_path, workdir)
    assert proc.returncode == 0, err
    assert {"ca.pem", "cam-0.pem", "cam-0.key", "world.pem", "acl.json"} <= {p.name for p in certs.iterdir()}
    assert (certs / "cam-0.key").stat().st_mode & 0o077 == 0
    for k in range(4):  # the cameras talked to each other through the access-controlled router
        stats = json.loads((workdir / f"cam{k}.stats.json").read_text())
        assert stats["neighbours_seen"] == sorted(set(range(4)) - {k}) and stats["received"].get("tr", 0) > 0
    assert report["link"]["perceiver_received"] > 0 and not report.get("partial")
    # The same seed, the same world: the same targets exactly. Which of them a camera catches
    # hangs on real-time races (Zenoh delivery, asyncio timers late on a busy host, two runs
    # sharing it): two --secure runs of benchmarks/bench_attack.py with nothing else different
    # observed 18 and 24 of 64 targets at a load average of 16. So the observed may differ by
    # 2 targets or a fifth, whichever is more — what breaks under --secure (a denied key, a
    # refused link) costs far more; and neither run captures anything twice.
    _, plain_err, plain_report = finish(plain, tmp_path, plain_dir, name="plain")
    assert plain.returncode == 0, plain_err
    assert report["targets"] == plain_report["targets"] > 0
    tolerance = max(2, round(0.2 * plain_report["observed"]))
    assert abs(report["observed"] - plain_report["observed"]) <= tolerance, (report, plain_report)
    assert report["observed"] > 0
    assert report["duplicate_captures"] == plain_report["duplicate_captures"] == 0


def test_bad_fault_schedules_and_outputs_are_refused_before_anything_starts(tmp_path):
    """The first refusal from the real process (exit code, one line, no traceback); the others
    from the same command run in process."""
    bad = tmp_path / "bad.toml"
    bad.write_text('[[fault]]\nat_s = 5\nkind = "kill"\nnodes = [7]\n')
    words = ["up", "--grid", "2x2", "--duration", "20", "--warmup", "0", "--quiet"]
    run = subprocess.run([sys.executable, "-m", "acn_mw", *words, "--faults", str(bad)], capture_output=True,
                         text=True, timeout=60)
    assert run.returncode == 2 and "camera 7 is not in this network of 4 cameras" in run.stderr
    assert "Traceback" not in run.stderr
    bad.write_text('[[fault]]\nat_s = 5\nkind = "melt"\nnodes = [1]\n')
    run = acn_in_process(*words, "--faults", str(bad))
    assert run.returncode == 2 and "fault.0.kind" in run.stderr and "Traceback" not in run.stderr
    run = acn_in_process(*words, "--report", str(tmp_path / "missing" / "r.json"))
    assert run.returncode == 2 and "does not exist" in run.stderr and "Traceback" not in run.stderr
    run = acn_in_process(*words, "--secure", "--router", "tcp/127.0.0.1:7447")
    assert run.returncode == 2 and "--secure needs a tls/ endpoint" in run.stderr
    for lease, says in (("0.5", "greater than or equal to 1"), ("1.2", "must exceed 8/3 of timers.scheduler_s")):
        run = acn_in_process(*words, "--lease", lease)
        assert run.returncode == 2 and f"--lease {lease}: " in run.stderr and says in run.stderr, run.stderr
        assert "Traceback" not in run.stderr


def test_acn_up_lease_goes_into_every_nodes_config(tmp_path):
    import argparse

    from acn_mw.commands.up import _write_configs
    from acn_mw.config.base import load_toml
    from acn_mw.config.faults import FaultSchedule
    from acn_mw.config.node import NodeConfig
    from acn_mw.config.scenario import ScenarioConfig

    args = argparse.Namespace(lease=1.5, secure=False, network="acn", routers=1)
    _write_configs(args, ScenarioConfig(grid=2, area_m=40.0), FaultSchedule(), tmp_path, "tcp/127.0.0.1:7447")
    leases = {load_toml(NodeConfig, tmp_path / f"cam{k}.toml").zenoh.lease_s for k in range(4)}
    assert leases == {1.5}


def test_the_executor_kills_the_holder_it_picks_and_skips_when_none_holds(tmp_path):
    """``pick = "holder"`` on real processes: the camera the wire says holds the most targets is
    killed; a camera next to it is passed over; with nobody else holding, the kill is skipped."""
    from acn_mw.commands.launcher.children import Child
    from acn_mw.commands.launcher.executor import FaultExecutor
    from acn_mw.commands.launcher.supervisor import Supervisor
    from acn_mw.config.faults import FaultSchedule

    nodes = {k: Child(f"node {k}", [sys.executable, "-c", "import time; time.sleep(60)"], tmp_path / f"{k}.log")
             for k in range(4)}
    router = Child("router", [sys.executable, "-c", "import time; time.sleep(60)"], tmp_path / "router.log")
    supervisor = Supervisor()
    for child in (*nodes.values(), router):
        supervisor.add(child)
    holders = {10: 2, 11: 2, 12: 1}
    schedule = FaultSchedule(fault=[{"at_s": 0, "kind": "kill", "pick": "holder"},
                                    {"at_s": 1, "kind": "kill", "pick": "holder"}])
    executor = FaultExecutor(schedule, nodes, router, supervisor, "tcp/127.0.0.1:1", holders=lambda: holders,
                             neighbours={0: {1}, 1: {0, 2}, 2: {1, 3}, 3: {2}})
    try:
        executor.start(0.0)
        executor.poll(0.5)
        assert schedule.fault[0].nodes == [2] and executor.killed == {2}
        assert nodes[2].wait(5.0) == -signal.SIGKILL and nodes[1].alive()
        executor.poll(1.5)  # camera 1 holds one, but it is next to killed camera 2
        assert executor.records[1]["error"] == "no camera held a target" and schedule.fault[1].nodes == []
        assert executor.killed == {2} and nodes[1].alive()
    finally:
        for child in (*nodes.values(), router):
            child.signal(signal.SIGKILL)
            child.wait(5.0)
