"""The electronic PTZ drive: its head's rate limits, its events, its view of a real video, its
command as a real process publishing on a real frame bus."""

import asyncio
import math
import signal
import subprocess
import sys
import time

import cv2
import numpy as np
import pytest
import zenoh

from acn_mw.cross_layer.frame_bus import FrameSubscriber
from acn_mw.layer0_sensing.actuator_client import SyncActuatorClient
from acn_mw.layer0_sensing.drive import DriveError
from acn_mw.layer0_sensing.eptz import EptzDrive, ViewPublisher
from acn_mw.layer0_sensing.frames import Frame, FrameSource
from acn_mw.layer0_sensing.pinhole import PinholeCamera
from acn_mw.layer1_comm.zenoh_io.session import free_tcp_port, wait_for_tcp, zenoh_config

OVERVIEW = PinholeCamera(768, 576, 800.0, (0.0, 0.0, 6.75), 90.0, 0.0, cx=383.5, cy=-39.4)


class Clock:
    def __init__(self, t=1000.0):
        self.t = t

    def now(self):
        return self.t


def test_each_axis_slews_at_its_rate_and_the_goal_is_reached_when_all_are():
    clock = Clock()
    drive = EptzDrive(OVERVIEW, clock=clock, pan_rate=40.0, tilt_rate=20.0, zoom_rate=200.0)
    pan0, tilt0, zoom0 = drive.pose_at(clock.t)
    assert zoom0 == 100 and drive.limits.pan_min < 0 < drive.limits.pan_max

    async def go():
        return await drive.absolute(10.0, tilt0 - 5.0, 500)

    eta = asyncio.run(go())
    assert eta == pytest.approx(max(10 / 40, 5 / 20, 400 / 200))  # zoom is the slowest: 2 s
    pan, tilt, zoom = drive.pose_at(clock.t + 0.125)
    assert pan == pytest.approx(5.0) and tilt == pytest.approx(tilt0 - 2.5) and zoom == pytest.approx(125.0)
    assert drive.pose_at(clock.t + 10) == pytest.approx((10.0, tilt0 - 5.0, 500.0))
    assert drive.state_at(clock.t + 1).moving and not drive.state_at(clock.t + 2.5).moving


def test_move_to_turns_to_a_world_heading_and_refuses_one_outside_the_overview():
    clock = Clock()
    drive = EptzDrive(OVERVIEW, clock=clock)

    async def go(heading):
        return await drive.move_to(0, 0, 0, heading)

    eta = asyncio.run(go(80.0))  # 10° right of the overview's heading 90°
    assert eta == pytest.approx(10.0 / 90.0)
    state = drive.state_at(clock.t + 1)
    assert state.pan_deg == pytest.approx(10.0) and state.orientation_deg == pytest.approx(80.0)
    assert (state.x, state.y, state.z) == OVERVIEW.position and state.driver == "eptz" and state.kind == "ptz"
    with pytest.raises(DriveError, match="outside the overview"):
        asyncio.run(go(0.0))
    with pytest.raises(DriveError, match="zoom 50"):
        asyncio.run(drive.absolute(None, None, 50))


def test_move_to_with_a_planned_zoom_zooms_as_it_turns():
    clock = Clock()
    drive = EptzDrive(OVERVIEW, clock=clock)
    asyncio.run(drive.move_to(0, 0, 0, 80.0, 300))
    state = drive.state_at(clock.t + 10)
    assert state.pan_deg == pytest.approx(10.0) and state.zoom == pytest.approx(300.0)
    asyncio.run(drive.move_to(0, 0, 0, 80.0, 10))  # below the overview's 1×: its end stop
    assert drive.state_at(clock.t + 20).zoom == pytest.approx(drive.limits.zoom_min)


def test_events_moving_then_arrived_on_the_host_clock():
    async def main():
        drive = EptzDrive(OVERVIEW, pan_rate=100.0)
        events = []
        drive.set_listener(lambda event, state: events.append((event, state.pan_deg)))
        eta = await drive.absolute(-10.0, None, None)
        await asyncio.sleep(eta + 0.15)
        await drive.continuous(50, 0, 0)
        await asyncio.sleep(0.1)
        await drive.stop()
        return eta, events

    eta, events = asyncio.run(main())
    assert eta == pytest.approx(0.1)
    kinds = [e for e, _ in events]
    assert kinds == ["moving", "arrived", "moving", "stopped"]
    assert events[1][1] == pytest.approx(-10.0, abs=1e-6)
    assert events[3][1] > -10.0 + 2.0  # the continuous pan (50 % of 100 °/s, to the right) ran ~0.1 s


def test_the_view_shows_the_overview_turned_and_zoomed(vtest):
    """A person-sized patch of a real vtest frame, seen through a zoomed view aimed at it, is the
    same image: the view's pixel grid, warped back by the models, matches the overview."""
    frame = cv2.VideoCapture(str(vtest)).read()[1]
    clock = Clock()
    drive = EptzDrive(OVERVIEW, clock=clock, view_size=(640, 480))
    ground = OVERVIEW.to_ground([[605.0, 312.0]])[0]  # where someone walks in vtest

    async def aim():
        heading = math.degrees(math.atan2(ground[1], ground[0]))
        tilt = math.degrees(math.atan2(0.85 - 6.75, math.hypot(*ground)))
        return await drive.absolute(drive.mount.to_pan(heading), tilt, 300)

    asyncio.run(aim())
    clock.t += 10
    view = drive.render(frame, clock.t)
    cam = drive.view_camera(clock.t)
    centre = cam.project([[ground[0], ground[1], 0.85]])[0]
    assert centre == pytest.approx((cam.cx, cam.cy), abs=0.5)
    # sample the view on a grid, map the pixels to the overview through the models, compare
    us, vs = np.meshgrid(np.arange(80, 560, 40.0), np.arange(60, 420, 40.0))
    pixels = np.column_stack([us.ravel(), vs.ravel()])
    rays = cam.rays(pixels)
    back = OVERVIEW.project(np.asarray(OVERVIEW.position) + 20 * rays)
    seen = view[vs.astype(int).ravel(), us.astype(int).ravel()].astype(float)
    source = np.array([cv2.getRectSubPix(frame, (1, 1), tuple(map(float, p)))[0, 0] for p in back])
    assert np.median(np.abs(seen - source)) < 12  # interpolation apart, the same pixels


class Frames(FrameSource):
    fps = 10.0

    def __init__(self, images, start):
        self.images, self.start, self.k = images, start, 0

    def read(self):
        if self.k >= len(self.images):
            return None
        frame = Frame(self.k, self.start + self.k / self.fps, self.images[self.k])
        self.k += 1
        return frame


def test_the_view_thread_renders_each_frame_at_the_pose_of_its_exposure():
    clock = Clock(0.0)
    drive = EptzDrive(OVERVIEW, clock=clock, pan_rate=10.0)
    asyncio.run(drive.absolute(5.0, None, None))  # pans 0 → 5° over 0.5 s
    got = []
    images = [np.full((576, 768, 3), k, np.uint8) for k in range(8)]
    views = ViewPublisher(drive, Frames(images, 0.0), lambda i, t, v: got.append((i, t, v.shape)),
                          wanted=lambda: True)
    views.start()
    views.ended.wait(5)
    assert [g[0] for g in got] == list(range(8)) and got[3][1] == pytest.approx(0.3)
    assert got[0][2] == (576, 768, 3) and views.stats.rendered == 8
    ignored = ViewPublisher(drive, Frames(images, 0.0), lambda *a: got.append(a), wanted=lambda: False)
    ignored.start()
    ignored.ended.wait(5)
    assert ignored.stats.frames == 8 and ignored.stats.rendered == 0


# --- the command -----------------------------------------------------------------------------


@pytest.fixture
def router():
    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    process = subprocess.Popen([sys.executable, "-m", "acn_mw", "router", "--listen", endpoint],
                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    assert wait_for_tcp(endpoint, 15.0)
    yield endpoint
    process.terminate()
    process.wait(10)


@pytest.mark.multiprocess
def test_acn_actuator_eptz_serves_the_head_and_publishes_its_view(vtest, router, tmp_path):
    listen = str(tmp_path / "eptz.sock")
    process = subprocess.Popen(
        [sys.executable, "-m", "acn_mw", "actuator", "--driver", "eptz", "--listen", listen, "--video", str(vtest),
         "--camera-id", "7", "--router", router, "--position", "0,0,6.75", "--pan-zero-heading", "90",
         "--hfov", "51.28", "--principal", "383.5,-39.4", "--view-size", "352x288", "--loop"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    session = zenoh.open(zenoh_config("client", connect=[router]))
    try:
        lines = []
        while not any("serving the" in line for line in lines) and process.poll() is None:
            lines.append(process.stdout.readline())
        assert "serving the eptz drive" in lines[-1] and "acn/acn/cam/7/frame" in lines[-1], lines
        frames = FrameSubscriber(session, "acn", 7)
        with SyncActuatorClient(listen, connect_retry=5.0) as client:
            state = client.query()
            assert state.driver == "eptz" and state.z == pytest.approx(6.75) and state.zoom == 100
            eta = client.absolute(-5.0, -20.0, 400)
            assert eta is not None and eta > 0
            time.sleep(eta + 0.2)
            after = time.time() % 86400
            frame = None
            deadline = time.monotonic() + 10
            while time.monotonic() < deadline:
                frame = frames.recv()
                if frame.capture_time > after:
                    break
            assert frame is not None and frame.camera_id == 7 and frame.image.shape == (288, 352, 3)
            assert abs(frame.capture_time - time.time() % 86400) < 2.0  # stamped on the host's clock
            assert client.query().zoom == 400
        frames.close()
    finally:
        session.close()
        process.send_signal(signal.SIGINT)
        assert process.wait(15) == 0


@pytest.mark.parametrize("args, says", [
    (["--video", "/no/such.avi", "--camera-id", "1"], "--video /no/such.avi"),
    (["--camera-id", "1"], "needs --video"),
    (["--video", "VTEST"], "needs --camera-id"),
    (["--video", "VTEST", "--camera-id", "1", "--view-size", "big"], "--view-size 'big'"),
    (["--video", "VTEST", "--camera-id", "1", "--zoom", "20"], "zoom 20"),
])
def test_bad_eptz_arguments_are_one_line_and_exit_2(vtest, tmp_path, args, says):
    args = [str(vtest) if a == "VTEST" else a for a in args]
    result = subprocess.run([sys.executable, "-m", "acn_mw", "actuator", "--driver", "eptz", "--listen",
                             str(tmp_path / "s"), *args], capture_output=True, text=True, timeout=60)
    assert result.returncode == 2
    assert says in result.stderr and len(result.stderr.strip().splitlines()) == 1, result.stderr


@pytest.mark.multiprocess
def test_no_router_is_one_line_and_exit_1(vtest, tmp_path):
    result = subprocess.run([sys.executable, "-m", "acn_mw", "actuator", "--driver", "eptz", "--listen",
                             str(tmp_path / "s"), "--video", str(vtest), "--camera-id", "1", "--router",
                             f"tcp/127.0.0.1:{free_tcp_port()}"], capture_output=True, text=True, timeout=60)
    assert result.returncode == 1
    assert "cannot open the Zenoh session" in result.stderr and "Traceback" not in result.stderr
