"""``acn up --scene vtest``: the whole loop on real footage as real processes — router, perceiver,
e-PTZ heads and their nodes over vtest.avi — in a short version; and its bad input."""

import json
import subprocess
import sys

import pytest

from acn_mw.capture_store import SIDECAR_KEYS, list_captures
from acn_mw.commands.scene import node_config, overview, perceiver_config
from acn_mw.config.node import ZenohSection
from acn_mw.layer2_positioning.homography import GroundHomography

ACN = [sys.executable, "-m", "acn_mw"]


@pytest.mark.multiprocess
def test_a_short_vtest_scene_tracks_people_and_delivers_close_ups(vtest, tmp_path):
    store, report_path = tmp_path / "store", tmp_path / "report.json"
    result = subprocess.run([*ACN, "up", "--scene", "vtest", "--duration", "30", "--captures", str(store),
                             "--report", str(report_path), "--workdir", str(tmp_path / "work"), "--quiet"],
                            capture_output=True, text=True, timeout=170)
    assert result.returncode == 0, result.stderr[-3000:]
    report = json.loads(report_path.read_text())
    for key in ("people_tracked", "captures_confirmed", "duplicate_captures", "detection_time_mean_s",
                "capture_store", "suppressed_seen_before"):
        assert key in report
    assert report["capture_store"] == str(store)
    assert report["people_tracked"] >= 3 and report["captures_attempted"] >= 1, report
    stored = list_captures(store)
    assert len(stored) == report["close_ups_stored"] == report["observation"].get("stored", 0)
    assert report["captures_confirmed"] >= len(stored)
    for capture in stored:
        assert capture.problem is None and all(k in capture.sidecar for k in SIDECAR_KEYS)
        assert capture.image.name == f"{capture.target_id}-{capture.time_ms}.jpg"
    assert "people tracked" in result.stdout and "close-ups in" in result.stdout


@pytest.mark.parametrize("args, says", [
    (["--scene", "mars"], "--scene 'mars': the scenes are vtest"),
    (["--scene", "vtest", "--duration", "300"], "--duration 300"),
    (["--scene", "vtest", "--network", "a/b"], "--network 'a/b'"),
    (["--scene", "vtest", "--scene-observation", "0.1"], "--scene-observation 0.1"),
])
def test_bad_scene_arguments_are_one_line_and_exit_2(args, says):
    result = subprocess.run([*ACN, "up", *args], capture_output=True, text=True, timeout=60)
    assert result.returncode == 2 and says in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1


def test_the_scenes_perceiver_and_cameras_share_one_ground():
    """The perceiver's homography is the overview model's: a ground point the model projects into
    the image maps back onto itself."""
    cfg = perceiver_config("vtest.avi", ZenohSection(), "acn", 0.0)
    h = GroundHomography(cfg.homography.matrix)
    o = overview()
    for x, y in [(-6.0, 10.0), (0.0, 18.0), (8.0, 28.0)]:
        pixel = o.project([[x, y, 0.0]])
        assert h.to_ground(pixel)[0] == pytest.approx((x, y), abs=1e-6)


def test_the_scene_s_heads_plan_with_their_zoom_or_the_fitted_quality():
    """--scene-quality zoom: Eq. 4.1 at the e-PTZ's wide view (768 px over its hfov, 1 cm per px:
    8.0 m) and its 8× range — the planned zoom holds a target at 4.0 m, Q = q_min at 64 m."""
    from acn_mw.layer2_positioning.quality import quality_of_view

    zoomed = node_config(0, ZenohSection(), "acn", "/tmp/eptz.sock", None, "zoom").quality
    hold, zoom_max = zoomed.zoom()
    assert hold == pytest.approx(4.0, abs=0.05) and zoom_max == 8.0
    assert quality_of_view(0, 0, 8 * 2 * hold, 0, -1, 0, zoomed.c1, zoomed.c2, zoomed.zoom()) == pytest.approx(0.75)
    fitted = node_config(0, ZenohSection(), "acn", "/tmp/eptz.sock", None, "scene").quality
    assert fitted.zoom() is None and quality_of_view(0, 0, 45.0, 0, -1, 0, fitted.c1, fitted.c2) == pytest.approx(0.75)
    # --scene-zoom planned: the node's vision zooms to that plan on arrival instead of aim_fill
    assert node_config(0, ZenohSection(), "acn", "/tmp/eptz.sock", None, "zoom", "planned").vision.aim_zoom == "planned"
    assert node_config(0, ZenohSection(), "acn", "/tmp/eptz.sock", None, "zoom").vision.aim_zoom == "fill"


def test_the_scene_s_observation_leaves_a_loaded_vision_time_to_judge():
    """At 1.5 s a fifth of the live verdicts came after the observation had ended (0.9-2.4 s
    after the image): the scene's cameras observe 3 s, or what --scene-observation says."""
    assert node_config(0, ZenohSection(), "acn", "/tmp/eptz.sock", None).timers.observation_s == 3.0
    assert node_config(0, ZenohSection(), "acn", "/tmp/eptz.sock", None).timers.observation_ends_at_verdict
    assert node_config(0, ZenohSection(), "acn", "/tmp/eptz.sock", None,
                       observation_s=2.0).timers.observation_s == 2.0
    assert node_config(0, ZenohSection(), "acn", "/tmp/eptz.sock", None).seen_before.enabled
    assert not node_config(0, ZenohSection(), "acn", "/tmp/eptz.sock", None, seen_before=False).seen_before.enabled
