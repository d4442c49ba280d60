"""Supervision of ``acn up``'s children, as systemd's ``Restart=on-failure`` does it.

A supervised child that exits with a non-zero code or is killed by a signal is started again
after a back-off — :attr:`RestartPolicy.backoff_s`, doubling up to ``max_backoff_s`` — at most
``burst`` times within ``interval_s`` (systemd's ``StartLimitBurst`` / ``StartLimitIntervalSec``);
beyond that the supervisor gives up on it and says so. A child that exits with 0 stopped on
its own and is left stopped, as is one that exits with 2 (its config is bad). A child the fault schedule killed on purpose is *held*: it is not
restarted until released.

The supervisor only decides; :meth:`Supervisor.poll` is called by the launcher's loop with the
time, and returns what happened, for the launcher's log and the report.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from acn_mw.commands.launcher.children import Child


NOT_RESTARTED = (0, 2)
"""Exit codes that are no failure to retry: 0 (it stopped on its own) and 2 (a bad config or
command line, which another start would not mend — systemd's ``RestartPreventExitStatus``)."""


@dataclass(frozen=True)
class RestartPolicy:
    backoff_s: float = 0.5
    max_backoff_s: float = 8.0
    burst: int = 5
    interval_s: float = 60.0


@dataclass
class _Watch:
    child: Child
    restart: bool
    held: bool = False
    due: float | None = None  # when the pending restart is due
    failures: list[float] = field(default_factory=list)
    given_up: bool = False
    ended: bool = False


@dataclass(frozen=True)
class Event:
    """``what``: died (restart pending), restarted, gave_up (too many failures), exited (code 0 or
    not supervised)."""

    t: float
    name: str
    what: str
    code: int | None = None

    def as_dict(self, epoch: float | None) -> dict:
        return {"t_s": None if epoch is None else round(self.t - epoch, 3), "child": self.name, "what": self.what,
                "code": self.code}


class Supervisor:
    def __init__(self, policy: RestartPolicy = RestartPolicy()):
        self.policy = policy
        self._watches: dict[str, _Watch] = {}
        self.events: list[Event] = []

    def add(self, child: Child, restart: bool = True) -> None:
        self._watches[child.name] = _Watch(child, restart)

    def hold(self, child: Child) -> None:
        """The child is down on purpose (a scheduled kill): no restart."""
        watch = self._watches[child.name]
        watch.held, watch.due = True, None

    def release(self, child: Child) -> None:
        """Supervise ``child`` again (after the launcher started it itself)."""
        watch = self._watches[child.name]
        watch.held, watch.ended = False, False

    def is_held(self, child: Child) -> bool:
        return self._watches[child.name].held

    def gave_up(self) -> list[str]:
        return [name for name, w in self._watches.items() if w.given_up]

    def poll(self, now: float) -> list[Event]:
        """Notice children that ended and start those whose back-off is over."""
        out = []
        for name, watch in self._watches.items():
            child = watch.child
            if watch.held or watch.given_up:
                continue
            if watch.due is not None:
                if now >= watch.due:
                    watch.due = None
                    child.start()
                    out.append(Event(now, name, "restarted"))
                continue
            if watch.ended or child.alive():
                continue
            code = child.returncode
            if not watch.restart or code in NOT_RESTARTED:
                watch.ended = True
                out.append(Event(now, name, "exited", code))
                continue
            watch.failures = [t for t in watch.failures if now - t <= self.policy.interval_s] + [now]
            if len(watch.failures) > self.policy.burst:
                watch.given_up = True
                out.append(Event(now, name, "gave_up", code))
                continue
            backoff = min(self.policy.backoff_s * 2 ** (len(watch.failures) - 1), self.policy.max_backoff_s)
            watch.due = now + backoff
            out.append(Event(now, name, "died", code))
        self.events += out
        return out
