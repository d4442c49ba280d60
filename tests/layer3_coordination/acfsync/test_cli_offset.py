"""``acn sync offset A B`` as a user runs it: real video files; the bad-input and ``--help`` tests
start the real process, the measuring ones run the same command in process (``acn_in_process``)."""

import json
import subprocess
import sys

import numpy as np
import pytest

from acn_mw.sim.sample_video import SampleUnavailable, lagged_pair, make_pair, write_video
from acn_mw.sim.scenes import CameraMotion, View, circle_camera, watch_scene
from tests.in_process import acn_in_process


def acn(*args):
    return subprocess.run([sys.executable, "-m", "acn_mw", *args], capture_output=True, text=True, timeout=300)


def test_missing_file_is_named(tmp_path):
    present = tmp_path / "a.mp4"
    present.write_bytes(b"not a video")
    result = acn("sync", "offset", str(tmp_path / "nope.mp4"), str(present))
    assert result.returncode == 2
    assert "nope.mp4' does not exist" in result.stderr and "Traceback" not in result.stderr
    result = acn("sync", "offset", str(present), str(present))
    assert result.returncode == 2 and "cannot open video file" in result.stderr


def test_bad_options_are_named(tmp_path):
    result = acn("sync", "offset", "a.mp4", "b.mp4", "--threshold", "high")
    assert result.returncode == 2 and "--threshold 'high'" in result.stderr
    result = acn("sync", "offset", "a.mp4", "b.mp4", "--horizon", "2")
    assert result.returncode == 2 and "--horizon 2" in result.stderr


def test_help():
    result = acn("sync", "offset", "--help")
    assert result.returncode == 0 and "--json" in result.stdout and "B lags" in result.stdout


def test_two_rendered_views_b_leading(tmp_path):
    """Cameras 0° and 20° of the synthetic scene; B's video runs 5 frames ahead (offset −5)."""
    scene = watch_scene(1)
    a = write_video(tmp_path / "a.mp4", list(View(scene, circle_camera(0.0), noise_sigma=2, seed=1).frames(150)), 25)
    b = write_video(tmp_path / "b.mp4",
                    list(View(scene, circle_camera(20.0), lag_frames=-5, noise_sigma=2, seed=2).frames(150)), 25)
    result = acn_in_process("sync", "offset", str(a), str(b))
    assert result.returncode == 0, result.stderr
    assert "offset: -5 frames (B leads A" in result.stdout
    assert "A: 100%" in result.stderr  # progress on stderr


@pytest.fixture(scope="module")
def vtest_pair(tmp_path_factory):
    try:
        return make_pair(tmp_path_factory.mktemp("vtest"), 7, seed=3, limit=200, scale=0.5)
    except SampleUnavailable as exc:
        pytest.skip(f"vtest.avi cannot be had here: {exc}")


def test_real_video_with_a_known_offset(vtest_pair):
    a, b = vtest_pair
    result = acn_in_process("sync", "offset", str(a), str(b), "--json")
    assert result.returncode == 0, result.stderr
    out = json.loads(result.stdout)
    assert set(out) >= {"offset_frames", "offset_subframe", "certainty", "events"}
    assert out["offset_frames"] == 7
    assert out["offset_subframe"] == pytest.approx(7, abs=0.5)
    assert out["certainty"] is None or out["certainty"] > 0.5
    offsets = np.array([e["offset_frames"] for e in out["events"]])
    assert len(offsets) >= 3
    assert np.mean(np.abs(offsets - 7) <= 1) >= 0.9


@pytest.fixture(scope="module")
def moving_qcif(tmp_path_factory):
    """A 4 s QCIF clip (100 frames) of a small walker who stops and walks on, filmed by a
    swaying, shaking camera (up to ~9 px per frame at 352 px wide), and two second views made
    from it (crop, warp, noise, MPEG-4) lagging 7 and 12 frames (issue 16)."""
    out = tmp_path_factory.mktemp("qcif")
    scene = watch_scene(1, stop_at_s=1.2, start_x=-1.8)
    camera = circle_camera(0.0, width=176, height=144)
    motion = CameraMotion(sway_px=(35.0, 10.0), period_frames=25.0, shake_px=0.75, seed=2)
    frames = list(View(scene, camera, noise_sigma=2, seed=2, motion=motion).frames(112))
    pairs = {}
    for lag in (7, 12):
        a, b = lagged_pair(frames, lag, np.random.default_rng(lag))
        pairs[lag] = (write_video(out / f"a{lag}.mp4", a[:100], 25), write_video(out / f"b{lag}.mp4", b[:100], 25))
    return pairs


@pytest.mark.parametrize("lag", [7, pytest.param(12, marks=pytest.mark.slow)])
def test_short_clip_from_a_moving_camera(moving_qcif, lag):
    a, b = moving_qcif[lag]
    result = acn_in_process("sync", "offset", str(a), str(b), "--json", "--quiet")
    assert result.returncode == 0, result.stderr
    out = json.loads(result.stdout)
    assert out["offset_frames"] == lag and len(out["events"]) >= 1
    assert out["offset_subframe"] == pytest.approx(lag, abs=0.5)


def test_no_offset_says_why_in_one_line(moving_qcif, tmp_path):
    a, b = moving_qcif[7]
    slewing = acn_in_process("sync", "offset", str(a), str(b), "--slew-px", "0.5", "--quiet")
    assert slewing.returncode == 1 and slewing.stdout == ""
    assert slewing.stderr.count("\n") == 1 and "camera A was moving throughout" in slewing.stderr
    short = acn_in_process("sync", "offset", str(a), str(b), "--horizon", "200", "--quiet", "--json")
    assert short.returncode == 1 and "fewer than the horizon d = 200" in json.loads(short.stdout)["reason"]
    still = np.full((144, 176, 3), 128, np.uint8)
    rng = np.random.default_rng(0)
    blank = write_video(tmp_path / "still.mp4",
                        [np.clip(still + rng.normal(0, 2, still.shape), 0, 255).astype(np.uint8) for _ in range(40)], 25)
    flat = acn_in_process("sync", "offset", str(blank), str(blank), "--quiet")
    assert flat.returncode == 1 and flat.stderr.startswith("acn sync offset: no offset: ")
    assert "Traceback" not in flat.stderr and flat.stderr.count("\n") == 1


@pytest.fixture(scope="module")
def megamind(tmp_path_factory):
    """The pair lagging ``lag`` frames, made on first use (the slow-marked lag is not made in CI)."""
    pairs = {}

    def pair(lag):
        if lag not in pairs:
            try:
                pairs[lag] = make_pair(tmp_path_factory.mktemp(f"megamind{lag}"), lag, seed=lag, scale=0.5,
                                       source="Megamind.avi", trim=True)
            except SampleUnavailable as exc:
                pytest.skip(f"Megamind.avi cannot be had here: {exc}")
        return pairs[lag]
    return pair


@pytest.mark.parametrize("lag", [pytest.param(7, marks=pytest.mark.slow), 12])
def test_real_footage_from_a_moving_camera(megamind, lag):
    """OpenCV's Megamind.avi: a film scene whose camera moves and cuts (24 fps, 11 s). The raw
    flow finds 37 and 42 here; the flow less the camera's motion the right offsets."""
    a, b = megamind(lag)
    result = acn_in_process("sync", "offset", str(a), str(b), "--json", "--quiet")
    assert result.returncode == 0, result.stderr
    assert json.loads(result.stdout)["offset_frames"] == lag
