"""The synthetic multi-view scenes of §6.4.1: cameras, walkers, frames."""


import numpy as np
import pytest

from acn_mw.sim.scenes import (
    CAMERA_HEIGHT_M, CIF, View, arc_angles, arc_camera, circle_angles, circle_camera, render_frame, watch_scene)


def test_circle_cameras_are_6_m_up_every_10_degrees_looking_at_the_centre():
    angles = circle_angles(10.0)
    assert len(angles) == 36
    for a in angles:
        cam = circle_camera(a)
        assert cam.position[2] == pytest.approx(CAMERA_HEIGHT_M)
        uv, depth = cam.project(np.array([[0.0, 0.0, 0.0]]))
        assert uv[0] == pytest.approx([CIF[0] / 2, CIF[1] / 2], abs=1e-6) and depth[0] > 0
    # 0° stands at −y, 90° at +x, 180° at +y (the walker walks along +x).
    assert circle_camera(0.0).position[1] < 0 and abs(circle_camera(0.0).position[0]) < 1e-9
    assert circle_camera(90.0).position[0] > 0
    assert circle_camera(180.0).position[1] > 0


def test_arcs_start_at_the_circle_cameras():
    assert arc_angles() == pytest.approx(list(np.linspace(15, 175, 15)))
    assert arc_camera(15.0, "vertical").position == pytest.approx(circle_camera(0.0).position)
    assert arc_camera(15.0, "horizontal").position == pytest.approx(circle_camera(90.0).position)
    top = arc_camera(90.0, "vertical")
    assert top.position[:2] == pytest.approx((0.0, 0.0), abs=1e-9)  # straight above the scene
    with pytest.raises(ValueError, match="plane"):
        arc_camera(30.0, "diagonal")


def test_the_walker_walks_at_1_5_m_s_and_stops_to_look_at_his_watch():
    walker = watch_scene(1).walkers[0]
    assert walker.distance(1.0) == pytest.approx(1.5, abs=1e-3)
    stopped = [walker.joints(t)["pelvis"][0] for t in (2.6, 3.0, 3.4)]
    assert np.ptp(stopped) < 1e-3
    # The left wrist is raised to chest height while he looks at the watch, at hip height walking.
    assert walker.joints(3.0)["wrist_l"][2] > 1.2 > walker.joints(1.0)["wrist_l"][2]


def test_frames_and_lag():
    scene = watch_scene(2, seed=3)
    frame = render_frame(scene, circle_camera(0.0), 1.0)
    assert frame.shape == (CIF[1], CIF[0], 3) and frame.dtype == np.uint8
    with pytest.raises(ValueError, match="Generator"):
        render_frame(scene, circle_camera(0.0), 1.0, noise_sigma=5.0)
    view = View(scene, circle_camera(0.0), lag_frames=7)
    # Frame 7 of a view lagging by 7 shows what frame 0 of an unlagged view shows.
    assert np.array_equal(next(view.frames(1, start=7)), render_frame(scene, circle_camera(0.0), 0.0))
    noisy = list(View(scene, circle_camera(0.0), noise_sigma=20, seed=1).frames(1))[0]
    assert 15 < float(np.std(noisy.astype(float) - frame_at(scene, 0.0))) < 25


def frame_at(scene, t):
    return render_frame(scene, circle_camera(0.0), t).astype(float)
