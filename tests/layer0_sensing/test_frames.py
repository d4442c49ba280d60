"""Frame sources through real OpenCV: a written video file, an HTTP stream from a real server, failures, the synthetic camera."""

import functools
import http.server
import os
import threading

import cv2
import numpy as np
import pytest

from acn_mw.layer0_sensing.clock import LocalClock
from acn_mw.layer0_sensing.video import VideoError
from acn_mw.layer0_sensing.frames import SyntheticSource, VideoSource, open_source


@pytest.fixture
def video(tmp_path):
    path = tmp_path / "clip.avi"
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 12.5, (96, 64))
    for k in range(10):
        image = np.zeros((64, 96, 3), np.uint8)
        image[:, k * 8:(k + 1) * 8] = 255
        writer.write(image)
    writer.release()
    return str(path)


def test_video_file_frames_carry_index_capture_time_and_pixels(video):
    clock = LocalClock(offset_s=1000.0)
    before = clock.now()
    with VideoSource(video, clock) as source:
        frames = list(source)
        after = clock.now()
        assert source.fps == pytest.approx(12.5)
    assert [f.index for f in frames] == list(range(10))
    times = [f.capture_time for f in frames]
    assert before <= times[0] and times == sorted(times) and times[-1] <= after
    assert all(f.image.shape == (64, 96, 3) and f.image.dtype == np.uint8 for f in frames)
    bright_column = [int(np.argmax(f.image[32, :, 0])) // 8 for f in frames]
    assert bright_column == list(range(10))  # frame k has its bright stripe at k (through JPEG)


def test_loop_and_max_frames(video):
    with VideoSource(video, LocalClock(), loop=True, max_frames=25) as source:
        frames = list(source)
    assert len(frames) == 25 and frames[-1].index == 24
    assert np.array_equal(frames[10].image, frames[0].image)


def test_sources_that_cannot_open_name_themselves(tmp_path):
    with pytest.raises(VideoError, match="does not exist"):
        VideoSource(str(tmp_path / "missing.mp4"), LocalClock())
    not_video = tmp_path / "notes.txt"
    not_video.write_text("hello")
    with pytest.raises(VideoError, match="cannot open video file"):
        VideoSource(str(not_video), LocalClock())
    with pytest.raises(VideoError, match="cannot open capture device 63"):
        VideoSource(63, LocalClock())
    with pytest.raises(VideoError, match="cannot open stream"):
        VideoSource("rtsp://127.0.0.1:1/none", LocalClock())


def test_synthetic_source_is_deterministic_and_moves():
    source = SyntheticSource(LocalClock(), width=352, height=288, fps=25, count=5, realtime=False)
    frames = list(source)
    assert [f.index for f in frames] == [0, 1, 2, 3, 4]
    assert frames[0].image.shape == (288, 352, 3)
    assert np.array_equal(frames[3].image, source.render(3))
    assert not np.array_equal(frames[0].image, frames[4].image)


def test_open_source_from_the_frames_config(video):
    clock = LocalClock()
    assert isinstance(open_source("synthetic", "", clock, fps=10), SyntheticSource)
    with open_source("file", video, clock) as source:
        assert source.read().index == 0 and source.loop
    for kind, uri, text in [("url", "camera.local", "not a URL"), ("device", "front", "not a device index"),
                            ("none", "", "not synthetic, file")]:
        with pytest.raises(VideoError, match=text):
            open_source(kind, uri, clock)


def test_http_url_source_reads_a_stream_from_a_real_server(video):
    handler = functools.partial(http.server.SimpleHTTPRequestHandler, directory=os.path.dirname(video))
    handler.log_message = lambda *args: None
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    try:
        url = f"http://127.0.0.1:{server.server_address[1]}/{os.path.basename(video)}"
        with VideoSource(url, LocalClock()) as source:
            assert source.kind == "url"
            frames = list(source)
    finally:
        server.shutdown()
        server.server_close()
    assert [f.index for f in frames] == list(range(10)) and frames[0].image.shape == (64, 96, 3)


@pytest.fixture
def long_video(tmp_path):
    """100 frames of 160×120; frame k is grey level 20 + 2k (so a reader can tell them apart)."""
    path = tmp_path / "long.avi"
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 25.0, (160, 120))
    for k in range(100):
        writer.write(np.full((120, 160, 3), 20 + 2 * k, np.uint8))
    writer.release()
    return str(path)


def grey_index(frame):
    """k of frame k, give or take the codec's constant shift of the grey level."""
    return int(round((float(frame.image.mean()) - 20) / 2))


class DroppingCamera(http.server.BaseHTTPRequestHandler):
    """Serves the clip; the first ``drops`` connections break off half-way (a camera that
    reboots, a network that drops), later ones deliver it whole."""

    data = b""
    drops = 1
    served: list[int] = []

    def log_message(self, *args):
        pass

    def do_GET(self):
        broken = len(self.served) < self.drops
        self.served.append(len(self.served))
        self.send_response(200)
        self.send_header("Content-Type", "video/x-msvideo")
        self.send_header("Content-Length", str(len(self.data)))
        self.end_headers()
        self.wfile.write(self.data[:len(self.data) // 2] if broken else self.data)
        if broken:
            self.close_connection = True


def dropping_camera(video, drops):
    handler = type("Handler", (DroppingCamera,), {"data": open(video, "rb").read(), "drops": drops, "served": []})
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    return server, handler, f"http://127.0.0.1:{server.server_address[1]}/camera.avi"


def test_a_stream_that_stops_is_reopened_and_the_frames_go_on(long_video, caplog):
    caplog.set_level("INFO")
    server, handler, url = dropping_camera(long_video, drops=1)
    waits = []
    try:
        with VideoSource(url, LocalClock(), reconnect_max_s=4.0, max_frames=120,
                         wait=lambda s: waits.append(s) or False) as source:
            frames = list(source)
    finally:
        server.shutdown()
        server.server_close()
    # About half the clip, then the stream breaks off; reopened after 1 s it delivers the clip.
    assert source.reconnects == 1 and waits == [1.0] and len(handler.served) == 2
    assert [f.index for f in frames] == list(range(120))
    seen = [grey_index(f) for f in frames]
    cut = next(k for k in range(1, 120) if seen[k] < seen[k - 1])  # the clip's first frame again
    assert 30 <= cut <= 70 and np.all(np.diff(seen[:cut]) == 1) and seen[cut:] == [seen[0] + i for i in range(120 - cut)]
    assert "stopped after frame" in caplog.text and "again after 1 s" in caplog.text


def test_an_unreachable_camera_is_retried_with_backoff_until_the_owner_stops(long_video, caplog):
    server, handler, url = dropping_camera(long_video, drops=1)
    waits = []
    source = VideoSource(url, LocalClock(), reconnect_max_s=4.0, wait=lambda s: waits.append(s) or len(waits) > 4)
    server.shutdown()
    server.server_close()  # the camera goes away: the rest of the first answer, then nothing
    frames = list(source)
    source.close()
    assert 0 < len(frames) < 100 and source.reconnects == 0
    assert waits == [1.0, 2.0, 4.0, 4.0, 4.0]  # doubling up to reconnect_max_s; the 5th wait stops it
    assert "cannot open stream" in caplog.text


def test_without_reconnect_a_stopped_stream_ends_the_frames(long_video):
    server, handler, url = dropping_camera(long_video, drops=1)
    try:
        with VideoSource(url, LocalClock()) as source:
            frames = list(source)
    finally:
        server.shutdown()
        server.server_close()
    assert 0 < len(frames) < 100 and len(handler.served) == 1
