"""``acn perceiver`` as a real process on a rendered clip, through a real Zenoh router on loopback."""

import json
import signal
import subprocess
import sys
import threading
import time
from collections import Counter
from pathlib import Path

import numpy as np
import pytest
import zenoh

from acn_mw.config.base import to_toml
from acn_mw.layer0_sensing.live import HostClock
from acn_mw.layer1_comm.wire import NO_CAMERA, TIM, seconds_from_timestamp
from acn_mw.layer1_comm.zenoh_io.session import free_tcp_port, wait_for_tcp, zenoh_config
from acn_mw.sim.people_video import crossing_scene, write_clip

FPS = 10.0
SECONDS = 6.0


def since(start_at: float) -> float:
    """Host-clock seconds since ``start_at`` (seconds since midnight), negative before it."""
    return (HostClock().now() - start_at + 43200) % 86400 - 43200


@pytest.fixture(scope="module")
def router():
    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    process = subprocess.Popen([sys.executable, "-m", "acn_mw", "router", "--listen", endpoint],
                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        assert wait_for_tcp(endpoint, 30.0)
        yield endpoint
    finally:
        process.terminate()
        process.wait(timeout=10)


@pytest.mark.multiprocess
def test_perceiver_publishes_tims_of_the_walkers(tmp_path, router):
    scene = crossing_scene()
    clip = write_clip(scene, tmp_path / "walkers.avi", FPS, SECONDS)
    endpoint = router
    config = tmp_path / "p7.toml"
    config.write_text(to_toml({
        "id": 7, "network": "tp", "f_p_hz": 2.0, "log_level": "INFO",
        "zenoh": {"connect": [endpoint]},
        "source": {"uri": str(clip), "fps": FPS, "as_live": True, "loop": True},
        "homography": {"matrix": scene.camera.homography.tolist()},
        "detector": {"min_height_px": 12.0},
    }))
    perceiver = None
    try:
        session = zenoh.open(zenoh_config("client", connect=[endpoint]))
        received, lock = [], threading.Lock()

        def on_sample(sample):
            with lock:
                received.append((str(sample.key_expr), bytes(sample.payload.to_bytes())))

        subscriber = session.declare_subscriber("acn/tp/tr/*", on_sample)
        stats = tmp_path / "stats.json"
        perceiver = subprocess.Popen([sys.executable, "-m", "acn_mw", "perceiver", "--id", "7", "--config",
                                      str(config), "--stats", str(stats)],
                                     stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        lines: list[str] = []
        reader = threading.Thread(target=lambda: lines.extend(perceiver.stdout), daemon=True)
        reader.start()
        deadline = time.monotonic() + 60.0  # a loaded machine takes its time to start a process
        start_at = None
        while time.monotonic() < deadline and (start_at is None or since(start_at) < SECONDS - 0.3):
            time.sleep(0.1)  # stop before the clip starts again
            assert perceiver.poll() is None, "".join(lines)
            found = [line for line in list(lines) if "frame 0 exposed at" in line]
            if found and start_at is None:
                start_at = float(found[0].split("exposed at ")[1].split()[0])
        assert start_at is not None, "".join(lines)
        perceiver.send_signal(signal.SIGTERM)
        perceiver.wait(timeout=30)
        reader.join(timeout=10)
        output = "".join(lines)
        assert perceiver.returncode == 0, output
        subscriber.undeclare()
        session.close()
    finally:
        if perceiver is not None and perceiver.poll() is None:
            perceiver.kill()

    assert received, output
    assert {key for key, _ in received} == {"acn/tp/tr/7"}
    tims = [TIM.decode(payload) for _, payload in received]  # all 30 bytes, all valid
    assert all(len(p) == 30 for _, p in received)
    assert all(t.camera_id == NO_CAMERA and t.observed == 0 and t.scheduled == 0 for t in tims)
    assert all(t.target_id >> 20 == 7 for t in tims)
    # each TIM against the walker nearest it at its exposure time (t_occ: frame i at start + i/fps)
    by_walker: dict[int, Counter] = {}
    errors = []
    for t in tims:
        index = round(((t.t_occ_ms / 1000 - start_at) % 86400) * FPS)
        assert 0 <= index < SECONDS * FPS
        truth = scene.truth(index / FPS)
        k, (x, y) = min(truth.items(), key=lambda kv: np.hypot(kv[1][0] - t.x_mm / 1000, kv[1][1] - t.y_mm / 1000))
        error = np.hypot(x - t.x_mm / 1000, y - t.y_mm / 1000)
        errors.append(error)
        if error < 0.5:
            by_walker.setdefault(k, Counter())[t.target_id] += 1
    assert np.median(errors) < 0.3, errors
    assert set(by_walker) == {0, 1, 2}, by_walker  # all three walkers were requested
    for k, ids in by_walker.items():  # mostly under one id each: ids are stable
        assert ids.most_common(1)[0][1] >= 0.7 * sum(ids.values()), (k, by_walker)
    assert len({ids.most_common(1)[0][0] for ids in by_walker.values()}) == 3
    counters = json.loads(stats.read_text())
    assert counters["published"] == len(tims) and counters["tracks_salient"] >= 3 and counters["frames"] > 40
    assert "stopped:" in output


@pytest.mark.multiprocess
def test_the_readmes_third_party_perceiver_is_heard(router):
    """The ten lines of the README's "Perceivers" section, run as they are."""
    session = zenoh.open(zenoh_config("client", connect=[router]))
    received, lock = [], threading.Lock()

    def on_sample(sample):
        with lock:
            received.append((str(sample.key_expr), bytes(sample.payload.to_bytes())))

    subscriber = session.declare_subscriber("acn/acn/tr/*", on_sample)
    try:
        script = Path(__file__).parents[2] / "deploy" / "perceiver" / "third_party.py"
        result = subprocess.run([sys.executable, str(script), router, "3"], capture_output=True, text=True,
                                timeout=60)
        assert result.returncode == 0, result.stderr
        time.sleep(0.5)
    finally:
        subscriber.undeclare()
        session.close()
    assert len(received) >= 2 and {key for key, _ in received} == {"acn/acn/tr/42"}
    tims = [TIM.decode(payload) for _, payload in received]
    assert all(t.target_id == (42 << 20) | 1 and t.camera_id == NO_CAMERA and t.y_mm == 20000 for t in tims)
    assert abs(seconds_from_timestamp(tims[-1].t_occ_ms, HostClock().now()) - HostClock().now()) < 10
