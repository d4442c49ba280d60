"""The shared driver of the core tests: camera cores driven by hand, with hand-advanced ``now``.

A :class:`Camera` is one :class:`~acn_mw.camera.CameraCore` with a local clock (a
:class:`~acn_mw.layer0_sensing.clock.LocalClock` on true time: an offset and a drift);
:class:`Wire` carries the bytes cameras transmit to the others after a fixed latency, as the
daemon's Zenoh session and the simulator's network do. Inputs are given at true time in the
thesis's units and handed to the core as a driver hands them over — bytes with their channel
and sender, in local-clock time — and every action the core returns is recorded. The clock
actions are applied to the camera's clock, as the drivers apply them to theirs.
"""

from __future__ import annotations

from acn_mw.camera import CameraCore
from acn_mw.config.grid import node_config
from acn_mw.config.node import NodeConfig
from acn_mw.config.scenario import ScenarioConfig
from acn_mw.layer0_sensing.clock import LocalClock
from acn_mw.layer1_comm.channels import DECODERS, TARGET_REQUEST, Transmit
from acn_mw.layer1_comm.wire import NO_CAMERA, TIM, timestamp_ms
from acn_mw.layer3_coordination.actions import AdjustClock, SetClockRate


def config(camera_id=0, grid=2, area=50.0, **scenario) -> NodeConfig:
    """Camera ``camera_id`` of the thesis's grid deployment (2×2 on 50 m: a_r = 12.5 m)."""
    return node_config(ScenarioConfig(grid=grid, area_m=area, **scenario), camera_id)


def request(target_id, x, y, t, scheduled=0, observed=0, camera_id=NO_CAMERA, vx=0.0, vy=0.0) -> TIM:
    """A TIM at (x, y) m stamped at local time t."""
    return TIM(target_id, camera_id, round(x * 1000), round(y * 1000), round(vx * 1000), round(vy * 1000),
               timestamp_ms(t), observed, scheduled)


def advance(core, until: float, drain=None) -> list:
    """Fire every timer of a sans-IO core up to ``until``; returns the actions drained after each."""
    out = []
    while core.get_timer() is not None and core.get_timer() <= until:
        now = core.get_timer()
        core.handle_timer(now)
        out += drain(now) if drain is not None else core.drain_actions()
    return out


def messages(actions, channel: str) -> list:
    """The messages of the ``Transmit`` actions on ``channel``, decoded."""
    return [DECODERS[channel](a.data) for a in actions if isinstance(a, Transmit) and a.channel == channel]


def of_type(actions, kind) -> list:
    return [a for a in actions if isinstance(a, kind)]


class Camera:
    """One camera core, its local clock and everything it did."""

    def __init__(self, cfg: NodeConfig, offset_s: float = 0.0, start: float = 0.0, wire: Wire | None = None,
                 drift_ppm: float = 0.0):
        self.core = CameraCore(cfg)
        self.id = cfg.id
        self._t = start
        self.clock = LocalClock(offset_s, drift_ppm, monotonic=lambda: self._t, wall=lambda: 0.0)
        self.wire = wire
        self.actions: list = []
        self.core.start(self.local(start))
        self.drain(start)

    @property
    def offset(self) -> float:
        return self.clock.offset_s

    def local(self, t: float) -> float:
        """The camera's clock at true time ``t``."""
        self._t = t
        return self.clock.now()

    def true_time(self, local: float) -> float:
        return self.clock.monotonic_at(local)

    # --- inputs, at true time t --------------------------------------------------------

    def receive(self, t: float, channel: str, sender: int | None, data: bytes) -> list:
        self.core.receive(self.local(t), channel, sender, data)
        return self.drain(t)

    def request(self, t: float, tim, perceiver: int = 0) -> list:
        """A perceiver's target request (a TIM)."""
        return self.receive(t, TARGET_REQUEST, perceiver, tim.encode())

    def hear(self, t: float, channel: str, message, sender: int | None = None) -> list:
        """A message of another camera on ``channel``; the sender is the message's own unless given."""
        sender = getattr(message, "sender_id", None) if sender is None else sender
        return self.receive(t, channel, sender, message.encode())

    def pose(self, t: float, x: float, y: float, vx: float = 0.0, vy: float = 0.0, orientation_deg: float = 0.0) -> None:
        self.core.drive_state(self.local(t), x, y, vx, vy, orientation_deg)

    def arrived(self, t: float, move_id: int) -> list:
        self.core.arrived(self.local(t), move_id)
        return self.drain(t)

    def frame(self, t: float, image) -> list:
        self.core.frame(self.local(t), image)
        return self.drain(t)

    def step(self, t: float) -> list:
        """Fire the core's timer if it is due at true time ``t``."""
        now = self.local(t)
        deadline = self.core.get_timer()
        if deadline is not None and now >= deadline:
            self.core.handle_timer(now)
        return self.drain(t)

    def run_until(self, t: float) -> list:
        """Fire every timer due up to true time ``t``, each at its own deadline."""
        out = []
        while (deadline := self.core.get_timer()) is not None:
            at = max(self.true_time(deadline), self._t)
            if at > t:
                break
            self.core.handle_timer(max(self.local(at), deadline))  # as the drivers do
            out += self.drain(at)
        return out

    def drain(self, t: float) -> list:
        actions = self.core.drain_actions(self.local(t))
        for action in actions:
            if isinstance(action, AdjustClock):
                self.clock.adjust(action.delta_s)
            elif isinstance(action, SetClockRate):
                self.clock.set_rate(self.clock.rate * action.factor)
            elif isinstance(action, Transmit) and self.wire is not None:
                self.wire.send(t, self.id, action)
        self.actions += actions
        return actions


class Wire:
    """Every camera hears every other's transmissions ``latency_s`` later (one-hop broadcast)."""

    def __init__(self, latency_s: float = 0.004):
        self.latency_s = latency_s
        self.cameras: dict[int, Camera] = {}
        self._in_flight: list[tuple[float, int, int, Transmit]] = []  # (due, to, from, what)

    def add(self, cfg: NodeConfig, offset_s: float = 0.0, start: float = 0.0, drift_ppm: float = 0.0) -> Camera:
        camera = Camera(cfg, offset_s, start, wire=self, drift_ppm=drift_ppm)
        self.cameras[camera.id] = camera
        return camera

    def send(self, t: float, sender: int, action: Transmit) -> None:
        for receiver in self.cameras:
            if receiver != sender:
                self._in_flight.append((t + self.latency_s, receiver, sender, action))

    def deliver(self, t: float) -> None:
        """Hand every message due by ``t`` to its receiver, in the order sent."""
        due = [m for m in self._in_flight if m[0] <= t]
        self._in_flight = [m for m in self._in_flight if m[0] > t]
        for _, receiver, sender, action in due:
            self.cameras[receiver].receive(t, action.channel, sender, action.data)
