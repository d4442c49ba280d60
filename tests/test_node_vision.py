"""The daemon's observation step with vision, in process over a real Zenoh router and real sockets:
an e-PTZ head over a vtest.avi frame on the frame bus, and an Axis camera (the fake VAPIX
camera serving JPEG snapshots of the same scene) — a person where the target is predicted is
confirmed, stored and announced; empty ground, or a camera whose snapshots fail, releases the
target and the node goes on."""

import asyncio
import contextlib
import importlib.util
import itertools
import json
import math
import pathlib
import subprocess
import sys
import threading
import time
from dataclasses import replace

import cv2
import numpy as np
import pytest
import zenoh

from acn_mw.capture_store import list_captures
from acn_mw.commands.scene import node_config, overview
from acn_mw.config.base import to_toml
from acn_mw.config.node import ActuatorSection, PerceiverRef, ZenohSection
from acn_mw.cross_layer.frame_bus import FramePublisher
from acn_mw.layer0_sensing.actuator_server import ActuatorServer
from acn_mw.layer0_sensing.axis import AxisDrive
from acn_mw.layer0_sensing.clock import LocalClock
from acn_mw.layer0_sensing.drive import MountCalibration
from acn_mw.layer0_sensing.eptz import EptzDrive, ViewPublisher
from acn_mw.layer0_sensing.frames import Frame, FrameSource
from acn_mw.layer0_sensing.live import HostClock
from acn_mw.layer0_sensing.pinhole import PinholeCamera, view_warp
from acn_mw.layer0_sensing.vapix import VapixClient
from acn_mw.layer1_comm import keys
from acn_mw.layer1_comm.channels import HEARTBEAT
from acn_mw.layer1_comm.messages import CaptureReport, pack_look, unpack_look
from acn_mw.layer1_comm.wire import NO_CAMERA, TIM, Heartbeat, timestamp_ms
from acn_mw.layer1_comm.zenoh_io.session import free_tcp_port, zenoh_config
from acn_mw.layer3_coordination.states import State
from acn_mw.layer3_coordination.actions import CaptureDone
from acn_mw.node import Node
from acn_mw.vision import Seen, Vision

pytestmark = pytest.mark.multiprocess

MAN = (605.0, 312.0)
"""Frame 150 of vtest.avi: the foot of the man in the striped shirt, in the overview's pixels."""
GRASS = (250.0, 480.0)
"""Empty lawn in the same frame."""


@pytest.fixture(scope="module")
def frame150(vtest):
    capture = cv2.VideoCapture(str(vtest))
    capture.set(cv2.CAP_PROP_POS_FRAMES, 150)
    ok, frame = capture.read()
    assert ok
    return frame


class Still(FrameSource):
    """One frame, exposed anew every 0.1 s on the host clock, until stopped."""

    fps = 10.0

    def __init__(self, image):
        self.image, self.host, self.k, self.stop = image, HostClock(), 0, threading.Event()

    def read(self):
        if self.stop.wait(0.1):
            return None
        self.k += 1
        return Frame(self.k, self.host.now(), self.image)


def ground_of(pixel):
    return tuple(overview().to_ground([pixel])[0])


async def requests(session, where, clock, seconds, target=0x100005):
    """Perceiver 1's requests for ``target`` standing at ``where`` (drifting 5 cm/s toward the camera)."""
    publisher = session.declare_publisher(keys.perceiver_key("acn", 1))
    x, y = where
    for k in range(int(seconds * 2)):
        t = clock.now()
        yy = y - 0.05 * k / 2
        publisher.put(TIM(target, NO_CAMERA, round(x * 1000), round(yy * 1000), 0, -50, timestamp_ms(t), 0, 0)
                      .encode())
        await asyncio.sleep(0.5)
    publisher.undeclare()


def reports_of(session, camera):
    got = []
    sub = session.declare_subscriber(keys.capture_key("acn", camera),
                                     lambda s: got.append(CaptureReport.decode(s.payload.to_bytes())))
    return got, sub


@pytest.fixture
def network():
    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    router = zenoh.open(zenoh_config("router", listen=[endpoint]))
    session = zenoh.open(zenoh_config("client", connect=[endpoint]))
    yield endpoint, session
    session.close()
    router.close()


def heartbeat(camera, x, k, clock):
    """A heartbeat of ``camera`` standing at (x, 0) m, able to reach nothing."""
    return Heartbeat(camera, k, timestamp_ms(clock.now()), round(x * 1000), 0, 0, 0, 0, 0, round(x * 1000), 0).encode()


async def announce(session, node, report, camera=9, x=15.0, heartbeats=True):
    """Another camera's capture announcement, said again every 0.3 s with the node's time, by a
    camera whose heartbeats come from (x, 0) m: the next cell (10 m cells), beyond the 10 m
    transmission range, so the node's core drops them and only its vision follows it."""
    publisher = session.declare_publisher(keys.capture_key("acn", camera))
    beats = session.declare_publisher(keys.camera_key("acn", HEARTBEAT, keys.cell_of(x, 0.0, 10.0), camera))
    try:
        for k in itertools.count():
            if heartbeats:
                beats.put(heartbeat(camera, x, k, node.clock))
            publisher.put(replace(report, camera_id=camera, timestamp_ms=timestamp_ms(node.clock.now())).encode())
            await asyncio.sleep(0.3)
    finally:
        publisher.undeclare()
        beats.undeclare()


async def run_node(cfg, session, where, seconds=6.0, until=None, target=0x100005, heard=None, heard_at=15.0,
                   prepare=None):
    node = Node(cfg)
    await node.start()
    if prepare is not None:
        prepare(node)
    runner = asyncio.create_task(node.run())
    feeding = asyncio.create_task(requests(session, where, node.clock, seconds, target))
    telling = asyncio.create_task(announce(session, node, heard, x=heard_at)) if heard is not None else None
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline and not (until and until()):
        await asyncio.sleep(0.1)
    feeding.cancel()
    if telling is not None:
        telling.cancel()
    node.stopping.set()
    await runner
    stats = node.stats()
    await node.stop()
    return stats


def scene_node(endpoint: str, tmp_path, ends_at_verdict: bool = True, **timers):
    """Camera 0 of the scene's node config on the e-PTZ socket in ``tmp_path``, its store
    ``tmp_path/store``; ``timers``: [timers] settings changed from the scene's."""
    cfg = node_config(0, ZenohSection(connect=[endpoint]), "acn", str(tmp_path / "eptz.sock"),
                      str(tmp_path / "store"), ends_at_verdict=ends_at_verdict)
    return cfg.model_copy(update={"timers": cfg.timers.model_copy(update=timers)}) if timers else cfg


@contextlib.asynccontextmanager
async def eptz_serving(session, drive, frame, tmp_path):
    """``drive`` served on ``tmp_path/eptz.sock``, its view of the still ``frame`` on camera 0's
    frame bus, while the block runs."""
    server = ActuatorServer(drive, str(tmp_path / "eptz.sock"))
    await server.start()
    publisher = FramePublisher(session, "acn", 0)
    still = Still(frame)
    views = ViewPublisher(drive, still, publisher.publish, lambda: publisher.has_subscribers)
    views.start()
    try:
        yield
    finally:
        still.stop.set()
        views.stop()
        publisher.close()
        await server.close()


def eptz_capture(network, frame150, tmp_path, store, target=0x100005, heard=None, heard_at=15.0):
    """One e-PTZ node (camera 0) over frame 150 with ``target`` at the man until a capture is
    confirmed; ``heard``: another camera's capture announcement it hears meanwhile."""
    endpoint, session = network

    async def main():
        drive = EptzDrive(overview())
        cfg = node_config(0, ZenohSection(connect=[endpoint]), "acn", str(tmp_path / "eptz.sock"), str(store))
        async with eptz_serving(session, drive, frame150, tmp_path):
            return await run_node(cfg, session, ground_of(MAN), 12.0, target=target, heard=heard, heard_at=heard_at,
                                  until=lambda: any(r.success and r.target_id == target for r in reports))

    reports, sub = reports_of(session, 0)
    stats = asyncio.run(main())
    time.sleep(0.3)
    sub.undeclare()
    return reports, stats


STRANGER = pack_look([0.0] * 143 + [1.0])
"""A look (``[seen_before] appearance = "stripes"``: the upper body's 72 bins, then the lower
body's) no one in vtest.avi has: every pixel in the lower body's last bin (bright, saturated,
red-magenta hue)."""


def test_an_eptz_close_up_of_the_man_is_confirmed_stored_and_announced(network, frame150, tmp_path):
    x, y = ground_of(MAN)
    stranger = CaptureReport(9, 0x100001, 0, 0, 0, 0, 0.9, success=True, target_x_mm=round(x * 1000),
                             target_y_mm=round(y * 1000), look=STRANGER)  # someone else, just there
    reports, stats = eptz_capture(network, frame150, tmp_path, tmp_path / "store", heard=stranger)
    confirmed = [r for r in reports if r.success]
    assert confirmed, (reports, stats["vision"])
    report = confirmed[0]
    assert report.target_id == 0x100005 and report.image.startswith("0/1048581-") and report.score > 0
    assert report.jpeg is None  # announce_image is off by default
    assert report.seen_before is None and len(report.look) == len(STRANGER)  # the stranger is not the man
    assert math.hypot(report.target_x_mm / 1000 - x, report.target_y_mm / 1000 - y) < 1.0
    assert stats["vision"]["captures_heard"] >= 1 and "suppressed_seen_before" not in stats["vision"]
    assert stats["vision"]["cameras_followed"] == 1  # camera 9, from its heartbeats in the next cell
    files = sorted((tmp_path / "store" / "0").iterdir())
    assert [f.suffix for f in files] == [".jpg", ".json"]
    meta = json.loads(files[1].read_text())
    assert meta["target_id"] == 0x100005 and meta["camera_id"] == 0 and meta["quality"] > 0.75
    assert meta["source"] == "bus" and meta["distance_m"] < 1.0 and meta["pose"]["zoom"] > 150
    close_up = cv2.imread(str(files[0]))
    assert close_up.shape[0] > 2 * close_up.shape[1] * 0.8  # a standing person's crop: taller than wide
    vision = stats["vision"]
    assert vision["confirmed"] >= 1 and vision["stored"] >= 1 and vision["detect_ms_mean"] > 0
    assert 0 < vision["aim_ms_mean"] < vision["observe_ms_mean"] and vision["image_ms_mean"] > 0  # where time goes


def test_the_man_under_a_new_id_is_seen_before_observed_and_not_stored_again(network, frame150, tmp_path):
    first, _ = eptz_capture(network, frame150, tmp_path, tmp_path / "first")
    earlier = next(r for r in first if r.success)  # camera 0's close-up of the man as target 0x100005
    reports, stats = eptz_capture(network, frame150, tmp_path, tmp_path / "store", target=0x100006, heard=earlier)
    again = [r for r in reports if r.target_id == 0x100006 and r.success]
    assert again, (reports, stats["vision"])
    assert again[0].seen_before == 0x100005 and again[0].image is None  # observed, announced as a repeat
    assert stats["vision"]["suppressed_seen_before"] >= 1 and "stored" not in stats["vision"]
    assert not (tmp_path / "store" / "0").exists() or not any((tmp_path / "store" / "0").iterdir())
    kept = list_captures(tmp_path / "store" / "seen_before")  # kept apart, to check the gate by eye
    assert [c.target_id for c in kept] == [0x100006] and kept[0].sidecar["seen_before"] == 0x100005
    assert list_captures(tmp_path / "store") == []  # not among the close-ups


def test_the_gate_hears_only_the_cameras_near_by(network, frame150, tmp_path):
    """The same earlier close-up of the man, from a camera whose heartbeats come from three
    cells away (45 m): the gate listens where the link does, so it never hears it, and the
    close-up is stored as a new person."""
    first, _ = eptz_capture(network, frame150, tmp_path, tmp_path / "first")
    earlier = next(r for r in first if r.success)
    reports, stats = eptz_capture(network, frame150, tmp_path, tmp_path / "store", target=0x100006, heard=earlier,
                                  heard_at=45.0)
    again = [r for r in reports if r.target_id == 0x100006 and r.success]
    assert again and again[0].seen_before is None and again[0].image, (reports, stats["vision"])
    vision = stats["vision"]
    assert "captures_heard" not in vision and "cameras_followed" not in vision and vision["requests_heard"] > 0


async def until(condition, seconds=5.0):
    deadline = time.monotonic() + seconds
    while not condition() and time.monotonic() < deadline:
        await asyncio.sleep(0.05)
    return condition()


@contextlib.asynccontextmanager
async def placed_gate(cfg, clock, endpoint):
    """Camera ``cfg``'s vision on a Zenoh session of its own, placed at the origin with perceiver 1."""
    gate_session = zenoh.open(zenoh_config("client", connect=[endpoint]))
    vision = Vision(cfg, clock)
    vision.attach(gate_session)
    vision.place((0.0, 0.0), 1)
    try:
        yield vision
    finally:
        await vision.close()
        gate_session.close()


def test_the_gate_hears_the_perceivers_of_the_cameras_it_follows_and_moves_with_its_center(network, tmp_path):
    """Camera 0 (cell 0_0, perceiver 1) follows camera 9 of the next cell, whose nearest
    perceiver is 2: perceiver 2 tracked camera 9's person 11 m away while camera 0's lookalike
    target was tracked, so they are two people — without perceiver 2's requests the gate would
    take the lookalike for him (a walk reaches 11 m in 6 s). Perceiver 3, whom no camera near by
    listens to, is not heard. After a center move three cells east, camera 9 and perceiver 2
    are dropped, and a heartbeat of camera 9 still queued follows no one."""
    endpoint, session = network
    perceivers = [PerceiverRef(id=1, position=(0.0, 20.0), sensing_radius_m=40.0),
                  PerceiverRef(id=2, position=(25.0, 0.0), sensing_radius_m=40.0),
                  PerceiverRef(id=3, position=(0.0, -40.0), sensing_radius_m=40.0)]
    cfg = node_config(0, ZenohSection(connect=[endpoint]), "acn", str(tmp_path / "eptz.sock"),
                      str(tmp_path / "store")).model_copy(update={"perceivers": perceivers})
    clock = LocalClock(0.0, 0.0)
    pubs = {p: session.declare_publisher(keys.perceiver_key("acn", p)) for p in (1, 2, 3)}
    beats = session.declare_publisher(keys.camera_key("acn", HEARTBEAT, (1, 0), 9))
    captures = session.declare_publisher(keys.capture_key("acn", 9))

    def request(perceiver, target, x):
        pubs[perceiver].put(TIM(target, NO_CAMERA, round(x * 1000), 0, 0, 0, timestamp_ms(clock.now()), 0, 0)
                            .encode())

    async def main():
        async with placed_gate(cfg, clock, endpoint) as vision:
            deadline = time.monotonic() + 10.0
            while vision.following.cameras() != {9} and time.monotonic() < deadline:
                beats.put(heartbeat(9, 15.0, 0, clock))  # until the new subscription reaches the router
                await asyncio.sleep(0.1)
            assert vision.following.cameras() == {9}, vision.following.followed
            # The new subscriptions reach the router (a while on a loaded host): perceiver 2 is heard.
            deadline = time.monotonic() + 10.0
            while 0x200001 not in vision.seen_before.requests and time.monotonic() < deadline:
                request(2, 0x200001, 14.0)
                await asyncio.sleep(0.1)
            captures.put(CaptureReport(9, 0x200001, timestamp_ms(clock.now() - 6.0), 15000, 0, 0, 0.9, success=True,
                                       target_x_mm=14000, target_y_mm=0, look=STRANGER).encode())
            assert await until(lambda: vision.counts["captures_heard"] >= 1), vision.counts
            for _ in range(6):
                request(2, 0x200001, 14.0)
                request(1, 0x100005, 3.0)
                request(3, 0x300001, 3.0)
                await asyncio.sleep(0.5)
            await asyncio.sleep(0.3)
            now = clock.now()
            with vision._gate_lock:
                heard = {tid: r.perceiver for tid, r in vision.seen_before.requests.items()}
                match = vision.seen_before.match(now, 0x100005, 3.0, 0.0, now, unpack_look(STRANGER), 0)
                passed = list(vision.seen_before.passed)
            vision.place((35.0, 0.0), 3)
            vision._heard(9, 15.0, 0.0)  # queued on the old cells' subscription
            moved = (vision.following.cameras(), vision.following.perceivers(), set(vision._perceiver_subs))
            await asyncio.sleep(0.3)
            count = vision.counts["captures_heard"]
            captures.put(CaptureReport(9, 0x200002, timestamp_ms(clock.now()), 15000, 0, 0, 0.9, success=True,
                                       target_x_mm=14000, target_y_mm=0, look=STRANGER).encode())
            request(2, 0x200003, 14.0)
            await asyncio.sleep(0.5)
            after = (vision.counts["captures_heard"] - count, 0x200003 in vision.seen_before.requests)
        return heard, match, passed, moved, after

    try:
        heard, match, passed, moved, after = asyncio.run(main())
    finally:
        for pub in (*pubs.values(), beats, captures):
            pub.undeclare()
    assert heard == {0x200001: 2, 0x100005: 1}  # perceiver 3's requests are not heard
    # passed over: his requests put him 11 m off 0.8 s before (the cheap test of reach, asked
    # before "tracked elsewhere", which holds too); without them his capture 6 s old is in reach
    assert match is None and passed and passed[0].startswith(f"{0x200001}: 11.0 m from where he was"), passed
    assert moved == (set(), {3}, {3})
    assert after == (0, False)


def test_a_head_that_plans_its_zoom_is_told_it_with_the_move_and_says_its_sightings(network, frame150, tmp_path):
    """--scene-quality zoom: the core's MoveTo carries the planned zoom, the node sends it in
    device steps with move_to, the e-PTZ zooms as it pans; a confirmed close-up is said on
    capture/<id>/seen before its capture report."""
    endpoint, session = network
    moves, heard = [], []
    sightings = session.declare_subscriber(keys.sighting_key("acn", 0), lambda s: heard.append(
        ("seen", CaptureReport.decode(s.payload.to_bytes()))))
    reports = session.declare_subscriber(keys.capture_key("acn", 0), lambda s: heard.append(
        ("report", CaptureReport.decode(s.payload.to_bytes()))))

    async def main():
        drive = EptzDrive(overview())
        plain_move = drive.move_to

        async def move_to(x, y, z, orientation_deg, zoom=None):
            moves.append(zoom)
            return await plain_move(x, y, z, orientation_deg, zoom)

        drive.move_to = move_to
        cfg = node_config(0, ZenohSection(connect=[endpoint]), "acn", str(tmp_path / "eptz.sock"),
                          str(tmp_path / "store"), "zoom")
        async with eptz_serving(session, drive, frame150, tmp_path):
            await run_node(cfg, session, ground_of(MAN), 12.0,
                           until=lambda: any(kind == "report" and r.success for kind, r in heard))
        return drive

    drive = asyncio.run(main())
    time.sleep(0.3)
    sightings.undeclare()
    reports.undeclare()
    assert moves and all(z is not None and drive.limits.zoom_min <= z for z in moves), moves
    assert max(moves) > 100  # more than the overview's 1× (100 steps): the far man is zoomed on
    kinds = [kind for kind, r in heard if r.success]
    assert kinds[:2] == ["seen", "report"], heard
    seen = next(r for kind, r in heard if kind == "seen")
    assert seen.target_id == 0x100005 and len(seen.look) == len(STRANGER) and seen.target_x_mm is not None


def test_a_close_up_judged_after_the_observation_ended_is_neither_said_nor_stored(network, frame150, tmp_path):
    """Loaded live runs (z3, z4: load average 10-15) judged a third of their close-ups after
    the core's observation time had run out, so the captures failed — but their sightings had
    been said, and two cameras each took the other's ghost for the man both had just taken:
    neither stored him. Here every verdict comes late (``observation_s`` 0.01 s, the least: at
    0.05 s a run judged one of six close-ups in time, and failed)."""
    endpoint, session = network
    said = []
    sightings = session.declare_subscriber(keys.sighting_key("acn", 0), lambda s: said.append(s))
    reports, sub = reports_of(session, 0)

    async def main():
        drive = EptzDrive(overview())
        cfg = scene_node(endpoint, tmp_path, observation_s=0.01)
        async with eptz_serving(session, drive, frame150, tmp_path):
            return await run_node(cfg, session, ground_of(MAN), 6.0)

    stats = asyncio.run(main())
    time.sleep(0.3)
    sightings.undeclare()
    sub.undeclare()
    vision = stats["vision"]
    assert not said and reports and not any(r.success for r in reports), vision
    assert vision.get("late", 0) >= 1 and "confirmed" not in vision, vision
    # nor, once the core has ended it, is the detector run: a loaded camera is spared the work
    assert vision.get("detections_run", 0) <= vision["late"] // 2, json.dumps(vision)
    assert list_captures(tmp_path / "store") == []


def test_the_scene_s_observation_waits_for_a_loaded_vision_s_verdict(network, frame150, tmp_path):
    """Live at load 6-12, verdicts came up to 2.4 s after the image (0.9-2.4 s for the 8 of 40
    lost at the scene's former 1.5 s): a vision that takes 1.8 s more is still in time with the
    scene's node config — confirmed, stored, nothing late."""
    endpoint, session = network
    reports, sub = reports_of(session, 0)

    def prepare(node):
        observe = node.vision.observe

        async def loaded(*args):
            seen = await observe(*args)
            await asyncio.sleep(1.8)  # the executor's detection waiting for a loaded CPU
            return seen

        node.vision.observe = loaded

    async def main():
        drive = EptzDrive(overview())
        cfg = scene_node(endpoint, tmp_path)
        async with eptz_serving(session, drive, frame150, tmp_path):
            return await run_node(cfg, session, ground_of(MAN), 15.0, prepare=prepare,
                                  until=lambda: any(r.success for r in reports))

    stats = asyncio.run(main())
    time.sleep(0.3)
    sub.undeclare()
    vision = stats["vision"]
    assert any(r.success for r in reports) and vision.get("late", 0) == 0, vision
    assert vision["stored"] >= 1


@pytest.mark.parametrize("ends_at_verdict", [True, False])
def test_the_scene_s_observation_ends_at_the_verdict_with_observation_s_its_bound(network, frame150, tmp_path,
                                                                                 ends_at_verdict):
    """``[timers] observation_ends_at_verdict`` (on in the scene's node config): the core leaves
    OBSERVATION as soon as the vision's verdict is in — the camera's time per capture is the
    vision's own (aim, image, detection), not the scene's 3 s bound; off, it is the 3 s."""
    endpoint, session = network
    reports, sub = reports_of(session, 0)

    async def main():
        drive = EptzDrive(overview())
        cfg = scene_node(endpoint, tmp_path, ends_at_verdict=ends_at_verdict)
        assert cfg.timers.observation_s == 3.0
        async with eptz_serving(session, drive, frame150, tmp_path):
            return await run_node(cfg, session, ground_of(MAN), 15.0, until=lambda: any(r.success for r in reports))

    stats = asyncio.run(main())
    time.sleep(0.3)
    sub.undeclare()
    vision = stats["vision"]
    assert any(r.success for r in reports) and vision.get("late", 0) == 0 and vision["stored"] >= 1, vision
    if ends_at_verdict:
        assert vision["observing_ms_mean"] <= vision["observe_ms_mean"] + 300, vision
    else:
        assert vision["observing_ms_mean"] >= 2900, vision


def test_a_close_up_ended_at_its_verdict_still_yields_to_an_earlier_one_said_after_it(network, frame150, tmp_path):
    """Live (s25 v1): the observation ended at the verdict, camera 0's gate judged the man at
    once and stored him, and camera 2's sighting of him, exposed 0.1 s earlier, came 30 ms
    later: both stored. The gate judges observation_s after the exposure: camera 9's sighting,
    exposed 0.1 s before camera 0's and said after camera 0's verdict, makes camera 0 yield."""
    endpoint, session = network
    said = []
    sightings = session.declare_subscriber(keys.sighting_key("acn", 0),
                                           lambda s: said.append(CaptureReport.decode(s.payload.to_bytes())))
    reports, sub = reports_of(session, 0)

    async def camera_9(node):
        beats = session.declare_publisher(keys.camera_key("acn", HEARTBEAT, keys.cell_of(15.0, 0.0, 10.0), 9))
        seen = session.declare_publisher(keys.sighting_key("acn", 9))
        try:
            for k in itertools.count():
                beats.put(heartbeat(9, 15.0, k, node.clock))
                if said and said[0].success:
                    seen.put(replace(said[0], camera_id=9, target_id=0x100006,
                                     timestamp_ms=said[0].timestamp_ms - 100).encode())
                await asyncio.sleep(0.1)
        finally:
            beats.undeclare()
            seen.undeclare()

    tasks = []

    def prepare(node):
        tasks.append(asyncio.get_running_loop().create_task(camera_9(node)))

    async def main():
        drive = EptzDrive(overview())
        cfg = scene_node(endpoint, tmp_path)
        assert cfg.timers.observation_ends_at_verdict
        async with eptz_serving(session, drive, frame150, tmp_path):
            stats = await run_node(cfg, session, ground_of(MAN), 20.0, prepare=prepare,
                                   until=lambda: any(r.success for r in reports))
        tasks[0].cancel()
        return stats

    stats = asyncio.run(main())
    time.sleep(0.3)
    sightings.undeclare()
    sub.undeclare()
    vision = stats["vision"]
    done = [r for r in reports if r.success]
    assert done and done[0].seen_before == 0x100006, (done, vision)
    assert vision["observing_ms_mean"] < 2000 and "stored" not in vision, vision  # the head was free at once
    assert list_captures(tmp_path / "store") == []


def test_a_close_up_of_a_target_the_core_gave_up_mid_observation_is_neither_said_nor_kept(network, frame150,
                                                                                          tmp_path):
    """§5.2.5 case 2(b): while camera 0 observes the man, camera 9 says it has observed him;
    the core yields without a CaptureDone. The image camera 0 took meanwhile reaches the
    vision only after that: its verdict is late — no sighting said (a ghost for the other
    cameras' gates), none kept for a retry of the target."""
    endpoint, session = network
    said = []
    sightings = session.declare_subscriber(keys.sighting_key("acn", 0), lambda s: said.append(s))
    reports, sub = reports_of(session, 0)
    given_up, nodes = [], []

    def prepare(node):
        nodes.append(node)
        observe = node.vision.observe
        cell = keys.cell_of(*node.core.center, node.cfg.network_reach.cell_size_m)
        tims = session.declare_publisher(keys.camera_key("acn", "tim", cell, 9))

        async def observe_then_yield(action, *rest):
            seen = await observe(action, *rest)
            x, y = ground_of(MAN)
            for _ in range(50):  # camera 9 observed him: said until the core has heard it
                tims.put(TIM(action.target_id, 9, round(x * 1000), round(y * 1000), 0, 0,
                             timestamp_ms(node.clock.now()), 1, 1).encode())
                if await until(lambda: node.core.state is not State.OBSERVATION, 0.2):
                    given_up.append((seen.target_id, bool(seen.detections)))
                    break
            return seen

        node.vision.observe = observe_then_yield

    async def main():
        drive = EptzDrive(overview())
        cfg = scene_node(endpoint, tmp_path, observation_s=30.0)
        async with eptz_serving(session, drive, frame150, tmp_path):
            return await run_node(cfg, session, ground_of(MAN), 20.0, prepare=prepare,
                                  until=lambda: given_up and judged(nodes[0].vision.counts))

    def judged(counts):
        return counts["late"] + counts["confirmed"] >= 1

    stats = asyncio.run(main())
    time.sleep(0.3)
    sightings.undeclare()
    sub.undeclare()
    vision = stats["vision"]
    assert given_up and given_up[0] == (0x100005, True), (given_up, vision)  # the man was in the image
    assert not said and not reports, (said, reports, vision)  # no CaptureDone: no capture report either
    assert vision["late"] >= 1 and "confirmed" not in vision and not nodes[0].vision._pending, vision
    assert list_captures(tmp_path / "store") == []


def test_a_close_up_said_before_the_core_gave_the_target_up_is_withdrawn(network, frame150, tmp_path):
    """Camera 0 confirms the man and says its sighting at once; then camera 9 says it has
    observed him, and the core yields (no CaptureDone). The sighting is withdrawn — said again
    as a failed capture — so no other gate keeps a ghost for a person camera 0 never stored;
    no capture report, no close-up kept. (An observation that ends at its verdict, as the
    scene's, leaves no such window: here it waits out its time.)"""
    endpoint, session = network
    said = []
    sightings = session.declare_subscriber(keys.sighting_key("acn", 0),
                                           lambda s: said.append(CaptureReport.decode(s.payload.to_bytes())))
    reports, sub = reports_of(session, 0)
    given_up, nodes = [], []

    async def yield_once_confirmed(node):
        cell = keys.cell_of(*node.core.center, node.cfg.network_reach.cell_size_m)
        tims = session.declare_publisher(keys.camera_key("acn", "tim", cell, 9))
        await until(lambda: node.vision.counts["confirmed"] >= 1, 15.0)
        x, y = ground_of(MAN)
        for _ in range(50):  # camera 9 observed him: said until the core has heard it
            tims.put(TIM(0x100005, 9, round(x * 1000), round(y * 1000), 0, 0, timestamp_ms(node.clock.now()),
                         1, 1).encode())
            if await until(lambda: node.core.state is not State.OBSERVATION, 0.2):
                given_up.append(node.vision.counts["confirmed"])
                break
        tims.undeclare()

    def prepare(node):
        nodes.append(node)
        nodes.append(asyncio.get_running_loop().create_task(yield_once_confirmed(node)))

    async def main():
        drive = EptzDrive(overview())
        cfg = scene_node(endpoint, tmp_path, observation_s=30.0, observation_ends_at_verdict=False)
        async with eptz_serving(session, drive, frame150, tmp_path):
            stats = await run_node(cfg, session, ground_of(MAN), 20.0, prepare=prepare,
                                   until=lambda: given_up and len(said) >= 2)
            await nodes[1]
            return stats

    stats = asyncio.run(main())
    time.sleep(0.3)
    sightings.undeclare()
    sub.undeclare()
    vision = stats["vision"]
    assert given_up == [1], (given_up, vision)
    assert [(r.target_id, r.success, r.look is not None) for r in said] == [(0x100005, True, True),
                                                                           (0x100005, False, False)], said
    assert said[0].timestamp_ms == said[1].timestamp_ms and vision["sightings_withdrawn"] == 1, vision
    assert not reports and list_captures(tmp_path / "store") == []


def test_the_end_of_an_observation_is_told_to_the_vision_before_the_next_input(tmp_path):
    """The capture report goes out from a task of its own (after the close-up is stored), but
    the vision learns at once that the observation ended: a result already queued behind the
    ``CaptureDone`` (the node awaited its drive meanwhile) is handled as late, not judged."""

    async def main():
        cfg = node_config(0, ZenohSection(connect=["tcp/127.0.0.1:9"]), "acn", str(tmp_path / "none.sock"), None)
        node = Node(cfg)
        node._open_vision()
        observation = node.vision.begin()
        queued = Seen(0x100005, 0.9, node.clock.now(), failure="frame", observation=observation)
        report = CaptureReport(0, 0x100005, timestamp_ms(node.clock.now()), 0, 0, 0, 0.9)
        node._execute([CaptureDone(report, False)])  # the core, IDLE again, ended the observation
        node.inbox.put_nowait(("seen", queued))
        node._inputs["seen"](node.clock.now(), *node.inbox.get()[1:])  # before the report's task ran
        return dict(node.vision.counts), len(node._tasks)

    counts, tasks = asyncio.run(main())
    assert counts.get("late") == 1 and "failed_frame" not in counts, counts
    assert tasks == 1  # the capture report's, not yet run


def test_empty_ground_is_not_confirmed_and_the_target_released(network, frame150, tmp_path):
    endpoint, session = network
    reports, sub = reports_of(session, 0)
    released = []
    tims = session.declare_subscriber("acn/acn/tim/**", lambda s: released.append(TIM.decode(s.payload.to_bytes())))

    async def main():
        drive = EptzDrive(overview())
        cfg = scene_node(endpoint, tmp_path)
        async with eptz_serving(session, drive, frame150, tmp_path):
            return await run_node(cfg, session, ground_of(GRASS), 8.0, until=lambda: bool(reports))

    stats = asyncio.run(main())
    time.sleep(0.3)
    sub.undeclare()
    tims.undeclare()
    assert reports and not any(r.success for r in reports)
    assert any(t.target_id == 0x100005 and not t.scheduled and not t.observed for t in released)
    assert not (tmp_path / "store" / "0").exists() or not any((tmp_path / "store" / "0").iterdir())
    assert stats["vision"].get("no_detection", 0) + stats["vision"].get("too_far", 0) >= 1


# --- an Axis camera's snapshots ------------------------------------------------------------------


def _fake_axis():
    path = pathlib.Path(__file__).parent / "layer0_sensing" / "fake_axis.py"
    spec = importlib.util.spec_from_file_location("fake_axis", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture
def axis_camera():
    """``axis_camera(**options)`` starts the fake Axis camera of layer0_sensing/fake_axis.py."""
    started = []

    def start(*args, **kwargs):
        started.append(_fake_axis().FakeAxisCamera(*args, **kwargs).start())
        return started[-1]

    yield start
    for camera in started:
        camera.stop()


def axis_view(fake_head, frame, mount, hfov, size=(768, 576)):
    """What the fake Axis camera sees: the overview frame through its head's pan, tilt and zoom
    (magnification 1 + 9·(zoom − 1)/9998), from the overview's centre."""

    def snapshot():
        pan, tilt, zoom = fake_head.position()
        m = 1.0 + 9.0 * (zoom - 1) / 9998.0
        w, h = size
        camera = PinholeCamera.from_fov(w, h, hfov, (mount.x, mount.y, mount.z), mount.to_heading(pan),
                                        tilt).zoomed(m)
        return cv2.warpPerspective(frame, view_warp(overview(), camera), size)

    return snapshot


def axis_config(endpoint, tmp_path, url, actuator):
    password = tmp_path / "password"
    password.write_text("s3cret\n")
    cfg = node_config(0, ZenohSection(connect=[endpoint]), "acn", actuator, str(tmp_path / "store"))
    vision = cfg.vision.model_copy(update={"snapshot_url": url, "user": "root", "password_file": str(password),
                                           "zoom_table": [(1.0, 1.0), (9999.0, 10.0)], "source": "auto"})
    return cfg.model_copy(update={"actuator": ActuatorSection(driver="axis", address=actuator), "vision": vision})


def test_an_axis_snapshot_of_the_man_is_confirmed(network, frame150, tmp_path, axis_camera):
    endpoint, session = network
    o = overview()
    mount = MountCalibration(*o.position, pan_zero_heading_deg=o.heading_deg, pan_sign=-1)
    camera = axis_camera("root", "s3cret", limits={"MinPan": -170.0, "MaxPan": 170.0, "MinTilt": -90.0,
                                                   "MaxTilt": 10.0, "MinZoom": 1, "MaxZoom": 9999})
    camera.snapshot = axis_view(camera.head, frame150, mount, o.hfov_deg)
    reports, sub = reports_of(session, 0)

    async def main():
        drive = AxisDrive(VapixClient(camera.url, "root", "s3cret"), mount, poll_interval=0.05)
        await drive.open()
        server = ActuatorServer(drive, str(tmp_path / "axis.sock"))
        await server.start()
        cfg = axis_config(endpoint, tmp_path, camera.url, str(tmp_path / "axis.sock"))
        try:
            return await run_node(cfg, session, ground_of(MAN), 14.0,
                                  until=lambda: any(r.success for r in reports))
        finally:
            await server.close()

    stats = asyncio.run(main())
    time.sleep(0.3)
    sub.undeclare()
    assert any(r.success for r in reports), stats["vision"]
    assert any(r["path"] == "/axis-cgi/jpg/image.cgi" and r["ok"] for r in camera.requests)
    meta = json.loads(next((tmp_path / "store" / "0").glob("*.json")).read_text())
    assert meta["source"] == "snapshot"


def test_a_camera_whose_snapshots_fail_releases_its_targets_and_goes_on(network, tmp_path, axis_camera, caplog):
    endpoint, session = network
    o = overview()
    mount = MountCalibration(*o.position, pan_zero_heading_deg=o.heading_deg, pan_sign=-1)
    camera = axis_camera("root", "s3cret", snapshot_fail=503)
    reports, sub = reports_of(session, 0)

    async def main():
        drive = AxisDrive(VapixClient(camera.url, "root", "s3cret"), mount, poll_interval=0.05)
        await drive.open()
        server = ActuatorServer(drive, str(tmp_path / "axis.sock"))
        await server.start()
        cfg = axis_config(endpoint, tmp_path, camera.url, str(tmp_path / "axis.sock"))
        try:
            return await run_node(cfg, session, ground_of(MAN), 12.0,
                                  until=lambda: len(reports) >= 2)
        finally:
            await server.close()

    with caplog.at_level("WARNING", logger="acn.vision"):
        stats = asyncio.run(main())
    time.sleep(0.3)
    sub.undeclare()
    assert len(reports) >= 2 and not any(r.success for r in reports)  # it tried again: the node went on
    assert stats["vision"]["snapshot_failures"] >= 2
    warnings = [r.getMessage() for r in caplog.records if "503" in r.getMessage()]
    assert len(warnings) == 1  # logged once, then counted


@pytest.mark.parametrize("change, says", [
    ({"vision": {"detector_model": "/no/such/model.yml"}}, "HOG model file '/no/such/model.yml' does not exist"),
    ({"captures": {"dir": "/proc/no-store"}}, "[captures] capture store /proc/no-store/0: cannot write there"),
])
def test_a_missing_model_or_an_unwritable_store_stops_the_node_at_once_in_one_line(tmp_path, change, says):
    cfg = node_config(0, ZenohSection(connect=["tcp/127.0.0.1:9"]), "acn", str(tmp_path / "none.sock"), None)
    data = cfg.model_dump(mode="json")
    for section, values in change.items():
        data[section].update(values)
    path = tmp_path / "cam0.toml"
    path.write_text(to_toml(data))
    started = time.monotonic()
    result = subprocess.run([sys.executable, "-m", "acn_mw.commands.node", "--id", "0", "--config", str(path)],
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 1 and "Traceback" not in result.stdout + result.stderr
    errors = [line for line in result.stdout.splitlines() if " ERROR " in line]
    assert len(errors) == 1 and says in errors[0], result.stdout
    assert time.monotonic() - started < 30  # before waiting for the drive


def test_a_followed_camera_gone_quiet_is_dropped_without_another_heartbeat(network, tmp_path):
    """Camera 9 is heard once, then no more (its node stopped, or moved far away): after
    ``ttl_s`` the gate stops following it and undeclares its subscriptions, though no other
    heartbeat comes to tell — its own perceiver's requests go on."""
    endpoint, session = network
    cfg = node_config(0, ZenohSection(connect=[endpoint]), "acn", str(tmp_path / "eptz.sock"), None)
    cfg = cfg.model_copy(update={"timers": cfg.timers.model_copy(update={"ttl_s": 1.0})})
    clock = LocalClock(0.0, 0.0)
    tr = session.declare_publisher(keys.perceiver_key("acn", 1))
    beats = session.declare_publisher(keys.camera_key("acn", HEARTBEAT, (1, 0), 9))

    async def main():
        async with placed_gate(cfg, clock, endpoint) as vision:
            deadline = time.monotonic() + 10.0
            while vision.following.cameras() != {9} and time.monotonic() < deadline:
                beats.put(heartbeat(9, 15.0, 0, clock))  # until the new subscription reaches the router
                await asyncio.sleep(0.1)
            followed = (vision.following.cameras(), set(vision._camera_subs))
            quiet = clock.now()
            while clock.now() - quiet < 2.5:
                tr.put(TIM(0x100005, NO_CAMERA, 3000, 0, 0, 0, timestamp_ms(clock.now()), 0, 0).encode())
                await asyncio.sleep(0.2)
            return followed, (vision.following.cameras(), set(vision._camera_subs)), vision.counts["requests_heard"]

    try:
        followed, after, requests_heard = asyncio.run(main())
    finally:
        tr.undeclare()
        beats.undeclare()
    assert followed == ({9}, {9})
    assert requests_heard >= 5 and after == (set(), set()), after


def test_a_heartbeat_or_request_still_on_its_way_after_close_is_dropped_quietly(network, tmp_path):
    """Zenoh may hand over a sample after the node's loop has closed: no RuntimeError traceback
    from a callback on a closed loop."""
    endpoint, session = network
    cfg = node_config(0, ZenohSection(connect=[endpoint]), "acn", str(tmp_path / "eptz.sock"), None)
    clock = LocalClock(0.0, 0.0)
    samples = []
    sub = session.declare_subscriber("acn/acn/**", samples.append)
    beats = session.declare_publisher(keys.camera_key("acn", HEARTBEAT, (1, 0), 9))
    tr = session.declare_publisher(keys.perceiver_key("acn", 1))
    gate_session = zenoh.open(zenoh_config("client", connect=[endpoint]))

    async def main():
        vision = Vision(cfg, clock)
        vision.attach(gate_session)
        vision.place((0.0, 0.0), 1)
        await vision.close()
        return vision

    try:
        vision = asyncio.run(main())  # its loop is closed now
        for _ in range(50):
            beats.put(heartbeat(9, 15.0, 0, clock))
            tr.put(TIM(0x100005, NO_CAMERA, 3000, 0, 0, 0, timestamp_ms(clock.now()), 0, 0).encode())
            time.sleep(0.05)
            if {"hb", "tr"} <= {str(s.key_expr).split("/")[2] for s in samples}:
                break
        beat = next(s for s in samples if "/hb/" in str(s.key_expr))
        request = next(s for s in samples if "/tr/" in str(s.key_expr))
        vision._heartbeat(beat)
        vision._requests_of(1)(request)
    finally:
        sub.undeclare()
        beats.undeclare()
        tr.undeclare()
        gate_session.close()
    assert vision.counts["requests_heard"] == 1


def test_the_gate_s_subscriptions_start_no_thread_each_and_still_hear(network, tmp_path):
    """Issue 13/17: the gate follows six cameras of the next cell (two subscriptions each: 12)
    and two perceivers, besides its 9 heartbeat cells — each on Zenoh's own thread, not a
    Python thread per callback (that was 12 + 2 more); their captures and requests are heard,
    and a sighting withdrawn is forgotten."""
    endpoint, session = network
    perceivers = [PerceiverRef(id=p, position=(10.0 * p, 0.0), sensing_radius_m=40.0) for p in (1, 2, 3)]
    cfg = node_config(0, ZenohSection(connect=[endpoint]), "acn", str(tmp_path / "eptz.sock"),
                      None).model_copy(update={"perceivers": perceivers})
    clock = LocalClock(0.0, 0.0)
    cameras = range(9, 15)
    beats = {c: session.declare_publisher(keys.camera_key("acn", HEARTBEAT, (1, 0), c)) for c in cameras}
    captures = {c: session.declare_publisher(keys.capture_key("acn", c)) for c in cameras}
    tr = {p: session.declare_publisher(keys.perceiver_key("acn", p)) for p in (1, 2, 3)}

    def threads():
        return len(list(pathlib.Path("/proc/self/task").iterdir()))

    async def main():
        gate_session = zenoh.open(zenoh_config("client", connect=[endpoint]))
        vision = Vision(cfg, clock)
        vision.attach(gate_session)
        await asyncio.sleep(0.3)
        before = threads()
        vision.place((0.0, 0.0), 1)
        try:
            deadline = time.monotonic() + 10.0
            while vision.following.cameras() != set(cameras) and time.monotonic() < deadline:
                for c, pub in beats.items():  # cameras 9-14 at 11-16 m: perceivers 1 and 2 are theirs
                    pub.put(heartbeat(c, 2.0 + c, 0, clock))
                await asyncio.sleep(0.1)
            added = threads() - before
            followed = (vision.following.cameras(), set(vision._perceiver_subs))
            deadline = time.monotonic() + 10.0
            while time.monotonic() < deadline and (vision.counts["captures_heard"] < len(cameras)
                                                   or vision.counts["requests_heard"] < 2):
                for c, pub in captures.items():
                    pub.put(CaptureReport(c, 0x200000 + c, timestamp_ms(clock.now()), 15000, 0, 0, 0.9, success=True,
                                          target_x_mm=14000, target_y_mm=0, look=STRANGER).encode())
                for p in (1, 2):
                    tr[p].put(TIM(0x100000 + p, NO_CAMERA, 3000, 0, 0, 0, timestamp_ms(clock.now()), 0, 0).encode())
                await asyncio.sleep(0.2)
            with vision._gate_lock:
                heard = (set(vision.seen_before.latest), {t for t in vision.seen_before.requests})
            # camera 9 says a close-up, then withdraws it (its core gave the target up)
            sighting = CaptureReport(9, 0x300009, timestamp_ms(clock.now()), 15000, 0, 0, 0.9, success=True,
                                     target_x_mm=14000, target_y_mm=0, look=STRANGER)
            sightings.put(sighting.encode())
            await until(lambda: 0x300009 in vision.seen_before.latest)
            said = 0x300009 in vision.seen_before.latest
            sightings.put(replace(sighting, success=False, target_x_mm=None, target_y_mm=None, look=None).encode())
            await until(lambda: vision.counts["withdrawals_heard"] >= 1)
            withdrawn = (said, 0x300009 in vision.seen_before.latest, vision.counts["withdrawals_heard"])
        finally:
            await vision.close()
            gate_session.close()
        return added, followed, heard, withdrawn

    sightings = session.declare_publisher(keys.sighting_key("acn", 9))
    try:
        added, followed, heard, withdrawn = asyncio.run(main())
    finally:
        for pub in (*beats.values(), *captures.values(), *tr.values(), sightings):
            pub.undeclare()
    assert followed == (set(cameras), {1, 2})
    assert added <= 2, added  # a thread per callback: 9 heartbeats (already Zenoh's) + 12 + 2 = 14 more
    assert heard == ({0x200000 + c for c in cameras}, {0x100001, 0x100002})
    assert withdrawn == (True, False, 1)
