"""systemd's notification protocol, sd_notify(3), without libsystemd.

A service of ``Type=notify`` gets ``$NOTIFY_SOCKET``, the address of a Unix datagram socket
(a path, or ``@name`` in the abstract namespace), and sends it newline-separated
``VARIABLE=value`` assignments, one datagram each: ``READY=1`` when start-up is complete,
``STATUS=…`` a line for ``systemctl status``, ``STOPPING=1`` when it begins to shut down and,
with ``WatchdogSec=`` set, ``WATCHDOG=1`` at least every ``$WATCHDOG_USEC`` microseconds, or
systemd kills and (with ``Restart=on-failure``) restarts it. systemd recommends pinging at
half that interval; ``$WATCHDOG_PID``, when set, names the one process meant to ping.

Outside systemd (no ``$NOTIFY_SOCKET``) every call does nothing, so the daemons call it
unconditionally. A notification that cannot be sent is logged once and never raised: the
camera goes on working whatever becomes of its service manager.
"""

from __future__ import annotations

import logging
import os
import socket
import time
from collections.abc import Mapping

log = logging.getLogger("acn.sd_notify")


def notify_address(value: str | None) -> str | bytes | None:
    """``$NOTIFY_SOCKET`` as a socket address: a path, the abstract ``\\0name`` for ``@name``, or
    None (unset, empty, or a kind this module does not speak, such as ``vsock:``)."""
    if not value:
        return None
    if value.startswith("@"):
        return b"\0" + value[1:].encode()
    if value.startswith("/"):
        return value
    log.warning("NOTIFY_SOCKET=%r is not a Unix socket address: systemd will not be notified", value)
    return None


def watchdog_interval(environ: Mapping[str, str], pid: int) -> float | None:
    """``$WATCHDOG_USEC`` in seconds, or None when there is no watchdog for process ``pid``."""
    usec = environ.get("WATCHDOG_USEC", "")
    owner = environ.get("WATCHDOG_PID", "")
    if not usec.isdigit() or int(usec) == 0:
        return None
    if owner and (not owner.isdigit() or int(owner) != pid):
        return None
    return int(usec) / 1e6


class Notifier:
    """One daemon's channel to systemd; every method is a no-op outside systemd."""

    def __init__(self, environ: Mapping[str, str] | None = None):
        env = os.environ if environ is None else environ
        self.address = notify_address(env.get("NOTIFY_SOCKET"))
        self.watchdog_s = watchdog_interval(env, os.getpid()) if self.address is not None else None
        """The watchdog's interval (s), or None: then :meth:`watchdog` sends nothing."""
        self._socket: socket.socket | None = None
        self._failed = False
        self._next_ping = 0.0

    @property
    def enabled(self) -> bool:
        return self.address is not None

    def send(self, *assignments: str) -> bool:
        """One datagram of ``VARIABLE=value`` lines; True when it was sent."""
        if self.address is None:
            return False
        try:
            if self._socket is None:
                # Non-blocking: a manager that stops reading must not stall the daemon's loop.
                self._socket = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM | socket.SOCK_CLOEXEC
                                             | socket.SOCK_NONBLOCK)
            self._socket.sendto("\n".join(assignments).encode(), self.address)
        except OSError as exc:
            if not self._failed:
                log.warning("cannot notify systemd at %r: %s (further failures are not logged)", self.address, exc)
            self._failed = True
            return False
        return True

    def ready(self, status: str) -> bool:
        """Start-up is complete (``Type=notify`` services are *active* from here on)."""
        return self.send("READY=1", _status(status))

    def status(self, status: str) -> bool:
        return self.send(_status(status))

    def stopping(self, status: str = "stopping") -> bool:
        return self.send("STOPPING=1", _status(status))

    def watchdog(self) -> None:
        """Call on every turn of the daemon's loop: pings at half the watchdog interval."""
        if self.watchdog_s is None:
            return
        now = time.monotonic()
        if now >= self._next_ping:
            self._next_ping = now + self.watchdog_s / 2
            self.send("WATCHDOG=1")

    def close(self) -> None:
        if self._socket is not None:
            self._socket.close()
            self._socket = None


def _status(text: str) -> str:
    return "STATUS=" + " ".join(text.split())
