"""The saliency core (Eqs. 5.7–5.8, Alg. 10) on rendered frames."""

import math

import numpy as np
import pytest

from acn_mw.config.acfsync import SyncSection
from acn_mw.layer3_coordination.acfsync.cooperative.saliency import MotionState, SaliencyMeter, flow_histogram, kl_divergence
from acn_mw.sim.scenes import CAMERA_HEIGHT_M, CameraMotion, View, circle_camera, look_at, render_frame, watch_scene


def test_kl_of_equal_histograms_is_zero_and_empty_bins_are_finite():
    h = np.array([10.0, 5.0, 0.0, 1.0])
    assert kl_divergence(h, h, 0.5) == pytest.approx(0.0)
    # Mass in a bin that was empty before: large but finite, thanks to the pseudo-count.
    value = kl_divergence(np.array([0.0, 0.0, 16.0, 0.0]), h, 0.5)
    assert math.isfinite(value) and value > 1.0
    # By hand: p = (0.5, 0.5, 16.5, 0.5)/18, q = (10.5, 5.5, 0.5, 1.5)/18.
    p = np.array([0.5, 0.5, 16.5, 0.5]) / 18
    q = np.array([10.5, 5.5, 0.5, 1.5]) / 18
    assert value == pytest.approx(float(np.sum(p * np.log(p / q))))


def test_histogram_last_bin_is_open():
    assert list(flow_histogram(np.array([0.0, 0.2, 0.3, 9.0, 100.0]), 4, 0.25)) == [2, 1, 0, 2]


def test_walking_is_salient_standing_still_is_not():
    scene = watch_scene(1)
    camera = circle_camera(0.0)
    meter = SaliencyMeter(SyncSection(), 0.0, listening=True)
    rng = np.random.default_rng(1)
    values = [meter.feed(render_frame(scene, camera, k / 25, 2.0, rng), k / 25).value for k in range(110)]
    walking, standing = np.mean(values[10:45]), np.mean(values[65:95])  # stopped from 2.35 s to 3.85 s
    assert walking > 5 * max(standing, 1e-6)
    assert len(meter.curve) == 110


def test_duplicate_frames_are_skipped():
    frame = render_frame(watch_scene(1), circle_camera(0.0), 0.0)
    meter = SaliencyMeter(SyncSection(), 0.0)
    meter.feed(frame, 0.0)
    assert meter.feed(frame.copy(), 0.04).duplicate
    assert len(meter.curve) == 1 and meter.duplicates == 1


def test_panning_camera_is_moving_then_listens_after_two_seconds():
    scene = watch_scene(1)
    meter = SaliencyMeter(SyncSection(), 0.0, listening=True)
    rng = np.random.default_rng(2)
    states = []
    for k in range(150):
        t = k / 25
        yaw = math.radians(4.0 * min(t, 1.5))  # pans 4°/s for 1.5 s, then stands still
        target = (22.4 * math.sin(yaw), -22.4 + 22.4 * math.cos(yaw), 0.0)
        camera = look_at((0.0, -22.4, CAMERA_HEIGHT_M), target)
        states.append(meter.feed(render_frame(scene, camera, t, 2.0, rng), t).state)
    assert states[5] is MotionState.MOVING
    stop = int(1.5 * 25)
    assert all(s is MotionState.MOVING for s in states[5:stop])
    # Listening again 2 s (50 frames) after the pan ended, not before.
    first_listening = next(k for k in range(stop, 150) if states[k] is MotionState.LISTENING)
    assert stop + 48 <= first_listening <= stop + 53


def test_clock_step_shifts_the_curve():
    meter = SaliencyMeter(SyncSection(), 10.0)
    meter.curve.append(10.0, 0.1)
    meter.on_clock_step(-0.5)
    assert meter.curve.last()[0][0] == pytest.approx(9.5)


def test_a_swaying_camera_still_sees_the_scene_s_motion():
    """Issue 16: the camera sways up to ~9 px per frame and shakes. With its motion fitted and
    subtracted, the saliency curve follows the one a still camera gives of the same scene;
    the raw flow's does not. The fitted motion is reported per frame."""
    scene = watch_scene(1, stop_at_s=2.0)
    still = list(View(scene, circle_camera(0.0), noise_sigma=2, seed=1).frames(120))
    moving = list(View(scene, circle_camera(0.0), noise_sigma=2, seed=1, motion=CameraMotion(seed=1)).frames(120))

    def curve(frames, motion):
        meter = SaliencyMeter(SyncSection(motion_compensation=motion), 0.0, listening=True)
        return [meter.feed(frame, k / 25) for k, frame in enumerate(frames)]

    reference = np.array([s.value for s in curve(still, "none")])
    compensated = curve(moving, "similarity")
    raw = np.array([s.value for s in curve(moving, "none")])
    values = np.array([s.value for s in compensated])
    assert np.corrcoef(reference[3:], values[3:])[0, 1] > 0.7
    assert np.corrcoef(reference[3:], raw[3:])[0, 1] < 0.5
    fitted = np.array([s.camera_motion_px for s in compensated[1:]])
    true = np.hypot(*np.diff(CameraMotion(seed=1).offsets(120), axis=0).T)  # px per frame at 352 px wide
    assert np.median(np.abs(fitted - true)) < 0.3 and true.max() > 9.0
    assert min(s.inliers for s in compensated[2:]) > 0.8 * min(s.tracked for s in compensated[2:])
