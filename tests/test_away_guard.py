"""The away guard on real Zenoh (issue 14): a camera gives its task up after a gap only when its
neighbours can have given it up — a stop of the whole process long enough for the router to
close its session — not when only its Python loop stalled while Zenoh's threads kept the lease.

Both tests run a real router; the stall test runs the node in this process and blocks its loop
(a blocking call, and a CPU-bound one), the freeze test stops a real node process (SIGSTOP, as
``acn up``'s freeze does). A plain client watches the node's liveliness token, as its
neighbours do.
"""

import asyncio
import json
import signal
import subprocess
import sys
import threading
import time

import pytest
import zenoh

from acn_mw.config.base import to_toml
from acn_mw.layer1_comm.zenoh_io.session import free_tcp_port, wait_for_tcp, zenoh_config
from acn_mw.node import Node

from .harness import config

STALL_S = 4.0
"""Longer than the lease (3 s): the old guard (any gap > 1.75 s) gave the task up."""


def node_config(endpoint: str):
    cfg = config(0)
    return cfg.model_copy(update={"zenoh": cfg.zenoh.model_copy(update={"connect": [endpoint]}),
                                  "actuator": cfg.actuator.model_copy(update={"driver": "none"})})


def watch(endpoint: str):
    """A client that records every change of camera 0's token: (monotonic s, kind)."""
    client = zenoh.open(zenoh_config("client", connect=[endpoint]))
    seen: list[tuple[float, zenoh.SampleKind]] = []
    sub = client.liveliness().declare_subscriber("acn/acn/node/0/alive", lambda s: seen.append((time.monotonic(),
                                                                                                  s.kind)),
                                                 history=True)
    return client, sub, seen


def cpu_hog(seconds: float) -> None:
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        sum(range(1000))


@pytest.mark.multiprocess
@pytest.mark.parametrize("stall", [time.sleep, cpu_hog], ids=["blocking", "cpu"])
def test_a_stalled_loop_keeps_its_link_and_its_task(stall):
    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    router = zenoh.open(zenoh_config("router", listen=[endpoint]))
    client, sub, seen = watch(endpoint)

    async def main():
        node = Node(node_config(endpoint))
        await node.start()
        runner = asyncio.create_task(node.run())
        await asyncio.sleep(1.0)
        node.loop.call_soon(stall, STALL_S)  # the loop runs nothing meanwhile; Zenoh's threads do
        await asyncio.sleep(0)
        node.continued()  # a SIGCONT to the running process (acn up and systemd send one with SIGTERM)
        await asyncio.sleep(1.5)
        node.stopping.set()
        await runner
        takeover = node.core.stats()["takeover"]
        await node.stop()
        return takeover

    try:
        takeover = asyncio.run(main())
        deadline = time.monotonic() + 10.0  # the token's withdrawal at stop reaches the watcher
        while zenoh.SampleKind.DELETE not in [kind for _, kind in seen] and time.monotonic() < deadline:
            time.sleep(0.05)
    finally:
        sub.undeclare()
        client.close()
        router.close()
    kinds = [kind for _, kind in seen]
    assert kinds[0] == zenoh.SampleKind.PUT and kinds.count(zenoh.SampleKind.DELETE) == 1, kinds  # at stop only
    assert takeover["came_back"] == 0


@pytest.mark.multiprocess
def test_a_frozen_node_process_whose_token_went_gives_its_task_up(tmp_path):
    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    path, stats = tmp_path / "cam0.toml", tmp_path / "0.json"
    path.write_text(to_toml(node_config(endpoint).model_dump(mode="json")))
    router = subprocess.Popen([sys.executable, "-m", "acn_mw", "router", "--listen", endpoint],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    node = None
    try:
        assert wait_for_tcp(endpoint, 30.0)
        client, sub, seen = watch(endpoint)
        node = subprocess.Popen([sys.executable, "-m", "acn_mw.commands.node", "--id", "0", "--config", str(path),
                                 "--stats", str(stats)], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        lines: list[str] = []
        reader = threading.Thread(target=lambda: lines.extend(node.stdout), daemon=True)
        reader.start()
        deadline = time.monotonic() + 60
        while not any("started:" in line for line in lines) and time.monotonic() < deadline:
            time.sleep(0.1)
        time.sleep(1.0)  # its loop runs
        assert seen, "the node's token never came"
        node.send_signal(signal.SIGSTOP)
        time.sleep(STALL_S)
        node.send_signal(signal.SIGCONT)
        deadline = time.monotonic() + 20
        while len(seen) < 3 and time.monotonic() < deadline:  # gone at the lease, back after the thaw
            time.sleep(0.1)
        time.sleep(0.5)
        node.send_signal(signal.SIGTERM)
        node.wait(30)
        reader.join(10)
        out = "".join(lines)
        sub.undeclare()
        client.close()
    finally:
        if node is not None and node.poll() is None:
            node.kill()
            node.wait(10)
        router.terminate()
        router.wait(10)
    kinds = [kind for _, kind in seen]
    assert kinds[:3] == [zenoh.SampleKind.PUT, zenoh.SampleKind.DELETE, zenoh.SampleKind.PUT], kinds
    assert node.returncode == 0, out
    assert json.loads(stats.read_text())["takeover"]["came_back"] == 1, out
    assert "(stopped)" in out  # told by SIGCONT, before its overdue timers ran
