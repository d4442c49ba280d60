"""Two ``acn-node`` processes synchronise their clocks over Zenoh from two views of one scene
(issue 7 items 3, 6, 8: Alg. 10–11 on ``acn/<net>/sync/<id>``, the Reconfiguration Manager's
recovery task, the local clock corrected)."""

import json
import math
import signal
import subprocess
import sys
import threading
import time

import cv2
import numpy as np
import pytest

from acn_mw.config.base import to_toml
from acn_mw.config.grid import node_config
from acn_mw.config.node import NodeConfig, ZenohSection
from acn_mw.config.scenario import ScenarioConfig
from acn_mw.layer1_comm.zenoh_io.session import free_tcp_port, wait_for_tcp
from acn_mw.sim.beacon_video import BeaconRenderer, BeaconScene

FPS = 25.0
OFFSET_FRAMES = 7
START_MARGIN_S = 8.0
"""Frame 0 is exposed this long after the nodes are launched: time to import and connect."""


def write_view(path, frames):
    h, w = frames[0].shape[:2]
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"FFV1"), FPS, (w, h))
    assert writer.isOpened()
    for frame in frames:
        writer.write(frame)
    writer.release()


def write_config(tmp_path, k, endpoint, view, start_at, offset_s, view_neighbours=None):
    cfg = node_config(ScenarioConfig(grid=2, area_m=50.0), k, network="tsync", zenoh=ZenohSection(connect=[endpoint]))
    data = cfg.model_dump(mode="json")
    data["actuator"] = {"driver": "none"}
    data["frames"] = {"source": "file", "uri": str(view), "fps": FPS, "start_at": start_at, "loop": False}
    data["clock"] = {"offset_s": offset_s}
    data["acfsync"]["view_neighbours"] = [1 - k] if view_neighbours is None else view_neighbours
    path = tmp_path / f"cam{k}.toml"
    path.write_text(to_toml(NodeConfig.model_validate(data).model_dump(mode="json")))
    return path


class Node:
    def __init__(self, path, k, stats):
        self.stats_path = stats
        self.proc = subprocess.Popen([sys.executable, "-m", "acn_mw.commands.node", "--id", str(k), "--config", str(path),
                                      "--stats", str(stats)], stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                     text=True)
        self.lines: list[str] = []
        self.reader = threading.Thread(target=self._read, daemon=True)
        self.reader.start()

    def _read(self):
        for line in self.proc.stdout:
            self.lines.append(line)

    def logged(self, text):
        return any(text in line for line in self.lines)

    def stop(self):
        self.proc.send_signal(signal.SIGTERM)
        self.proc.wait(30)
        self.reader.join(10)
        return "".join(self.lines)


@pytest.mark.slow  # frames play in real time: a busy host (a second test worker) drops them
@pytest.mark.multiprocess
def test_two_nodes_agree_on_seven_frames_and_correct_their_clocks(tmp_path, two_views):
    views = [tmp_path / "view0.mkv", tmp_path / "view1.mkv"]
    for path, frames in zip(views, two_views):
        write_view(path, frames)
    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    router = subprocess.Popen([sys.executable, "-m", "acn_mw", "router", "--listen", endpoint],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    nodes = []
    try:
        assert wait_for_tcp(endpoint, 30.0)
        start_at = (time.time() + START_MARGIN_S) % 86_400
        offsets = [0.0, OFFSET_FRAMES / FPS]  # camera 1's clock is 7 frames (0.28 s) ahead
        nodes = [Node(write_config(tmp_path, k, endpoint, views[k], start_at, offsets[k]), k, tmp_path / f"{k}.json")
                 for k in (0, 1)]
        deadline = time.monotonic() + START_MARGIN_S + len(two_views[0]) / FPS + 5.0
        while time.monotonic() < deadline and not all(n.logged("synchronised with camera") for n in nodes):
            if any(n.proc.poll() is not None for n in nodes):
                break
            time.sleep(0.2)
        outputs = [n.stop() for n in nodes]
    finally:
        for n in nodes:
            if n.proc.poll() is None:
                n.proc.kill()
        router.terminate()
        router.wait(10)
    for n, out in zip(nodes, outputs):
        assert n.proc.returncode == 0, out
    stats = [json.loads(n.stats_path.read_text()) for n in nodes]
    ok = [[r for r in s["sync"]["measurements"] if r["ok"]] for s in stats]
    assert ok[0] and ok[1], [line for out in outputs for line in out.splitlines() if "ACFSync" in line] + stats
    # One exchange of Alg. 10–11: both correlated the same two curves; camera 1 is 7 ± 1 frames ahead.
    assert {ok[0][0]["role"], ok[1][0]["role"]} == {"initiator", "responder"}
    assert ok[0][0]["offset_s"] == pytest.approx(ok[1][0]["offset_s"])
    assert abs(ok[0][0]["peer_offset_frames"] - OFFSET_FRAMES) <= 1.0, ok
    assert abs(ok[1][0]["peer_offset_frames"] + OFFSET_FRAMES) <= 1.0, ok
    # Each stepped its half: the clocks agree within a frame.
    final = [s["clock"]["offset_s"] for s in stats]
    assert abs(final[1] - final[0]) <= 1.0 / FPS, final
    for k, out in enumerate(outputs):
        assert f"node {k} INFO acn.node: clock stepped" in out
        assert stats[k]["sync"]["frames"] > 100 and stats[k]["sync"]["frames_dropped"] == 0
        assert stats[k]["sent"]["sync"] >= 1 and stats[k]["received"]["sync"] >= 1


def test_a_missing_video_file_is_named(tmp_path):
    path = write_config(tmp_path, 0, "tcp/127.0.0.1:7447", tmp_path / "nope.mkv", None, 0.0)
    result = subprocess.run([sys.executable, "-m", "acn_mw.commands.node", "--id", "0", "--config", str(path)],
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 1, result.stdout + result.stderr
    assert "nope.mkv" in result.stdout and "does not exist" in result.stdout and "Traceback" not in result.stdout


@pytest.mark.slow  # frames play in real time: a busy host (a second test worker) drops them
@pytest.mark.multiprocess
def test_a_node_that_sees_a_beacon_sets_its_clock_by_mode_1(tmp_path):
    """``beacon_in_view = "auto"`` (the default): nobody said a beacon is in view; the node's
    beacon watch finds it in the frames and the Reconfiguration Manager resynchronises by mode 1."""
    start_at = float(math.ceil(time.time() % 86_400 + START_MARGIN_S))  # whole second: frame 0's beacon time
    scene = BeaconScene(clutter=0.3, jpeg_quality=75)
    renderer = BeaconRenderer(scene, start_at, int(12 * FPS), np.random.default_rng(11))
    video = tmp_path / "beacon.mkv"
    write_view(video, [cv2.cvtColor(frame, cv2.COLOR_GRAY2BGR) for frame in renderer])
    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    router = subprocess.Popen([sys.executable, "-m", "acn_mw", "router", "--listen", endpoint],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    node = watcher = None
    try:
        assert wait_for_tcp(endpoint, 30.0)
        path = write_config(tmp_path, 0, endpoint, video, start_at, 0.5, view_neighbours=[])  # 0.5 s ahead
        # Another process's view of the camera: its frames on the frame bus (issue 5, item 3).
        watcher = subprocess.Popen([sys.executable, "-c", FRAME_WATCHER, endpoint, "tsync", "0"],
                                   stdout=subprocess.PIPE, text=True)
        node = Node(path, 0, tmp_path / "0.json")
        deadline = time.monotonic() + START_MARGIN_S + renderer.frames / FPS + 5.0
        while time.monotonic() < deadline and not node.logged("clock stepped") and node.proc.poll() is None:
            time.sleep(0.2)
        output = node.stop()
        seen = json.loads(watcher.communicate(timeout=30)[0])
    finally:
        if node is not None and node.proc.poll() is None:
            node.proc.kill()
        if watcher is not None and watcher.poll() is None:
            watcher.kill()
        router.terminate()
        router.wait(10)
    assert node.proc.returncode == 0, output
    assert "a beacon is in view" in output, output
    stats = json.loads(node.stats_path.read_text())
    (fix,) = [r for r in stats["sync"]["measurements"] if r["ok"]]
    assert fix["mode"] == "beacon" and stats["sync"]["beacon_in_view"]
    # The clock was 0.5 s ahead of the host's (the beacon's time): now within a frame of it.
    assert fix["step_s"] == pytest.approx(-0.5, abs=1.0 / FPS), fix
    assert abs(stats["clock"]["offset_s"]) <= 1.0 / FPS, stats["clock"]
    # The other process got the node's frames through shared memory, stamped with its clock.
    assert seen["received"] >= 25 and seen["via_shm"] == seen["received"], seen
    assert seen["shape"] == [scene.height, scene.width, 3] and seen["dtype"] == "uint8"
    assert abs(seen["capture_time"] - seen["index"] / FPS - start_at - 0.5) < 0.1, seen  # before the fix
    assert stats["sync"]["frames_published"] >= seen["received"]


FRAME_WATCHER = """
import json, sys
from acn_mw.config.node import ZenohSection
from acn_mw.cross_layer.frame_bus import FrameSubscriber
from acn_mw.layer1_comm.zenoh_io.session import open_session
endpoint, net, cam = sys.argv[1], sys.argv[2], int(sys.argv[3])
session = open_session(ZenohSection(connect=[endpoint]))
subscriber = FrameSubscriber(session, net, cam)
first = None
while subscriber.stats.received < 25:
    frame = subscriber.recv()
    first = first or frame
print(json.dumps({"received": subscriber.stats.received, "via_shm": subscriber.stats.via_shm,
                  "shape": list(first.image.shape), "dtype": str(first.image.dtype),
                  "index": first.index, "capture_time": first.capture_time}))
subscriber.close()
session.close()
"""
