"""Opening Zenoh sessions the way DESIGN.md §2 says: a router, or clients/peers of it.

Multicast scouting is off unless asked for, so a network on loopback finds exactly the
endpoints it was given and never a stranger's router. ``wait_for_tcp`` lets a launcher know a
router is up before it starts the processes that connect to it.
"""

from __future__ import annotations

import json
import socket
import time

import zenoh

from acn_mw.config.node import ZenohSection


def zenoh_config(mode: str, listen: list[str] = (), connect: list[str] = (), multicast_scouting: bool = False,
                 shared_memory: bool | None = None) -> zenoh.Config:
    """``shared_memory``: force Zenoh's shared-memory transport on or off (None: its default)."""
    conf = zenoh.Config()
    if shared_memory is not None:
        conf.insert_json5("transport/shared_memory/enabled", json.dumps(shared_memory))
    conf.insert_json5("mode", json.dumps(mode))
    if listen:
        conf.insert_json5("listen/endpoints", json.dumps(list(listen)))
    if connect:
        conf.insert_json5("connect/endpoints", json.dumps(list(connect)))
    conf.insert_json5("scouting/multicast/enabled", json.dumps(bool(multicast_scouting)))
    return conf


def open_session(section: ZenohSection) -> zenoh.Session:
    """A node's or the world's session, from its ``[zenoh]`` config section."""
    return zenoh.open(zenoh_config(section.mode, section.listen, section.connect, section.multicast_scouting))


def tcp_host_port(endpoint: str) -> tuple[str, int] | None:
    """``tcp/HOST:PORT`` → (HOST, PORT); None for other protocols."""
    if not endpoint.startswith("tcp/"):
        return None
    host, _, port = endpoint[4:].rpartition(":")
    try:
        return host.strip("[]"), int(port)
    except ValueError:
        return None


def wait_for_tcp(endpoint: str, timeout_s: float) -> bool:
    """Whether something accepts connections at a ``tcp/`` endpoint within ``timeout_s``."""
    target = tcp_host_port(endpoint)
    if target is None:
        return True
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        try:
            with socket.create_connection(target, timeout=0.2):
                return True
        except OSError:
            time.sleep(0.05)
    return False


def free_tcp_port(host: str = "127.0.0.1") -> int:
    """A TCP port nothing listens on right now (the OS picks it)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind((host, 0))
        return s.getsockname()[1]
