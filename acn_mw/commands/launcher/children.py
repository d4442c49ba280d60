"""One child process of ``acn up``: started (and started again) with the same command line, its
output appended to one log file, signalled and stopped by its launcher.

Every child gets SIGTERM when the launching process dies, however it dies (Linux's
parent-death signal, set between fork and exec; the ``prctl`` function is looked up before
any fork, so the child only calls it).
"""

from __future__ import annotations

import ctypes
import signal
import subprocess
import sys
from pathlib import Path

PR_SET_PDEATHSIG = 1

try:
    _prctl = ctypes.CDLL("libc.so.6", use_errno=True).prctl if sys.platform.startswith("linux") else None
except OSError:
    _prctl = None


def _die_with_parent() -> None:
    """In the child: get SIGTERM when the launching process dies."""
    _prctl(PR_SET_PDEATHSIG, signal.SIGTERM)


class Child:
    """A named child process; :meth:`start` runs ``argv`` again after it ended."""

    def __init__(self, name: str, argv: list[str], log_path: Path, start: bool = True):
        self.name, self.argv, self.log_path = name, argv, log_path
        self.proc: subprocess.Popen | None = None
        self.starts = 0
        if start:
            self.start()

    def start(self) -> None:
        """Start (again): the first start begins the log anew, later ones append to it."""
        with self.log_path.open("ab" if self.starts else "wb") as log:
            self.proc = subprocess.Popen(self.argv, stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                         preexec_fn=_die_with_parent if _prctl is not None else None)
        self.starts += 1

    @property
    def pid(self) -> int | None:
        return None if self.proc is None else self.proc.pid

    @property
    def returncode(self) -> int | None:
        return None if self.proc is None else self.proc.returncode

    def alive(self) -> bool:
        return self.proc is not None and self.proc.poll() is None

    def signal(self, signum: int) -> bool:
        """Send ``signum`` if the process runs; whether it was sent."""
        if not self.alive():
            return False
        try:
            self.proc.send_signal(signum)
        except ProcessLookupError:
            return False
        return True

    def tail(self, lines: int = 15) -> str:
        try:
            text = self.log_path.read_text(encoding="utf-8", errors="replace").splitlines()
        except OSError:
            return ""
        return "\n".join("    " + line for line in text[-lines:])

    def terminate(self) -> None:
        if self.alive():
            self.signal(signal.SIGCONT)  # a frozen process cannot act on SIGTERM
            self.signal(signal.SIGTERM)

    def wait(self, timeout: float) -> int | None:
        """The exit code, or None when it had to be killed after ``timeout`` s."""
        if self.proc is None:
            return None
        try:
            return self.proc.wait(timeout)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
            return None


def stop(children: list[Child], timeout: float = 10.0) -> dict[str, int | None]:
    """SIGTERM to every running child, then wait for each; their exit codes by name."""
    running = [c for c in children if c.alive()]
    for child in running:
        child.terminate()
    return {child.name: child.wait(timeout) for child in running}
