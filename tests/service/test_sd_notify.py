"""sd_notify(3) over a real Unix datagram socket, as systemd binds it for a ``Type=notify`` service."""

import os
import socket
import time

import pytest

from acn_mw.service.sd_notify import Notifier, notify_address, watchdog_interval


@pytest.fixture
def manager(tmp_path):
    """The service manager's end: a bound datagram socket, like systemd's /run/systemd/notify."""
    path = str(tmp_path / "notify")
    sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
    sock.bind(path)
    sock.settimeout(2.0)
    yield path, sock
    sock.close()


def received(sock, timeout=0.2) -> list[str]:
    out = []
    sock.settimeout(timeout)
    while True:
        try:
            out.append(sock.recv(4096).decode())
        except TimeoutError:
            return out


def test_ready_status_stopping_reach_the_socket(manager):
    path, sock = manager
    notifier = Notifier({"NOTIFY_SOCKET": path})
    assert notifier.enabled and notifier.watchdog_s is None
    assert notifier.ready("camera 3: connected\nto tcp/127.0.0.1:7447")
    assert sock.recv(4096).decode() == "READY=1\nSTATUS=camera 3: connected to tcp/127.0.0.1:7447"
    notifier.status("IDLE")
    assert sock.recv(4096) == b"STATUS=IDLE"
    notifier.stopping()
    assert sock.recv(4096) == b"STOPPING=1\nSTATUS=stopping"
    notifier.close()


def test_abstract_namespace_socket():
    name = f"acn-test-{os.getpid()}-{time.monotonic_ns()}"
    sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
    sock.bind(b"\0" + name.encode())
    sock.settimeout(2.0)
    try:
        assert notify_address("@" + name) == b"\0" + name.encode()
        Notifier({"NOTIFY_SOCKET": "@" + name}).ready("up")
        assert sock.recv(4096).startswith(b"READY=1\n")
    finally:
        sock.close()


def test_watchdog_pings_at_half_the_interval(manager):
    path, sock = manager
    notifier = Notifier({"NOTIFY_SOCKET": path, "WATCHDOG_USEC": "200000"})
    assert notifier.watchdog_s == 0.2
    started = time.monotonic()
    while time.monotonic() - started < 0.55:  # a loop turning every 10 ms
        notifier.watchdog()
        time.sleep(0.01)
    pings = received(sock)
    assert set(pings) == {"WATCHDOG=1"} and 5 <= len(pings) <= 7, pings  # every 0.1 s: 0, 0.1 … 0.5


def test_watchdog_meant_for_another_process_is_not_pinged(manager):
    path, sock = manager
    assert watchdog_interval({"WATCHDOG_USEC": "1000000", "WATCHDOG_PID": str(os.getpid())}, os.getpid()) == 1.0
    notifier = Notifier({"NOTIFY_SOCKET": path, "WATCHDOG_USEC": "1000000", "WATCHDOG_PID": str(os.getpid() + 1)})
    assert notifier.watchdog_s is None
    notifier.watchdog()
    assert received(sock) == []
    assert watchdog_interval({"WATCHDOG_USEC": "0"}, 1) is None
    assert watchdog_interval({"WATCHDOG_USEC": "soon"}, 1) is None


def test_outside_systemd_nothing_is_sent():
    notifier = Notifier({})
    assert not notifier.enabled and not notifier.ready("up")
    notifier.watchdog()  # no socket, no error
    assert notify_address("vsock:2:1234") is None and notify_address("") is None


def test_a_vanished_manager_is_logged_once_never_raised(tmp_path, caplog):
    notifier = Notifier({"NOTIFY_SOCKET": str(tmp_path / "gone"), "WATCHDOG_USEC": "1"})
    assert not notifier.ready("up")
    assert not notifier.stopping()
    warnings = [r for r in caplog.records if "cannot notify systemd" in r.getMessage()]
    assert len(warnings) == 1


def test_a_manager_that_stops_reading_never_blocks_the_daemon(manager):
    # A datagram socket's queue holds a few messages (net.unix.max_dgram_qlen, 10 by default);
    # past that a blocking sendto would hang the node's loop.
    path, sock = manager
    notifier = Notifier({"NOTIFY_SOCKET": path})
    started = time.monotonic()
    sent = [notifier.status(f"turn {k}") for k in range(500)]
    assert time.monotonic() - started < 2.0
    assert sent[0] and not sent[-1]
    notifier.close()
