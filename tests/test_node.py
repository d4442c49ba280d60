"""``acn-node`` as a real process: config errors, liveliness, heartbeats, SIGTERM, injected loss, no frames."""

import json
import signal
import subprocess
import sys
import threading
import time

import pytest
import zenoh

from acn_mw.config.base import to_toml
from acn_mw.config.grid import node_config
from acn_mw.config.node import ActuatorSection, FaultSection, ZenohSection
from acn_mw.config.scenario import ScenarioConfig
from acn_mw.layer1_comm.zenoh_io.session import free_tcp_port, wait_for_tcp, zenoh_config


def write_node(tmp_path, k, endpoint, **faults):
    cfg = node_config(ScenarioConfig(grid=2, area_m=50.0), k, network="tn",
                      zenoh=ZenohSection(connect=[endpoint]))
    cfg = cfg.model_copy(update={"actuator": ActuatorSection(driver="none"),
                                 "faults": FaultSection(**faults) if faults else cfg.faults})
    path = tmp_path / f"cam{k}.toml"
    path.write_text(to_toml(cfg.model_dump(mode="json")))
    return path


def node(path, k, stats):
    return subprocess.Popen([sys.executable, "-m", "acn_mw.commands.node", "--id", str(k), "--config", str(path),
                             "--stats", str(stats)], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def test_bad_config_is_named(tmp_path):
    path = write_node(tmp_path, 0, "tcp/127.0.0.1:7447")
    path.write_text(path.read_text().replace("scheduler_s", "schedular_s"))
    result = subprocess.run([sys.executable, "-m", "acn_mw.commands.node", "--id", "0", "--config", str(path)],
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 2 and "timers.schedular_s" in result.stderr and "Traceback" not in result.stderr
    result = subprocess.run([sys.executable, "-m", "acn_mw.commands.node", "--id", "5", "--config",
                             str(write_node(tmp_path, 0, "tcp/127.0.0.1:7447"))], capture_output=True, text=True,
                            timeout=60)
    assert result.returncode == 2 and "--id 5" in result.stderr


@pytest.mark.multiprocess
def test_liveliness_heartbeats_sigterm_and_loss(tmp_path):
    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    router = subprocess.Popen([sys.executable, "-m", "acn_mw", "router", "--listen", endpoint],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        assert wait_for_tcp(endpoint, 30.0)
        session = zenoh.open(zenoh_config("client", connect=[endpoint]))
        tokens, beats = [], []
        lock = threading.Lock()

        def on_token(s):
            with lock:
                tokens.append((str(s.key_expr), s.kind))

        liveliness = session.liveliness().declare_subscriber("acn/tn/node/*/alive", on_token, history=True)
        hb_sub = session.declare_subscriber("acn/tn/hb/**", lambda s: beats.append((str(s.key_expr), len(s.payload.to_bytes()))))
        a = node(write_node(tmp_path, 0, endpoint), 0, tmp_path / "a.json")
        b = node(write_node(tmp_path, 1, endpoint, loss_c2c=1.0, seed=5), 1, tmp_path / "b.json")
        deadline = time.monotonic() + 40
        while time.monotonic() < deadline and len({k for k, _ in beats}) < 2:
            time.sleep(0.2)
        time.sleep(3.0)  # a couple of heartbeat periods
        a.send_signal(signal.SIGTERM)
        out_a = a.communicate(timeout=30)[0]
        b.send_signal(signal.SIGINT)
        out_b = b.communicate(timeout=30)[0]
        time.sleep(0.5)
        with lock:
            seen = list(tokens)
        liveliness.undeclare()
        hb_sub.undeclare()
        session.close()
    finally:
        router.terminate()
        router.wait(10)
    assert a.returncode == 0, out_a
    assert b.returncode == 0, out_b
    assert "node 0 INFO" in out_a  # every log record names the node
    assert ("acn/tn/node/0/alive", zenoh.SampleKind.PUT) in seen
    assert ("acn/tn/node/0/alive", zenoh.SampleKind.DELETE) in seen  # withdrawn on SIGTERM
    assert {n for _, n in beats} == {40} and {"acn/tn/hb/0_0/0", "acn/tn/hb/1_0/1"} <= {k for k, _ in beats}
    stats_a = json.loads((tmp_path / "a.json").read_text())
    stats_b = json.loads((tmp_path / "b.json").read_text())
    assert stats_a["neighbours_seen"] == [1]  # heard node 1
    # No frames (the grid's [frames] source = "none"): no clock task, no sync traffic, clock untouched.
    assert stats_a["sync"] is None and "sync" not in stats_a["sent"] and "sync" not in stats_a["received"]
    assert stats_a["clock"] == {"offset_s": 0.0, "rate": 1.0}
    assert stats_b["neighbours_seen"] == []  # 100 % camera-to-camera loss: heard nobody
    assert stats_b["dropped_by_loss"]["hb"] == stats_b["received"]["hb"] > 0
