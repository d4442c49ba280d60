"""A video file played as live (real OpenCV on a written file; a hand-advanced host clock)."""

import cv2
import numpy as np
import pytest

from acn_mw.layer0_sensing.clock import LocalClock
from acn_mw.layer0_sensing.video import VideoError
from acn_mw.layer0_sensing.live import HostClock, LivePlayback, start_instant

FPS = 25.0


@pytest.fixture
def video(tmp_path):
    """Ten frames; frame k has a bright stripe at column block k (lossless FFV1)."""
    path = tmp_path / "clip.mkv"
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"FFV1"), FPS, (96, 64))
    for k in range(10):
        image = np.zeros((64, 96, 3), np.uint8)
        image[:, k * 8:(k + 1) * 8] = 255
        writer.write(image)
    writer.release()
    return str(path)


class FakeTime:
    """A monotonic clock that only moves when the playback waits (or the test says so)."""

    def __init__(self, t=1000.0):
        self.t = t

    def __call__(self):
        return self.t

    def wait(self, seconds):
        self.t += seconds
        return False


def stripe(frame):
    return int(np.argmax(frame.image[32, :, 0])) // 8


def make(video, t, start_offset_s, clock_offset_s=0.0, **kw):
    host = HostClock(monotonic=t, wall=lambda: 36_000.0)  # host clock reads 10:00:00 now
    local = LocalClock(clock_offset_s, monotonic=t, wall=lambda: 36_000.0)
    return LivePlayback(video, local, host.now() + start_offset_s, FPS, host, wait=t.wait, **kw), host


def test_frame_i_is_exposed_at_start_plus_i_over_fps_and_stamped_by_the_local_clock(video):
    t = FakeTime()
    playback, host = make(video, t, 2.0, clock_offset_s=0.28)
    frames = list(playback)
    assert [f.index for f in frames] == list(range(10)) and [stripe(f) for f in frames] == list(range(10))
    # Waited for each exposure; stamped with the local clock (host + 0.28 s) at that instant.
    assert [f.capture_time for f in frames] == pytest.approx([36_000.0 + 2.0 + k / FPS + 0.28 for k in range(10)])
    assert playback.skipped == 0


def test_a_late_reader_keeps_the_exposure_time_and_a_late_joiner_skips(video):
    t = FakeTime()
    playback, host = make(video, t, 0.0, loop=True)
    assert playback.read().index == 0
    t.t += 0.5  # the host was busy: frame 1 is read 0.46 s after its exposure
    second = playback.read()
    assert (second.index, stripe(second)) == (1, 1)
    assert second.capture_time == pytest.approx(36_000.0 + 1 / FPS)
    t.t += 2.0  # frame 2 is 2.42 s late, beyond the late limit (1 s): go to the one under way
    third = playback.read()
    assert (third.index, stripe(third), playback.skipped) == (62, 2, 60)
    assert third.capture_time == pytest.approx(36_000.0 + 62 / FPS)


def test_loop_goes_on_with_the_timeline(video):
    t = FakeTime()
    playback, _ = make(video, t, 0.0, loop=True)
    frames = [playback.read() for _ in range(23)]
    assert [f.index for f in frames] == list(range(23))
    assert [stripe(f) for f in frames] == [k % 10 for k in range(23)]


def test_without_loop_the_file_ends(video):
    t = FakeTime()
    playback, _ = make(video, t, 0.0, late_limit_s=0.1)
    t.t += 9 / FPS + 0.01  # joined when the last frame is being exposed
    assert playback.read().index == 9
    assert playback.read() is None


def test_stop_while_waiting(video):
    host = HostClock()
    playback = LivePlayback(video, host, host.now() + 60.0, FPS, host, wait=lambda s: True)
    assert playback.read() is None  # the node stopped while frame 0 was not yet due


def test_missing_file_is_named(tmp_path):
    with pytest.raises(VideoError, match="nope.mkv"):
        LivePlayback(str(tmp_path / "nope.mkv"), HostClock(), 0.0, FPS)


def test_start_instant():
    assert start_instant(100.0, 160.0, 0.0) == 160.0
    assert start_instant(86_390.0, 5.0, 0.0) == 86_405.0  # just after midnight: 15 s from now
    assert start_instant(5.0, 86_390.0, 0.0) == -10.0  # 15 s ago, before midnight
    assert start_instant(101.0, None, 10.0) == 110.0
    assert start_instant(110.0, None, 10.0) == 110.0
    assert start_instant(101.5, None, 0.0) == 101.5
