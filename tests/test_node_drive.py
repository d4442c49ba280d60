"""The daemon's loop (issue 17: a node without frames at ≤ 1 % of a core): its inbox wakes the
loop once per burst, and it asks its drive for the state only when the drive's own events
cannot have told it — a camera at rest makes no round trip to its drive for each timer, and a
moving one still gets the drive's state before each of its timers."""

import asyncio
import threading
import time

import pytest
import zenoh

from acn_mw.config.node import ActuatorSection
from acn_mw.layer0_sensing.actuator_server import ActuatorServer
from acn_mw.layer0_sensing.sim_drive import SimulatedDrive
from acn_mw.layer1_comm import keys
from acn_mw.layer1_comm.zenoh_io.session import free_tcp_port, zenoh_config
from acn_mw.layer3_coordination.actions import MoveTo
from acn_mw.node import Inbox, Node, _Stopping

from .harness import config, request


def test_a_burst_from_another_thread_wakes_the_loop_once_and_keeps_its_order():
    async def main():
        inbox = Inbox(asyncio.get_running_loop())
        wakes = []
        real_wake = inbox.wake
        inbox.wake = lambda: (wakes.append(1), real_wake())

        def burst(tag):
            for k in range(500):
                inbox.put_threadsafe((tag, k))

        threads = [threading.Thread(target=burst, args=(tag,)) for tag in "ab"]
        for thread in threads:
            thread.start()
        for thread in threads:
            thread.join()  # the loop is blocked meanwhile: nothing has woken it yet
        await inbox.wait(5.0)
        await asyncio.sleep(0.05)  # the wake-ups sent run
        items = []
        while (item := inbox.get()) is not None:
            items.append(item)
        return items, len(wakes)

    items, wakes = asyncio.run(main())
    assert wakes == 1
    for tag in "ab":
        assert [k for t, k in items if t == tag] == list(range(500))


def test_the_wait_ends_on_a_put_a_stop_or_its_timeout():
    async def main():
        loop = asyncio.get_running_loop()
        inbox = Inbox(loop)
        t0 = time.monotonic()
        await inbox.wait(0.2)
        timed_out = time.monotonic() - t0
        threading.Timer(0.1, inbox.put_threadsafe, (("rx",),)).start()
        t0 = time.monotonic()
        await inbox.wait(5.0)
        put = time.monotonic() - t0, inbox.get()
        stopping = _Stopping(inbox)
        loop.call_later(0.1, stopping.set)
        t0 = time.monotonic()
        await inbox.wait(5.0)
        return timed_out, put, time.monotonic() - t0, stopping.is_set()

    timed_out, (put_s, item), stop_s, stopped = asyncio.run(main())
    assert 0.19 <= timed_out < 1.0
    assert put_s < 1.0 and item == ("rx",)
    assert stop_s < 1.0 and stopped


class CountingDrive(SimulatedDrive):
    """The simulated plant's drive, counting the state queries it answers."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.queries: list[float] = []

    async def state(self):
        self.queries.append(time.monotonic())
        return await super().state()


@pytest.mark.multiprocess
def test_the_drive_is_asked_only_while_the_node_cannot_know_its_state(tmp_path):
    """At rest for 3 s: at most the first query and one refresh a heartbeat period, while the
    scheduler alone runs 6 timers. Then requests make it move: it is asked while moving, and
    the core ends up where the drive is."""
    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    router = zenoh.open(zenoh_config("router", listen=[endpoint]))
    client = zenoh.open(zenoh_config("client", connect=[endpoint]))
    base = config(0)
    cfg = base.model_copy(update={"zenoh": base.zenoh.model_copy(update={"connect": [endpoint]}),
                                  "actuator": ActuatorSection(driver="sim", address=str(tmp_path / "drive.sock"))})
    x0, y0 = cfg.actuation.center

    async def main():
        loop = asyncio.get_running_loop()
        drive = CountingDrive(loop.time, x=x0, y=y0)
        server = ActuatorServer(drive, cfg.actuator.address)
        await server.start()
        node = Node(cfg)
        await node.start()
        runner = asyncio.create_task(node.run())
        drofacn = node.core.layer3.drofacn
        runs0 = drofacn.scheduler_runs
        await asyncio.sleep(3.0)
        at_rest = len(drive.queries), drofacn.scheduler_runs - runs0
        moves = []  # (the move, queries answered before it)
        node._actions[MoveTo] = lambda action, real=node._actions[MoveTo]: (
            moves.append((action, len(drive.queries))), real(action))
        publisher = client.declare_publisher(keys.perceiver_key("acn", node.core.perceiver_id))
        for k in range(4):
            publisher.put(request(5, -2.0 + 1.5 * k, 12.5, node.clock.now()).encode())
            await asyncio.sleep(1.0)
        for _ in range(100):
            if moves and not node._drive_moving and not node._drive_commands:
                break
            await asyncio.sleep(0.1)
        moving_queries = drive.queries[moves[0][1]:] if moves else []
        state = await drive.state()
        core_pose = node.core.x, node.core.y
        node.stopping.set()
        await runner
        await node.stop()
        await server.close()
        return at_rest, moves, moving_queries, (state.x, state.y), core_pose

    try:
        (queries, runs), moves, moving_queries, drive_pose, core_pose = asyncio.run(main())
    finally:
        client.close()
        router.close()
    heartbeat_s = cfg.timers.heartbeat_s
    assert runs >= 5, "the scheduler did not run: the test would show nothing"
    assert 1 <= queries <= 1 + int(3.0 / heartbeat_s) + 1 < runs
    assert moves, "the requests scheduled no motion"
    assert moving_queries, "not asked while moving"
    assert (drive_pose[0] - x0) ** 2 + (drive_pose[1] - y0) ** 2 > 0.1 ** 2, "the drive did not move"
    assert core_pose == pytest.approx(drive_pose, abs=1e-3)


def test_a_wait_ended_by_an_input_keeps_its_timer_for_the_same_deadline():
    async def main():
        loop = asyncio.get_running_loop()
        inbox = Inbox(loop)
        deadline = loop.time() + 0.3
        loop.call_later(0.05, inbox.put_nowait, ("rx",))
        await inbox.wait(deadline - loop.time())
        first = inbox._timer
        inbox.get()
        t0 = loop.time()
        await inbox.wait(deadline - loop.time())  # the same deadline: the same timer ends it
        ended = loop.time()
        kept = inbox._timer is None and first is not None and not first.cancelled()
        await inbox.wait(0.05)  # another deadline: a timer of its own
        return kept, ended - t0, deadline, ended

    kept, waited, deadline, ended = asyncio.run(main())
    assert kept
    assert 0.2 <= waited and ended >= deadline - Inbox.TIMER_SLACK_S
