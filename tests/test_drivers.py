"""Both drivers are glue: the same inputs through the daemon and through the simulator give the
same core calls and the same actions; and the daemon, in process, over a real Zenoh router.

The script: camera 0 of a 2×2 grid hears camera 1's heartbeat, a bad heartbeat, perceiver
requests for a target walking at it, a TIM from camera 1; its drive reports, for every motion,
first a late arrival of an older motion and then the arrival of the current one.
"""

import asyncio

import pytest
import zenoh

from acn_mw.config.node import TimersSection
from acn_mw.config.scenario import ScenarioConfig
from acn_mw.layer0_sensing.actuator_client import ActuatorEvent
from acn_mw.layer0_sensing.clock import LocalClock
from acn_mw.layer0_sensing.drive import DriveLimits, DriveState
from acn_mw.layer1_comm import keys
from acn_mw.layer1_comm.channels import Transmit
from acn_mw.layer1_comm.wire import TIM, Heartbeat
from acn_mw.layer1_comm.zenoh_io.session import free_tcp_port, zenoh_config
from acn_mw.layer3_coordination.actions import Capture, CaptureDone, MoveTo
from acn_mw.node import Node
from acn_mw.sim.engine import DELIVERY
from acn_mw.sim.simulation import Simulation

from .harness import config, of_type, request

HEARD = [
    (0.30, "hb", 1, Heartbeat(1, 1, 0, 37_500, 12_500, 0, 0, 4800, 12_500, 37_500, 12_500).encode()),
    (0.35, "hb", 1, b"\x00" * 39),
    *[(0.2 + k, "tr", 0, request(5, -2.0 + 1.5 * k, 12.5, float(k)).encode()) for k in range(4)],
    (2.60, "tim", 1, request(9, 20.0, 20.0, 2.0, scheduled=1, camera_id=1, vx=-1.0).encode()),
]
END = 8.0


class Recorder:
    """A camera core's proxy that records every call made to it, and every action it returns."""

    CALLS = ("start", "receive", "drive_state", "arrived", "capture_result", "handle_timer", "neighbour_left")

    def __init__(self, core):
        self._core, self.calls, self.actions = core, [], []
        self.drained_at: list[float] = []  # the ``now`` each action was drained at

    def __getattr__(self, name):
        attr = getattr(self._core, name)
        if name in self.CALLS:
            def call(*args):
                self.calls.append((name, *args))
                return attr(*args)
            return call
        if name == "drain_actions":
            def drain(now):
                out = attr(now)
                self.actions += out
                self.drained_at += [now] * len(out)
                return out
            return drain
        return attr


def state(x=12.5, y=12.5):
    return DriveState("sim", "mobile", x, y, 0.0, 0.0, 0.0, 0.0, 1, False, True, DriveLimits())


class ScriptedPlant:
    """The drive of both runs: at rest where it is; each motion 'arrives' 1 s after it starts."""

    def __init__(self):
        self.motions: list[tuple[float, int]] = []

    def go(self, t, x, y, orientation_deg):
        return t + 1.0

    def halt(self, t):
        return t

    def state_at(self, t):
        return state()

    def motion_at(self, t):
        s = state()
        return s.x, s.y, s.vx, s.vy, s.orientation_deg


def simulated(script, timers=TimersSection()):
    scenario = ScenarioConfig(grid=2, area_m=50.0, rate=0.0, duration_s=END, warmup_s=0.0, timers=timers)
    sim = Simulation(scenario)
    sim.loop._heap = [e for e in sim.loop._heap if e[3] == sim._start and e[4] == (0,)]  # camera 0 alone
    sim.cores[0] = core = Recorder(sim.cores[0])
    sim.drives[0] = ScriptedPlant()
    sim._arrived_real = sim._arrived

    def arrive(k, move_id):  # first a late arrival of the motion before, then this one's
        if move_id > 1:
            sim._arrived_real(k, move_id - 1)
        sim._arrived_real(k, move_id)

    sim._arrived = arrive
    for t, channel, sender, data in script:
        sim.loop.schedule(t, DELIVERY, sim._deliver, 0, sender, channel, data)
    sim.loop.schedule(0.0, DELIVERY, lambda: None)
    sim.loop._heap.sort()
    sim.run()
    return core, sim


async def daemon(script, started, timer_times, arrivals, timers=TimersSection()):
    """The same inputs through the daemon's input table, its timer step and its action table."""
    t = [0.0]
    node = Node(config(0, timers=timers), clock=LocalClock(monotonic=lambda: t[0], wall=lambda: 0.0))
    node.core = core = Recorder(node.core)
    node._inputs = {k: getattr(core, v) if isinstance(v, str) else v for k, v in {
        "rx": "receive", "left": "neighbour_left", "drive": node._drive_event, "judged": "capture_result"}.items()}
    sent = []

    class Link:
        def send(self, channel, data):
            sent.append((channel, data))

        def report_capture(self, report):
            sent.append(("capture", report.encode()))

    class Drive:
        async def move_to(self, *args, goal=None, zoom=None):
            return 1.0

        async def stop(self):
            return 0.0

    node.link, node.actuator = Link(), Drive()
    # The plant's judgement (the world's, over Zenoh, for a sim drive): the simulator's, at the
    # same instant — the daemon's next input, as its inbox hands it over.
    judged = []
    node._actions[Capture] = lambda action: judged.append(("judged", action.target_id, False))
    t[0] = started
    core.start(node.clock.now())
    node._execute(core.drain_actions(node.clock.now()))
    # At one instant the simulator hands over deliveries, then drive events, then timers.
    events = sorted([(at, 0, ("rx", channel, sender, data)) for at, channel, sender, data in script]
                    + [(at, 1, ("drive", ActuatorEvent("arrived", n, state(), move_id))) for n, (at, move_id)
                       in enumerate(arrivals)]
                    + [(at, 2, None) for at in timer_times], key=lambda e: (e[0], e[1]))
    for at, kind, item in events:
        t[0] = at
        if item is None:  # the run loop's timer step
            core.handle_timer(node.clock.now())
        else:
            node._inputs[item[0]](node.clock.now(), *item[1:])
        node._execute(core.drain_actions(node.clock.now()))
        while judged:
            item = judged.pop(0)
            node._inputs[item[0]](node.clock.now(), *item[1:])
            node._execute(core.drain_actions(node.clock.now()))
        await asyncio.sleep(0)
    return core, sent


@pytest.mark.parametrize("ends_at_verdict", [False, True])
def test_the_same_inputs_through_both_drivers_give_the_same_calls_and_actions(ends_at_verdict):
    timers = TimersSection(observation_ends_at_verdict=ends_at_verdict)
    sim_core, sim = simulated(HEARD, timers)
    moves = [a for a in sim_core.actions if isinstance(a, MoveTo)]
    assert moves, "the scripted target is never scheduled: the test would compare nothing"
    timer_times = [call[1] for call in sim_core.calls if call[0] == "handle_timer"]
    arrivals = []
    for call in sim_core.calls:
        if call[0] == "arrived":
            arrivals.append((call[1], call[2]))
    node_core, sent = asyncio.run(daemon(HEARD, sim_core.calls[0][1], timer_times, arrivals, timers))
    sim_calls = [c for c in sim_core.calls if c[0] != "drive_state"]  # the daemon queries the pose itself
    node_calls = [c for c in node_core.calls if c[0] != "drive_state"]
    assert node_calls == sim_calls
    assert node_core.actions == sim_core.actions
    # The observation ends at the verdict (the plant's, at the capture) only when configured.
    judged_at = [c[1] for c in sim_calls if c[0] == "capture_result"]
    done_at = [at for at, a in zip(sim_core.drained_at, sim_core.actions) if isinstance(a, CaptureDone)]
    assert judged_at and len(done_at) == len(judged_at)
    assert done_at == (judged_at if ends_at_verdict else [at + timers.observation_s for at in judged_at])
    assert node_core.drained_at == sim_core.drained_at
    # Late arrivals of replaced motions reached the core (which ignores them), not filtered by a driver.
    late = [c for c in sim_calls if c[0] == "arrived" and c[2] < moves[-1].move_id]
    assert late and len(of_type(sim_core.actions, Capture)) < len([c for c in sim_calls if c[0] == "arrived"])
    assert sim_core.decode_errors["hb"] == node_core.decode_errors["hb"] == 1
    transmitted = [(a.channel, a.data) for a in sim_core.actions if isinstance(a, Transmit)]
    assert [s for s in sent if s[0] != "capture"] == transmitted


@pytest.mark.multiprocess
def test_the_daemon_in_process_over_a_real_router():
    """Node's start, run and stop in this process: a plain Zenoh client hears its heartbeats and
    its liveliness token, its requests schedule a target, SIGTERM's stop withdraws the token."""
    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    router = zenoh.open(zenoh_config("router", listen=[endpoint]))
    client = zenoh.open(zenoh_config("client", connect=[endpoint]))
    heard, alive = [], []
    subs = [client.declare_subscriber("acn/acn/hb/*/*", lambda s: heard.append(bytes(s.payload.to_bytes()))),
            client.declare_subscriber("acn/acn/tim/*/*", lambda s: heard.append(TIM.decode(s.payload.to_bytes()))),
            client.liveliness().declare_subscriber("acn/acn/node/*/alive", lambda s: alive.append(s.kind),
                                                   history=True)]
    cfg = config(0).model_copy(update={"zenoh": config(0).zenoh.model_copy(update={"connect": [endpoint]}),
                                       "actuator": config(0).actuator.model_copy(update={"driver": "none"})})

    async def main():
        node = Node(cfg)
        await node.start()
        runner = asyncio.create_task(node.run())
        publisher = client.declare_publisher(keys.perceiver_key("acn", node.core.perceiver_id))
        for _ in range(100):  # its first heartbeat went out after its subscriptions: the router knows them
            if heard:
                break
            await asyncio.sleep(0.1)
        for k in range(4):
            publisher.put(request(5, -2.0 + 1.5 * k, 12.5, node.clock.now()).encode())
            await asyncio.sleep(1.0)
        node.stopping.set()
        await runner
        stats = node.stats()
        await node.stop()
        await asyncio.sleep(0.5)
        return stats

    try:
        stats = asyncio.run(main())
    finally:
        for sub in subs:
            sub.undeclare()
        client.close()
        router.close()
    beats = [m for m in heard if isinstance(m, bytes)]
    assert beats and all(len(b) == 40 for b in beats)
    assert any(isinstance(m, TIM) and m.target_id == 5 and m.scheduled for m in heard)
    assert alive[0] == zenoh.SampleKind.PUT and alive[-1] == zenoh.SampleKind.DELETE
    assert stats["received"]["tr"] == 4 and stats["decode_errors"] == {}
