"""Opening Zenoh sessions the way DESIGN.md §2 says: a router, or clients/peers of it.

Multicast scouting is off unless asked for, so a network on loopback finds exactly the
endpoints it was given and never a stranger's router. With ``[zenoh.tls]`` the links are
Zenoh's TLS with mutual authentication, and a router may enforce an access control list
(:mod:`.acl`) on the common names of its clients' certificates (DESIGN.md §12).
``wait_for_tcp`` lets a launcher know a router is up before it starts the processes that
connect to it.

Reconnection: a session that loses its router (or another router its ``connect`` endpoint)
keeps dialling it, first after :data:`RETRY_INIT_MS`, then doubling up to ``retry_max_s``
(Zenoh's ``connect/retry``; its own default, 1 s up to 4 s, left a network deaf for up to 4 s
after its router was back). Declarations — subscriptions, liveliness tokens — come back with
the link.
"""

from __future__ import annotations

import json
import socket
import time

import zenoh

from acn_mw.config.node import ZenohSection
from acn_mw.config.tls import TlsSection


RETRY_INIT_MS = 100


def zenoh_config_dict(mode: str, listen: list[str] = (), connect: list[str] = (), multicast_scouting: bool = False,
                      shared_memory: bool | None = None, tls: TlsSection | None = None,
                      access_control: dict | None = None, retry_max_s: float = 0.5,
                      lease_s: float | None = None) -> dict:
    """The Zenoh configuration (its JSON5 schema, Zenoh ≥ 1.0) of one session, as a dict.

    ``shared_memory``: force Zenoh's shared-memory transport on or off (None: its default);
    ``tls``: ``transport/link/tls``, the device's certificate serving both the listening and
    the connecting side (paths as given: Zenoh reads them from the working directory);
    ``access_control``: a router's ACL (:func:`.acl.network_acl`); ``retry_max_s``: the longest
    wait between two attempts to reach a lost ``connect`` endpoint; ``lease_s``: Zenoh's
    ``transport/link/tx/lease`` (None: its default, 10 s)."""
    conf: dict = {"mode": mode, "scouting": {"multicast": {"enabled": bool(multicast_scouting)}}}
    if listen:
        conf["listen"] = {"endpoints": list(listen)}
    if connect:
        retry_max_ms = max(RETRY_INIT_MS, round(retry_max_s * 1000))
        conf["connect"] = {"endpoints": list(connect),
                           "retry": {"period_init_ms": RETRY_INIT_MS, "period_max_ms": retry_max_ms,
                                     "period_increase_factor": 2}}
    transport: dict = {}
    if shared_memory is not None:
        transport["shared_memory"] = {"enabled": shared_memory}
    if tls is not None:
        link_tls = {"root_ca_certificate": tls.ca, "enable_mtls": tls.mutual,
                    "verify_name_on_connect": tls.verify_name, "close_link_on_expiration": tls.close_on_expiry}
        if tls.certificate is not None:
            link_tls |= {"listen_certificate": tls.certificate, "listen_private_key": tls.key,
                         "connect_certificate": tls.certificate, "connect_private_key": tls.key}
        transport["link"] = {"tls": link_tls}
    if lease_s is not None:
        transport.setdefault("link", {})["tx"] = {"lease": round(lease_s * 1000)}
    if transport:
        conf["transport"] = transport
    if access_control is not None:
        conf["access_control"] = access_control
    return conf


def zenoh_config(mode: str, listen: list[str] = (), connect: list[str] = (), multicast_scouting: bool = False,
                 shared_memory: bool | None = None, tls: TlsSection | None = None,
                 access_control: dict | None = None, retry_max_s: float = 0.5,
                 lease_s: float | None = None) -> zenoh.Config:
    """:func:`zenoh_config_dict` as a ``zenoh.Config``; ``zenoh.ZError`` names what Zenoh refuses."""
    return zenoh.Config.from_json5(json.dumps(zenoh_config_dict(
        mode, listen, connect, multicast_scouting, shared_memory, tls, access_control, retry_max_s, lease_s)))


def open_session(section: ZenohSection) -> zenoh.Session:
    """A node's or the world's session, from its ``[zenoh]`` config section."""
    return zenoh.open(zenoh_config(section.mode, section.listen, section.connect, section.multicast_scouting,
                                   tls=section.tls, retry_max_s=section.reconnect_max_s, lease_s=section.lease_s))


def tcp_host_port(endpoint: str) -> tuple[str, int] | None:
    """``tcp/HOST:PORT`` or ``tls/HOST:PORT`` (TLS runs over TCP) → (HOST, PORT); None for other
    protocols."""
    if not endpoint.startswith(("tcp/", "tls/")):
        return None
    host, _, port = endpoint[4:].rpartition(":")
    try:
        return host.strip("[]"), int(port)
    except ValueError:
        return None


def wait_for_tcp(endpoint: str, timeout_s: float) -> bool:
    """Whether something accepts TCP connections at a ``tcp/`` or ``tls/`` endpoint within
    ``timeout_s`` (for a ``tls/`` one: the socket only, no handshake)."""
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
