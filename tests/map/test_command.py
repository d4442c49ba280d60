"""``acn map`` as a user runs it: a real process, a real Zenoh router on loopback, and a plain
eclipse-zenoh client standing in for a camera."""

import json
import signal
import socket
import subprocess
import sys
import time
import urllib.request

import pytest
import zenoh

from acn_mw.layer1_comm.wire import Heartbeat
from acn_mw.layer1_comm.zenoh_io.session import free_tcp_port, zenoh_config
from tests.in_process import acn_in_process


def acn_map(*args: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "acn_mw", "map", *args], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)


def finished(*args: str) -> tuple[int, str, str]:
    proc = acn_map(*args)
    out, err = proc.communicate(timeout=60)
    return proc.returncode, out, err


@pytest.fixture
def router():
    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    session = zenoh.open(zenoh_config("router", listen=[endpoint]))
    yield endpoint
    session.close()


def test_help():
    code, out, _ = finished("--help")
    assert code == 0 and "--router ENDPOINT" in out and "--captures DIR" in out


@pytest.mark.parametrize("args, named", [
    (["--router", "tcp/127.0.0.1:7447", "--listen", "localhost"], "--listen 'localhost'"),
    (["--router", "127.0.0.1:7447"], "--router '127.0.0.1:7447'"),
    (["--router", "tcp/127.0.0.1:7447", "--network", "a/b"], "--network 'a/b'"),
    (["--router", "tcp/127.0.0.1:7447", "--captures", "/no/such/dir"], "--captures '/no/such/dir'"),
])
def test_bad_flags_are_one_line_naming_them(args, named):
    """In process: ``--help`` and the unreachable router start the real one."""
    result = acn_in_process("map", *args)
    code, out, err = result.returncode, result.stdout, result.stderr
    assert code == 1 and out == ""
    assert err.count("\n") == 1 and err.startswith(f"acn map: {named}"), err


@pytest.mark.multiprocess
def test_an_unreachable_router_is_one_line():
    code, out, err = finished("--router", f"tcp/127.0.0.1:{free_tcp_port()}")
    assert code == 1 and out == "" and err.count("\n") == 1 and "cannot reach it" in err, err


@pytest.mark.multiprocess
def test_an_address_it_cannot_listen_on_is_one_line(router):
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        port = busy.getsockname()[1]
        code, out, err = finished("--router", router, "--listen", f"127.0.0.1:{port}")
    assert code == 1 and out == ""
    assert err.count("\n") == 1 and err.startswith(f"acn map: --listen '127.0.0.1:{port}': cannot listen"), err


def state(url: str) -> dict:
    with urllib.request.urlopen(url + "state.json", timeout=5) as reply:
        return json.loads(reply.read())


@pytest.mark.multiprocess
def test_it_hears_a_stranger_camera_and_stops_cleanly_on_sigterm(router):
    camera = zenoh.open(zenoh_config("client", connect=[router]))
    token = camera.liveliness().declare_token("acn/t9/node/5/alive")
    proc = acn_map("--router", router, "--network", "t9", "--listen", "127.0.0.1:0")
    try:
        url = proc.stdout.readline().strip()
        assert url.startswith("http://127.0.0.1:") and url.endswith("/"), url
        heartbeat = Heartbeat(5, 1, 0, 12_000, 7_000, 0, 4500, 4800, 10_000, 10_000, 5_000).encode()
        deadline = time.monotonic() + 20
        seen = {}
        while time.monotonic() < deadline:
            camera.put("acn/t9/hb/0_0/5", heartbeat)
            camera.put("acn/t9/hb/0_0/6", b"short")
            seen = state(url)
            if seen["cameras"] and seen["cameras"][0]["pose"] and seen["stats"]["errors"]:
                break
            time.sleep(0.2)
        cam = seen["cameras"][0]
        assert (cam["id"], cam["x"], cam["y"], cam["heading"], cam["alive"]) == (5, 12.0, 7.0, 45.0, True)
        assert seen["stats"]["received"]["alive"] == 1 and seen["stats"]["errors"]["hb"] >= 1
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(15) == 0
        assert "closed:" in proc.stderr.read()
    finally:
        proc.kill()
        proc.wait()
        token.undeclare()
        camera.close()


@pytest.mark.multiprocess
def test_acn_up_map_starts_the_map_beside_the_network_and_stops_it(tmp_path):
    workdir = tmp_path / "run"
    up = subprocess.Popen([sys.executable, "-m", "acn_mw", "up", "--grid", "2x2", "--area", "40", "--rate", "1",
                           "--duration", "12", "--warmup", "0", "--seed", "2", "--workdir", str(workdir), "--quiet",
                           "--network", "t8", "--map"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        lines = []
        while not (lines and "live map at" in lines[-1]):
            lines.append(up.stderr.readline())
            assert lines[-1], lines
        url = lines[-1].split("live map at ", 1)[1].strip()
        assert url.startswith("http://127.0.0.1:") and url.endswith("/")
        deadline = time.monotonic() + 30
        while len(state(url)["cameras"]) < 4:
            assert time.monotonic() < deadline, state(url)
            time.sleep(0.5)
        out, err = up.communicate(timeout=120)
    finally:
        up.kill()
    assert up.returncode == 0, err
    assert "TAR" in out
    assert "closed:" in (workdir / "map.log").read_text()
    leftovers = subprocess.run(["pgrep", "-f", str(workdir)], capture_output=True, text=True).stdout.split()
    assert leftovers == []
