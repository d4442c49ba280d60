"""A node's Prometheus metrics over real HTTP, and its systemd watchdog, with the daemon in process.

A real Zenoh router and client, a simulated drive behind a real actuator socket, a client that
plays the plant's capture judge; the node's metrics page is scraped by urllib from another
thread and read with prometheus-client's own text parser. A loop that hangs fails the scrape
and stops the watchdog's pings.
"""

import asyncio
import socket
import threading
import time
import urllib.error
import urllib.request

import pytest
import zenoh
from prometheus_client.parser import text_string_to_metric_families

from acn_mw.config.metrics import MetricsSection
from acn_mw.config.node import ActuatorSection
from acn_mw.layer0_sensing.actuator_server import ActuatorServer
from acn_mw.layer1_comm import keys
from acn_mw.layer1_comm.messages import CaptureJudgement
from acn_mw.layer1_comm.zenoh_io.session import free_tcp_port, zenoh_config
from acn_mw.node import Node
from acn_mw.service.metrics import SCRAPE_TIMEOUT_S, MetricsServer, NodeCollector, PerceiverCollector
from acn_mw.service.sd_notify import Notifier
from acn_mw.sim.plant import simulated_drive

from ..harness import config, request


def scrape(url: str) -> dict[tuple[str, tuple], float]:
    """{(sample name, sorted labels): value} of one scrape."""
    with urllib.request.urlopen(url, timeout=10) as response:
        assert response.headers["Content-Type"].startswith("text/plain")
        text = response.read().decode()
    return {(s.name, tuple(sorted(s.labels.items()))): s.value
            for family in text_string_to_metric_families(text) for s in family.samples}


def value(samples, name, **labels) -> float:
    return samples.get((name, tuple(sorted(labels.items()))), 0.0)


class Manager:
    """systemd's end of the notify socket. The node's loop sends its pings itself, so what the
    socket holds when that loop drains it is exactly what the loop sent until then."""

    def __init__(self, path: str):
        self.sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
        self.sock.bind(path)
        self.sock.setblocking(False)

    def drain(self) -> list[bytes]:
        out = []
        while True:
            try:
                out.append(self.sock.recv(4096))
            except BlockingIOError:
                return out


@pytest.mark.multiprocess
def test_metrics_move_and_a_hung_loop_fails_the_scrape_and_stops_the_watchdog(tmp_path):
    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    router = zenoh.open(zenoh_config("router", listen=[endpoint]))
    client = zenoh.open(zenoh_config("client", connect=[endpoint]))
    judged = []

    def judge(query):  # the plant's ground truth: every capture succeeds
        target = int(query.parameters.get("target"))
        judged.append(target)
        query.reply(query.key_expr, CaptureJudgement(camera_id=0, target_id=target, success=True,
                                                     quality=0.9).encode())

    judge_q = client.declare_queryable("acn/acn/capture/*", judge)
    base = config(0)
    cfg = base.model_copy(update={
        "zenoh": base.zenoh.model_copy(update={"connect": [endpoint]}),
        "actuator": ActuatorSection(driver="sim", address=str(tmp_path / "cam0.sock")),
        "metrics": MetricsSection(listen="127.0.0.1:0")})
    manager = Manager(str(tmp_path / "notify"))

    async def main():
        loop = asyncio.get_running_loop()
        drive = ActuatorServer(simulated_drive(cfg, time.monotonic), cfg.actuator.address)
        await drive.start()
        node = Node(cfg)
        await node.start()
        server = MetricsServer(cfg.metrics.listen)
        server.register(NodeCollector(node, server.registry))
        url = server.start()
        notifier = Notifier({"NOTIFY_SOCKET": str(tmp_path / "notify"), "WATCHDOG_USEC": "200000"})
        node.tick = notifier.watchdog
        runner = asyncio.create_task(node.run())
        publisher = client.declare_publisher(keys.perceiver_key("acn", node.core.perceiver_id))
        await asyncio.sleep(0.5)
        first = await loop.run_in_executor(None, scrape, url)
        for k in range(5):  # a target walking toward the camera, as a perceiver reports it
            publisher.put(request(5, 2.0 + 1.5 * k, 12.5, node.clock.now()).encode())
            await asyncio.sleep(1.0)
        for _ in range(40):
            if node.core.captures["confirmed"]:
                break
            await asyncio.sleep(0.25)
        second = await loop.run_in_executor(None, scrape, url)
        manager.drain()
        await asyncio.sleep(2.0)
        pings = {"turning": manager.drain()}
        # The loop hangs (a blocking call on it): the scrape fails, no watchdog ping goes out.
        failed = []
        scraper = threading.Thread(target=lambda: failed.append(_scrape_error(url)))
        scraper.start()
        time.sleep(SCRAPE_TIMEOUT_S + 1.0)
        pings["hung"] = manager.drain()
        await loop.run_in_executor(None, scraper.join, 10)
        manager.drain()
        await asyncio.sleep(2.0)
        pings["again"] = manager.drain()
        node.stopping.set()
        await runner
        server.close()
        await node.stop()
        await drive.close()
        notifier.close()
        return first, second, failed, pings

    try:
        first, second, failed, pings = asyncio.run(main())
    finally:
        judge_q.undeclare()
        client.close()
        router.close()
        manager.sock.close()
    assert value(first, "acn_node_info", camera="0", network="acn", driver="sim", kind="mobile") == 1
    assert sum(value(second, "acn_camera_state", state=s) for s in ("IDLE", "MOVING", "OBSERVATION")) == 1
    for name, labels in [("acn_messages_received_total", {"channel": "tr"}),
                         ("acn_scheduler_runs_total", {}),
                         ("acn_drive_command_seconds_count", {"op": "query"}),
                         ("acn_drive_command_seconds_count", {"op": "move_to"}),
                         ("acn_messages_sent_total", {"channel": "tim"}),
                         ("acn_captures_total", {"outcome": "confirmed"}),
                         ("process_cpu_seconds_total", {})]:
        assert value(second, name, **labels) > value(first, name, **labels), (name, labels)
    assert value(second, "acn_messages_received_total", channel="tr") == 5
    assert value(second, "acn_captures_total", outcome="failed") == 0 and judged == [5]
    assert value(second, "acn_drive_command_seconds_sum", op="query") > 0
    assert value(second, "acn_neighbours") == 0 and value(second, "process_resident_memory_bytes") > 0
    assert failed == [503]
    # The loop turns at least every 0.5 s (the scheduler's timer), pinging when 0.1 s have passed.
    assert pings["hung"] == []
    assert len(pings["turning"]) >= 3 and len(pings["again"]) >= 3
    assert set(pings["turning"] + pings["again"]) == {b"WATCHDOG=1"}


def _scrape_error(url: str) -> int | None:
    try:
        urllib.request.urlopen(url, timeout=10).read()
    except urllib.error.HTTPError as exc:
        return exc.code
    return None


def test_perceiver_metrics_over_http():
    stats = {"frames": 3, "detections": 7, "tracks_live": 2, "published": 1, "detect_ms_mean": 14.0}
    server = MetricsServer("127.0.0.1:0")
    server.register(PerceiverCollector(4, "acn", lambda: dict(stats)))
    url = server.start()
    try:
        first = scrape(url)
        stats.update(frames=10, published=4)
        second = scrape(url)
    finally:
        server.close()
    assert value(first, "acn_perceiver_info", perceiver="4", network="acn") == 1
    assert (value(first, "acn_perceiver_frames_total"), value(second, "acn_perceiver_frames_total")) == (3, 10)
    assert value(second, "acn_perceiver_published_total") == 4 and value(second, "acn_perceiver_tracks_live") == 2
    assert value(second, "acn_perceiver_detect_seconds_mean") == pytest.approx(0.014)
    with pytest.raises(urllib.error.URLError):  # closed: nothing listens any more
        urllib.request.urlopen(url, timeout=2)


def test_a_taken_port_is_an_oserror():
    first = MetricsServer("127.0.0.1:0")
    url = first.start()
    try:
        with pytest.raises(OSError):
            MetricsServer(f"127.0.0.1:{first.port}").start()
    finally:
        first.close()
    assert url == f"http://127.0.0.1:{first.port}/metrics"


def test_bad_metrics_and_status_flags_are_one_line(capsys):
    from pathlib import Path

    from acn_mw.commands import main as acn
    from acn_mw.commands.node import main as acn_node

    grid = Path(__file__).resolve().parents[2] / "deploy" / "grid3x3"
    assert acn_node(["--id", "0", "--config", str(grid / "cam0.toml"), "--metrics", "nope"]) == 2
    assert capsys.readouterr().err == "acn-node: --metrics 'nope': not HOST:PORT, e.g. 127.0.0.1:9464\n"
    assert acn(["world", "--config", str(grid / "world.toml"), "--status", "/nonexistent/status.json"]) == 2
    assert "--status: directory of '/nonexistent/status.json' does not exist" in capsys.readouterr().err
