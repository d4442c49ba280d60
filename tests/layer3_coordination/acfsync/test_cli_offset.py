"""``acn sync offset A B`` as a user runs it: real processes, real video files."""

import json
import subprocess
import sys

import numpy as np
import pytest

from acn_mw.sim.sample_video import SampleUnavailable, make_pair, write_video
from acn_mw.sim.scenes import View, circle_camera, watch_scene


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
    result = acn("sync", "offset", str(a), str(b))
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
    result = acn("sync", "offset", str(a), str(b), "--json")
    assert result.returncode == 0, result.stderr
    out = json.loads(result.stdout)
    assert set(out) >= {"offset_frames", "offset_subframe", "certainty", "events"}
    assert out["offset_frames"] == 7
    assert out["offset_subframe"] == pytest.approx(7, abs=0.5)
    assert out["certainty"] is None or out["certainty"] > 0.5
    offsets = np.array([e["offset_frames"] for e in out["events"]])
    assert len(offsets) >= 3
    assert np.mean(np.abs(offsets - 7) <= 1) >= 0.9
