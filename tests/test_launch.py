"""``acn up`` end to end: router, world and a 2×2 network as real OS processes on loopback,
watched by a plain eclipse-zenoh subscriber that is not the project's code."""

import json
import subprocess
import sys
import threading
import time

import pytest
import zenoh

from acn_mw.layer1_comm.zenoh_io.session import free_tcp_port, wait_for_tcp


def plain_subscriber(endpoint: str, seen: list, stop: threading.Event) -> None:
    conf = zenoh.Config()
    conf.insert_json5("mode", '"client"')
    conf.insert_json5("connect/endpoints", json.dumps([endpoint]))
    conf.insert_json5("scouting/multicast/enabled", "false")
    session = zenoh.open(conf)
    sub = session.declare_subscriber("acn/**", lambda s: seen.append((str(s.key_expr), len(s.payload.to_bytes()))))
    stop.wait()
    sub.undeclare()
    session.close()


@pytest.mark.multiprocess
def test_up_2x2_on_loopback(tmp_path):
    workdir = tmp_path / "run"
    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    # 40 m square: a_r = 10 m; targets cross in 27 s, so a 32 s run counts those entering early.
    argv = [sys.executable, "-m", "acn_mw", "up", "--grid", "2x2", "--area", "40", "--rate", "1.5",
            "--duration", "32", "--warmup", "0", "--seed", "3", "--router", endpoint, "--workdir", str(workdir),
            "--report", str(tmp_path / "report.json"), "--quiet", "--network", "t1"]
    up = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    seen: list = []
    stop = threading.Event()
    assert wait_for_tcp(endpoint, 30.0), "the router never came up"
    watcher = threading.Thread(target=plain_subscriber, args=(endpoint, seen, stop), daemon=True)
    watcher.start()
    try:
        out, err = up.communicate(timeout=120)
    finally:
        stop.set()
        up.kill()
    watcher.join(10)
    assert up.returncode == 0, err
    report = json.loads((tmp_path / "report.json").read_text())
    # Targets were captured, none twice (no loss).
    assert report["targets"] > 0 and report["observed"] > 0, report
    assert report["duplicate_captures"] == 0 and report["captures_per_target"] == 1.0
    assert report["link"]["c2c_dropped"] == 0 and report["link"]["perceiver_received"] > 0
    # Every node found the other three through heartbeats.
    for k in range(4):
        stats = json.loads((workdir / f"cam{k}.stats.json").read_text())
        assert stats["neighbours_seen"] == sorted(set(range(4)) - {k}), stats
        assert stats["decode_errors"] == {}
    # The documented keys and sizes, as a stranger to the code sees them.
    heartbeats = [(k, n) for k, n in seen if k.startswith("acn/t1/hb/")]
    requests = [(k, n) for k, n in seen if k.startswith("acn/t1/tr/")]
    camera_tims = [(k, n) for k, n in seen if k.startswith("acn/t1/tim/")]
    assert heartbeats and {n for _, n in heartbeats} == {40}
    # Each in the cell of its center of movement (cell side = transmission range = 30 m).
    assert {k for k, _ in heartbeats} == {"acn/t1/hb/0_0/0", "acn/t1/hb/1_0/1", "acn/t1/hb/0_1/2", "acn/t1/hb/1_1/3"}
    assert requests and {n for _, n in requests} == {30}
    assert camera_tims and {n for _, n in camera_tims} == {30}
    # Nothing is left running.
    time.sleep(0.5)
    leftovers = subprocess.run(["pgrep", "-f", str(workdir)], capture_output=True, text=True).stdout.split()
    assert leftovers == []
