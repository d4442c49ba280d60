"""The observation step's decision: the predicted person projected into the camera's image, and
detections matched with it on the ground — on hand-made detections, and on a real e-PTZ close-up
of vtest.avi searched by the real HOG detector."""

import asyncio
import math

import cv2
import pytest

from acn_mw.config.vision import VisionSection
from acn_mw.layer0_sensing.eptz import EptzDrive
from acn_mw.layer0_sensing.people import Detection, HogDetector
from acn_mw.layer0_sensing.pinhole import PinholeCamera
from acn_mw.layer2_positioning.confirmation import (
    Prediction,
    expect_person,
    framing,
    judge,
    view_camera,
)
from acn_mw.layer2_positioning.quality import magnification, zoom_steps

CFG = VisionSection()
CAMERA = PinholeCamera.from_fov(768, 576, 20.0, (0.0, 0.0, 5.0), 90.0, -15.0)
OVERVIEW = PinholeCamera(768, 576, 800.0, (0.0, 0.0, 6.75), 90.0, 0.0, cx=383.5, cy=-39.4)


def person_at(camera, x, y, height=1.7, score=1.5):
    foot, head = camera.project([[x, y, 0.0], [x, y, height]])
    h = foot[1] - head[1]
    return Detection(foot[0] - 0.2 * h, head[1], 0.4 * h, h, score)


def ground_ahead(camera, distance):
    return 0.0, distance


def test_the_expected_box_stands_on_the_predicted_spot():
    x, y = 0.5, 18.0
    e = expect_person(CAMERA, x, y, CFG)
    assert e.visible
    bx, by, bw, bh = e.box
    assert CAMERA.to_ground([e.foot])[0] == pytest.approx((x, y), abs=1e-6)
    assert bh == pytest.approx(person_at(CAMERA, x, y).h) and bw == pytest.approx(bh * 0.5 / 1.7)
    x0, y0, x1, y1 = e.region  # the box, widened by the tolerance on the ground
    assert x0 < bx and x1 > bx + bw and y0 < by and y1 > by + bh
    assert 0 <= x0 and x1 <= 768 and 0 <= y0 and y1 <= 576


def test_a_target_behind_the_camera_or_beside_its_view_is_not_in_view():
    assert not expect_person(CAMERA, 0.0, -10.0, CFG).visible
    assert not expect_person(CAMERA, 40.0, 10.0, CFG).visible
    assert judge(CAMERA, expect_person(CAMERA, 40.0, 10.0, CFG), [], CFG).reason == "not_in_view"


@pytest.mark.parametrize("detection, reason", [
    (lambda: person_at(CAMERA, 0.3, 18.2), "confirmed"),
    (lambda: person_at(CAMERA, 2.5, 18.0), "too_far"),          # 2.5 m from the prediction
    (lambda: person_at(CAMERA, 0.3, 18.2, height=0.8), "wrong_size"),  # a child, a suitcase
    (lambda: person_at(CAMERA, 0.3, 18.2, height=3.5), "wrong_size"),  # two people in one box
])
def test_a_detection_confirms_the_target_only_near_it_and_person_sized(detection, reason):
    e = expect_person(CAMERA, 0.0, 18.0, CFG)
    verdict = judge(CAMERA, e, [detection()], CFG)
    assert verdict.reason == reason and verdict.success == (reason == "confirmed")
    if verdict.success:
        assert verdict.distance_m == pytest.approx(math.hypot(0.3, 0.2), abs=1e-6)


def test_too_small_in_the_image_is_not_a_close_up():
    far = PinholeCamera.from_fov(768, 576, 60.0, (0.0, 0.0, 5.0), 90.0, -5.0)
    e = expect_person(far, 0.0, 40.0, CFG)
    d = person_at(far, 0.1, 40.0)
    assert d.h < CFG.min_height_px
    assert judge(far, e, [d], CFG).reason == "too_small"


def test_of_several_the_nearest_to_the_prediction_wins_and_no_detection_is_said():
    e = expect_person(CAMERA, 0.0, 18.0, CFG)
    near, farther = person_at(CAMERA, 0.2, 18.0, score=0.5), person_at(CAMERA, -1.0, 18.4, score=3.0)
    verdict = judge(CAMERA, e, [farther, near], CFG)
    assert verdict.detection == near and verdict.candidates == 2
    assert judge(CAMERA, e, [], CFG).reason == "no_detection"


def test_prediction_extrapolates_to_the_exposure():
    p = Prediction(1.0, 2.0, 1.5, -0.5, 100.0)
    assert p.at(102.0) == pytest.approx((4.0, 1.0))


def test_zoom_steps_and_magnification_are_inverse_and_the_camera_narrows():
    table = [(1, 1.0), (9999, 18.0)]
    assert magnification(table, 5000) == pytest.approx(1 + 17 * 4999 / 9998)
    assert zoom_steps(table, magnification(table, 5000)) == 5000
    assert magnification(CFG.zoom_table, 400) == pytest.approx(4.0)
    cam = view_camera(CFG.model_copy(update={"hfov_deg": 50.0}), 768, 576, (0, 0, 5), 90, -10, 200)
    assert cam.hfov_deg == pytest.approx(math.degrees(2 * math.atan(math.tan(math.radians(25)) / 2)))


def test_framing_centres_the_person_and_fills_the_image():
    unit = PinholeCamera.from_fov(768, 576, 51.0, (0.0, 0.0, 6.75), 90.0, -10.0)
    heading, tilt, m = framing((0.0, 0.0, 6.75), 3.0, 15.0, unit, CFG, 1.0, 8.0)
    aimed = unit.turned(heading, tilt).zoomed(m)
    foot, middle, head = aimed.project([[3.0, 15.0, 0.0], [3.0, 15.0, 0.85], [3.0, 15.0, 1.7]])
    assert middle == pytest.approx((aimed.cx, aimed.cy), abs=0.5)
    assert (foot[1] - head[1]) / 576 == pytest.approx(CFG.aim_fill, rel=0.02)
    assert framing((0.0, 0.0, 6.75), 0.0, 200.0, unit, CFG, 1.0, 8.0)[2] == 8.0  # the zoom's limit


def test_framing_with_the_planned_zoom_zooms_as_the_pose_manager_planned():
    """aim_zoom = "planned": the magnification is d / hold_m, clipped to 1 … zoom_max and the
    drive's range — the zoom the pose manager judged the capture's quality at, not aim_fill's."""
    unit = PinholeCamera.from_fov(768, 576, 51.0, (0.0, 0.0, 6.75), 90.0, -10.0)
    planned = VisionSection(aim_zoom="planned")
    for (x, y), m in [((3.0, 15.0), 15.297 / 5.0), ((0.0, 3.0), 1.0), ((0.0, 200.0), 6.0)]:
        heading, tilt, got = framing((0.0, 0.0, 6.75), x, y, unit, planned, 1.0, 8.0, plan=(5.0, 6.0))
        assert got == pytest.approx(m, rel=1e-3)
        assert (heading, tilt) == framing((0.0, 0.0, 6.75), x, y, unit, CFG, 1.0, 8.0)[:2]
    assert framing((0.0, 0.0, 6.75), 3.0, 15.0, unit, planned, 1.0, 8.0)[2] == 1.0  # fixed optics: 1×
    assert framing((0.0, 0.0, 6.75), 3.0, 15.0, unit, CFG, 1.0, 8.0, plan=(5.0, 6.0))[2] != pytest.approx(15.297 / 5)


def test_a_real_close_up_of_vtest_is_confirmed_where_the_man_walks_and_not_a_metre_off(vtest):
    """Frame 150 of vtest.avi: the man in the striped shirt near (605, 312) in the overview. An
    e-PTZ view aimed at him by framing(), searched by HOG in the expected region, confirms him;
    the same detections against a prediction 2 m off do not."""
    capture = cv2.VideoCapture(str(vtest))
    capture.set(cv2.CAP_PROP_POS_FRAMES, 150)
    frame = capture.read()[1]

    class Clock:
        t = 0.0

        def now(self):
            return self.t

    clock = Clock()
    drive = EptzDrive(OVERVIEW, clock=clock)
    x, y = OVERVIEW.to_ground([[605.0, 312.0]])[0]
    heading, tilt, m = framing(OVERVIEW.position, x, y, drive.view_camera(0.0), CFG, 1.0, 8.0)
    asyncio.run(drive.absolute(drive.mount.to_pan(heading), tilt, zoom_steps(CFG.zoom_table, m)))
    clock.t = 10.0
    view = drive.render(frame, clock.t)
    state = drive.state_at(clock.t)
    cfg = CFG.model_copy(update={"hfov_deg": OVERVIEW.hfov_deg})
    camera = view_camera(cfg, 768, 576, (state.x, state.y, state.z), state.orientation_deg, state.tilt_deg,
                         state.zoom)
    assert camera.project([[x, y, 0.85]])[0] == pytest.approx((camera.cx, camera.cy), abs=2.0)
    expected = expect_person(camera, x, y, cfg)
    detections = HogDetector().detect_region(view, expected.region, expected.box[3])
    verdict = judge(camera, expected, detections, cfg)
    assert verdict.success, (verdict.reason, detections)
    assert verdict.distance_m < 0.6
    off = expect_person(camera, x + 2.0, y, cfg)
    assert not judge(camera, off, detections, cfg).success
