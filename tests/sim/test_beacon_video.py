"""The synthetic beacon camera: exposure integral (Eq. 5.6), LED area, saturation, video files."""

import cv2
import numpy as np
import pytest

from acn_mw.layer3_coordination.acfsync.beacon.code import channel_bits, nrzi
from acn_mw.sim.beacon_video import BeaconRenderer, BeaconScene, VideoError, transmitted_frames, write_video


def test_lit_fraction_is_the_exposure_integral():
    renderer = BeaconRenderer(BeaconScene(), 43_200, 100, np.random.default_rng(0))
    levels = nrzi(channel_bits(21_600) + channel_bits(21_601))
    assert [renderer.lit_fraction(j) for j in range(100)] == pytest.approx(levels[:100], abs=1e-9)
    half = BeaconRenderer(BeaconScene(phase_s=0.02), 43_200, 10, np.random.default_rng(0))
    assert [half.lit_fraction(j) for j in range(9)] == pytest.approx(
        [(a + b) / 2 for a, b in zip(levels[:9], levels[1:10])], abs=1e-9)
    short = BeaconRenderer(BeaconScene(phase_s=0.01, exposure_s=0.01), 43_200, 10, np.random.default_rng(0))
    assert [short.lit_fraction(j) for j in range(9)] == pytest.approx(levels[:9], abs=1e-9)


def test_led_area_and_brightness():
    scene = BeaconScene(area_px=150, noise=0.0, shot_noise=0.0, clutter=0.0)
    renderer = BeaconRenderer(scene, 43_200, 30, np.random.default_rng(0))
    assert abs(renderer.led_mask.sum() - 150) <= 15
    lit = [renderer.frame(j)[renderer.led_mask].mean() for j in range(12)]
    levels = nrzi(channel_bits(21_600))[:12]
    on = [v for v, lv in zip(lit, levels) if lv]
    off = [v for v, lv in zip(lit, levels) if not lv]
    assert min(on) - max(off) > 150  # 0.85 of full scale between dark and lit LED


def test_gain_saturates():
    scene = BeaconScene(gain=4.0, noise=0.0, shot_noise=0.0)
    frame = BeaconRenderer(scene, 43_200, 5, np.random.default_rng(0)).frame(3)
    assert frame.max() == 255 and (frame == 255).mean() > 0.5


def test_noise_and_jpeg_are_seeded():
    scene = BeaconScene(noise=5.0, jpeg_quality=50, clutter=1.0)
    a = BeaconRenderer(scene, 100, 5, np.random.default_rng(9)).frame(4)
    b = BeaconRenderer(scene, 100, 5, np.random.default_rng(9)).frame(4)
    c = BeaconRenderer(scene, 100, 5, np.random.default_rng(10)).frame(4)
    assert np.array_equal(a, b) and not np.array_equal(a, c)


def test_transmitted_frames():
    renderer = BeaconRenderer(BeaconScene(), 43_200, 500, np.random.default_rng(0))
    assert transmitted_frames(renderer) == [43_200.0 + 2 * k for k in range(10)]
    late = BeaconRenderer(BeaconScene(phase_s=0.05), 43_200, 500, np.random.default_rng(0))
    assert transmitted_frames(late)[0] == 43_202.0


@pytest.mark.parametrize("codec,suffix", [("mp4v", ".mp4"), ("MJPG", ".avi"), ("FFV1", ".mkv")])
def test_video_round_trip(tmp_path, codec, suffix):
    renderer = BeaconRenderer(BeaconScene(width=160, height=120, fps=25 * 1.0377), 43_200, 30,
                              np.random.default_rng(0))
    path = tmp_path / f"b{suffix}"
    assert write_video(path, renderer, renderer.scene.fps, codec) == 30
    capture = cv2.VideoCapture(str(path))
    assert capture.get(cv2.CAP_PROP_FPS) == pytest.approx(25 * 1.0377, abs=1e-3)
    frames = []
    while True:
        ok, frame = capture.read()
        if not ok:
            break
        frames.append(frame)
    assert len(frames) == 30 and frames[0].shape == (120, 160, 3)
    original = renderer.frame(7).astype(float)
    assert np.abs(cv2.cvtColor(frames[7], cv2.COLOR_BGR2GRAY) - original).mean() < 6


def test_video_errors(tmp_path):
    renderer = BeaconRenderer(BeaconScene(width=64, height=48), 0, 3, np.random.default_rng(0))
    with pytest.raises(VideoError, match="cannot be written to a .mp4"):
        write_video(tmp_path / "b.mp4", renderer, 25.0, "MJPG")
    with pytest.raises(VideoError, match="codec"):
        write_video(tmp_path / "b.mp4", renderer, 25.0, "H264")
    with pytest.raises(ValueError, match="outside"):
        BeaconRenderer(BeaconScene(led_x=-100, led_y=10), 0, 3, np.random.default_rng(0))
