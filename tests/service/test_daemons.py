"""The daemons as systemd runs them (``Type=notify``): real processes given ``$NOTIFY_SOCKET`` (and
``$WATCHDOG_USEC``), a real datagram socket as systemd's end. READY comes after the start, the
node's watchdog pings keep coming while it runs, STOPPING on SIGTERM; a start that fails never
says READY."""

import signal
import socket
import subprocess
import sys
import threading
import time
import urllib.request

import pytest

from acn_mw.config.base import to_toml
from acn_mw.layer1_comm.zenoh_io.session import free_tcp_port, wait_for_tcp
from acn_mw.sim.people_video import crossing_scene, write_clip

from ..test_node import write_node


class Manager(threading.Thread):
    """systemd's end of one service's notify socket."""

    def __init__(self, path):
        super().__init__(daemon=True)
        self.path = str(path)
        self.sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
        self.sock.bind(self.path)
        self.sock.settimeout(0.1)
        self.got: list[tuple[float, str]] = []
        self.done = threading.Event()
        self.start()

    def run(self):
        while not self.done.is_set():
            try:
                self.got.append((time.monotonic(), self.sock.recv(4096).decode()))
            except TimeoutError:
                pass
        self.sock.close()

    def wait_for(self, prefix: str, timeout: float) -> float | None:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            for t, message in list(self.got):
                if message.startswith(prefix):
                    return t
            time.sleep(0.05)
        return None

    def messages(self) -> list[str]:
        return [m for _, m in self.got]

    def close(self):
        self.done.set()
        self.join(5)


def spawn(argv, manager, **env):
    import os

    environ = dict(os.environ, NOTIFY_SOCKET=manager.path, **env)
    return subprocess.Popen(argv, env=environ, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


@pytest.mark.multiprocess
def test_router_node_and_perceiver_under_type_notify(tmp_path):
    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    managers = {name: Manager(tmp_path / f"{name}.notify") for name in ("router", "node", "bad", "perceiver")}
    router = spawn([sys.executable, "-m", "acn_mw", "router", "--listen", endpoint], managers["router"])
    procs = [router]
    try:
        assert managers["router"].wait_for("READY=1", 60), router
        assert wait_for_tcp(endpoint, 1.0)  # READY means it listens
        port = free_tcp_port()
        node = spawn([sys.executable, "-m", "acn_mw.commands.node", "--id", "0", "--config",
                      str(write_node(tmp_path, 0, endpoint)), "--metrics", f"127.0.0.1:{port}"],
                     managers["node"], WATCHDOG_USEC="1000000")
        procs.append(node)
        ready = managers["node"].wait_for("READY=1", 60)
        assert ready is not None
        with urllib.request.urlopen(f"http://127.0.0.1:{port}/metrics", timeout=10) as response:
            assert b"acn_scheduler_runs_total" in response.read()  # READY means the page is up too
        # A second node on the same metrics port cannot start: one line, exit 1, never READY.
        bad = spawn([sys.executable, "-m", "acn_mw.commands.node", "--id", "1", "--config",
                     str(write_node(tmp_path, 1, endpoint)), "--metrics", f"127.0.0.1:{port}"], managers["bad"])
        out_bad = bad.communicate(timeout=60)[0]
        assert bad.returncode == 1 and f"cannot start: metrics: cannot listen on 127.0.0.1:{port}" in out_bad
        assert "Traceback" not in out_bad and not any(m.startswith("READY") for m in managers["bad"].messages())

        clip = write_clip(crossing_scene(), tmp_path / "walkers.avi", 10.0, 4.0)
        config = tmp_path / "p3.toml"
        config.write_text(to_toml({"id": 3, "zenoh": {"connect": [endpoint]},
                                   "source": {"uri": str(clip), "fps": 10.0, "as_live": True, "loop": True},
                                   "homography": {"matrix": crossing_scene().camera.homography.tolist()},
                                   "metrics": {"listen": f"127.0.0.1:{free_tcp_port()}"}}))
        perceiver = spawn([sys.executable, "-m", "acn_mw", "perceiver", "--id", "3", "--config", str(config)],
                          managers["perceiver"])
        procs.append(perceiver)
        assert managers["perceiver"].wait_for("READY=1\nSTATUS=perceiver 3: publishing on acn/acn/tr/3", 60)

        time.sleep(3.0)
        pings = [t for t, m in managers["node"].got if m == "WATCHDOG=1" and t >= ready]
        assert len(pings) >= 5, managers["node"].messages()  # every 0.5 s (half of WATCHDOG_USEC)
        for proc in (perceiver, node, router):
            proc.send_signal(signal.SIGTERM)
            out = proc.communicate(timeout=30)[0]
            assert proc.returncode == 0, out
    finally:
        for proc in procs:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
        for manager in managers.values():
            manager.close()
    for name in ("router", "node", "perceiver"):
        messages = managers[name].messages()
        assert messages[-1].startswith("STOPPING=1"), (name, messages)
        assert [m for m in messages if m.startswith("READY=1")] == [messages[0]], (name, messages)
