"""Frames through Zenoh shared memory: real sessions on loopback, a second real process, a real video file."""

import hashlib
import json
import subprocess
import sys
import textwrap
import time

import cv2
import numpy as np
import pytest
import zenoh

from acn_mw.cross_layer.frame_bus import FrameMeta, FramePublisher, FrameSubscriber
from acn_mw.layer0_sensing.clock import LocalClock
from acn_mw.layer0_sensing.frames import SyntheticSource, VideoSource
from acn_mw.layer1_comm.keys import frame_key
from acn_mw.layer1_comm.zenoh_io.session import free_tcp_port, zenoh_config
from acn_mw.layer1_comm.wire import DecodeError




def session(listen=(), connect=(), shared_memory=True) -> zenoh.Session:
    """A peer on loopback with explicit endpoints and multicast scouting off."""
    return zenoh.open(zenoh_config("peer", listen, connect, shared_memory=shared_memory))


@pytest.fixture
def peers():
    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    a = session(listen=[endpoint])
    b = session(connect=[endpoint])
    yield a, b, endpoint
    b.close()
    a.close()


def wait_until(predicate, seconds=5.0):
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(0.01)
    return False


def warm_up(publisher, subscriber, image):
    """Publish until the route exists (a Zenoh subscription takes a moment to propagate)."""
    assert wait_until(lambda: publisher.has_subscribers)
    assert wait_until(lambda: (publisher.publish(0, 0.0, image), subscriber.latest())[1] is not None)


def test_frame_meta_golden_bytes_both_ways():
    meta = FrameMeta(camera_id=3, index=7, capture_time_s=1.5, shape=(288, 352, 3), dtype="uint8")
    golden = bytes.fromhex(
        "86" "a17601" "a9" + b"camera_id".hex() + "03" "a5" + b"index".hex() + "07"
        "ae" + b"capture_time_s".hex() + "cb3ff8000000000000"
        "a5" + b"shape".hex() + "93cd0120cd016003" "a5" + b"dtype".hex() + "a5" + b"uint8".hex()
    )
    assert meta.encode() == golden and FrameMeta.decode(golden) == meta
    assert meta.nbytes == 288 * 352 * 3
    with pytest.raises(DecodeError, match="dtype"):
        FrameMeta.decode(golden.replace(b"uint8", b"uint9"))


def test_frames_arrive_as_numpy_arrays_through_shared_memory(peers):
    a, b, _ = peers
    source = SyntheticSource(LocalClock(), width=352, height=288, realtime=False, count=30)
    publisher = FramePublisher(a, "t", 5)
    received = []
    subscriber = FrameSubscriber(b, "t", 5, callback=received.append)
    warm_up(publisher, FrameSubscriber(b, "t", 5), source.render(0))
    for frame in source:
        publisher.publish(frame.index, frame.capture_time, frame.image)
        time.sleep(0.01)
    assert wait_until(lambda: received and received[-1].index == 29)
    subscriber.close()
    publisher.close()
    assert len(received) >= 20
    for frame in received:
        assert frame.camera_id == 5 and frame.image.shape == (288, 352, 3) and frame.image.dtype == np.uint8
        assert np.array_equal(frame.image, source.render(frame.index))
        assert frame.via_shm
    assert received[-1].capture_time > received[0].capture_time
    assert publisher.stats.shm == publisher.stats.published and publisher.stats.shm_fallbacks == 0


def test_plain_bytes_with_shared_memory_off_and_other_dtypes():
    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    a, b = session(listen=[endpoint], shared_memory=False), session(connect=[endpoint], shared_memory=False)
    try:
        publisher = FramePublisher(a, "t", 1, shm=False)
        subscriber = FrameSubscriber(b, "t", 1)
        depth = np.arange(480 * 640, dtype=np.uint16).reshape(480, 640)
        warm_up(publisher, subscriber, depth)
        publisher.publish(1, 2.0, depth)
        frame = subscriber.recv()
        while frame.index == 0:  # a warm-up frame still in the ring
            frame = subscriber.recv()
        subscriber.close()
    finally:
        b.close()
        a.close()
    assert frame.index == 1 and frame.capture_time == 2.0
    assert not frame.via_shm and frame.image.dtype == np.uint16 and np.array_equal(frame.image, depth)


def test_a_slow_subscriber_gets_the_newest_frame_and_does_not_hold_back_a_fast_one(peers):
    a, b, _ = peers
    publisher = FramePublisher(a, "t", 2)
    fast, slow = [], []

    def slow_callback(frame):
        slow.append(frame.index)
        time.sleep(0.15)

    slow_sub = FrameSubscriber(b, "t", 2, callback=slow_callback)
    fast_sub = FrameSubscriber(b, "t", 2, callback=lambda f: fast.append(f.index))
    image = np.zeros((64, 64, 3), np.uint8)
    warm_up(publisher, FrameSubscriber(b, "t", 2), image)
    for index in range(1, 41):
        publisher.publish(index, float(index), image)
        time.sleep(0.01)
    assert wait_until(lambda: slow and slow[-1] == 40 and fast and fast[-1] == 40)
    slow_sub.close()
    fast_sub.close()
    assert len(slow) < 15 and slow_sub.stats.skipped > 20  # it only ever saw the newest frame
    assert len([i for i in fast if i >= 1]) > len(slow)


def test_bad_samples_are_counted_and_dropped(peers):
    a, b, _ = peers
    subscriber = FrameSubscriber(b, "t", 9)
    publisher = FramePublisher(a, "t", 9)
    image = np.zeros((16, 16), np.uint8)
    warm_up(publisher, subscriber, image)
    key = frame_key("t", 9)
    bad_samples = [(b"no metadata", None), (b"short", FrameMeta(9, 1, 0.0, (16, 16), "uint8").encode()),
                   (b"x" * 256, b"\xc1")]
    for count, (payload, attachment) in enumerate(bad_samples, 1):
        a.put(key, payload, attachment=attachment)
        assert wait_until(lambda: subscriber.latest() is None and subscriber.stats.bad == count)
    publisher.publish(2, 0.0, image)
    got = []
    assert wait_until(lambda: got.append(subscriber.latest()) or (got[-1] is not None and got[-1].index == 2))
    assert subscriber.stats.bad == 3
    subscriber.close()


SUBSCRIBER_SCRIPT = textwrap.dedent("""
    import hashlib, json, sys, time
    import zenoh
    from acn_mw.cross_layer.frame_bus import FrameSubscriber

    endpoint, count = sys.argv[1], int(sys.argv[2])
    conf = zenoh.Config()
    conf.insert_json5("mode", '"peer"')
    conf.insert_json5("connect/endpoints", json.dumps([endpoint]))
    conf.insert_json5("scouting/multicast/enabled", "false")
    session = zenoh.open(conf)
    subscriber = FrameSubscriber(session, "video", 4)
    print("ready", flush=True)
    got = []
    deadline = time.monotonic() + 20
    while time.monotonic() < deadline:
        frame = subscriber.latest()
        if frame is None:
            time.sleep(0.001)
            continue
        got.append({"index": frame.index, "shape": list(frame.image.shape), "shm": frame.via_shm,
                    "md5": hashlib.md5(frame.image.tobytes()).hexdigest(), "t": frame.capture_time})
        if frame.index == count - 1:
            break
    subscriber.close()
    session.close()
    print(json.dumps(got), flush=True)
""")


def write_video(path, frames=25, size=(160, 120)):
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 25.0, size)
    assert writer.isOpened()
    for k in range(frames):
        image = np.full((size[1], size[0], 3), 30, np.uint8)
        cv2.circle(image, (10 + 5 * k, size[1] // 2), 12, (0, 255, 255), -1)
        cv2.putText(image, str(k), (5, 20), cv2.FONT_HERSHEY_SIMPLEX, 0.6, (255, 255, 255), 1)
        writer.write(image)
    writer.release()


@pytest.mark.multiprocess
def test_a_second_process_receives_the_frames_of_a_video_file_through_shared_memory(tmp_path):
    video = tmp_path / "clip.avi"
    write_video(video)
    with VideoSource(str(video), LocalClock()) as source:
        expected = {f.index: f.image for f in source}
    assert len(expected) == 25
    script = tmp_path / "subscriber.py"
    script.write_text(SUBSCRIBER_SCRIPT)
    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    publisher_session = session(listen=[endpoint])
    child = subprocess.Popen([sys.executable, str(script), endpoint, str(len(expected))],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert child.stdout.readline().strip() == "ready", child.stderr.read()
        publisher = FramePublisher(publisher_session, "video", 4)
        assert wait_until(lambda: publisher.has_subscribers, 10)
        with VideoSource(str(video), LocalClock(), realtime=True) as source:
            for frame in source:
                publisher.publish(frame.index, frame.capture_time, frame.image)
        out, err = child.communicate(timeout=30)
    finally:
        if child.poll() is None:
            child.kill()
        publisher_session.close()
    got = json.loads(out.strip().splitlines()[-1])
    assert len(got) >= 20, err
    for entry in got:
        assert entry["shape"] == [120, 160, 3] and entry["shm"]
        assert entry["md5"] == hashlib.md5(expected[entry["index"]].tobytes()).hexdigest()
    assert got[-1]["index"] == 24
