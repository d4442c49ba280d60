"""``acn up --routers 2``: a 2×2 network split across two linked routers, as two sites run it.

The cameras of one column connect to router 0, the others to router 1; the border between the
sites runs between the columns, so every camera's neighbours on the other side are heard only
through the routers' link. A plain eclipse-zenoh client of router 1 (not the project's code)
watches what crosses it; the report is checked against ``acn sim`` of the same scenario, as a
one-router run is."""

import json
import subprocess
import sys
import threading
import time
import tomllib

import pytest

from acn_mw.commands import up_mesh
from acn_mw.config.scenario import ScenarioConfig
from acn_mw.layer1_comm.zenoh_io.session import free_tcp_port, wait_for_tcp
from acn_mw.sim.simulation import simulate
from tests.test_launch import plain_subscriber


def test_sites_split_the_area_by_x():
    assert up_mesh.sites(ScenarioConfig(grid=2, area_m=40.0), 2) == [0, 1, 0, 1]
    assert up_mesh.sites(ScenarioConfig(grid=3, area_m=75.0), 2) == [0, 1, 1] * 3
    assert up_mesh.sites(ScenarioConfig(grid=3, area_m=75.0), 3) == [0, 1, 2] * 3
    assert up_mesh.sites(ScenarioConfig(grid=3, area_m=75.0), 1) == [0] * 9


def test_router_k_connects_to_the_routers_before_it():
    listen = ["tcp/127.0.0.1:1", "tcp/127.0.0.1:2", "tcp/127.0.0.1:3"]
    assert up_mesh.router_argv("py", 0, listen)[-2:] == ["--listen", listen[0]]
    assert up_mesh.router_argv("py", 2, listen)[4:] == ["--listen", listen[2], "--connect", listen[0],
                                                        "--connect", listen[1]]


def test_bad_router_count_is_refused(capsys):
    from acn_mw.commands import main

    assert main(["up", "--routers", "0"]) == 2
    assert "--routers 0" in capsys.readouterr().err


@pytest.mark.slow
@pytest.mark.multiprocess
def test_up_2x2_over_two_routers(tmp_path):
    workdir = tmp_path / "run"
    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    flags = ["--grid", "2x2", "--area", "40", "--rate", "1.5", "--duration", "32", "--warmup", "0", "--seed", "3"]
    argv = [sys.executable, "-m", "acn_mw", "up", *flags, "--routers", "2", "--router", endpoint,
            "--workdir", str(workdir), "--report", str(tmp_path / "report.json"), "--quiet", "--network", "mesh"]
    up = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    seen: list = []
    stop = threading.Event()
    try:
        assert wait_for_tcp(endpoint, 30.0), "router 0 never came up"
        deadline = time.monotonic() + 30.0
        while not (workdir / "cam1.toml").exists() and time.monotonic() < deadline:
            time.sleep(0.1)
        site1 = tomllib.loads((workdir / "cam1.toml").read_text())["zenoh"]["connect"][0]
        assert site1 != endpoint and wait_for_tcp(site1, 30.0), "router 1 never came up"
        watcher = threading.Thread(target=plain_subscriber, args=(site1, seen, stop), daemon=True)
        watcher.start()
        out, err = up.communicate(timeout=150)
    finally:
        stop.set()
        up.kill()
    assert up.returncode == 0, err
    # Column x = 10 m on router 0, column x = 30 m on router 1.
    for k in range(4):
        zenoh = tomllib.loads((workdir / f"cam{k}.toml").read_text())["zenoh"]
        assert zenoh["connect"] == [endpoint if k in (0, 2) else site1]
    # Every camera heard the other three, two of them across the routers' link; the world's
    # requests (on router 0) reached the cameras of router 1; nothing was lost or undecodable.
    for k in range(4):
        stats = json.loads((workdir / f"cam{k}.stats.json").read_text())
        assert stats["neighbours_seen"] == sorted(set(range(4)) - {k}), stats
        assert stats["received"]["tr"] > 0 and stats["decode_errors"] == {}
    # A stranger on router 1 hears the heartbeats of router 0's cameras.
    heard = {key.rsplit("/", 1)[1] for key, size in seen if key.startswith("acn/mesh/hb/") and size == 40}
    assert heard == {"0", "1", "2", "3"}, heard
    # The report agrees with the simulator's, as a one-router run does: the same targets, the
    # same captures within the live network's timing noise, none twice.
    report = json.loads((tmp_path / "report.json").read_text())
    sim = simulate(ScenarioConfig(grid=2, area_m=40.0, rate=1.5, duration_s=32.0, warmup_s=0.0, seed=3))
    assert report["targets"] == sim["targets"] > 0
    assert abs(report["observed"] - sim["observed"]) <= 1, (report, sim)
    assert report["duplicate_captures"] == 0 and report["link"]["c2c_dropped"] == 0
    time.sleep(0.5)
    leftovers = subprocess.run(["pgrep", "-f", str(workdir)], capture_output=True, text=True).stdout.split()
    assert leftovers == []
