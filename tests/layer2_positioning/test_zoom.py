"""Zoom-aware imaging quality and poses for a PTZ head (Eq. 4.1's reach grows with the focal length)."""

import math

import numpy as np
import pytest

from acn_mw.config.node import NodeConfig
from acn_mw.layer2_positioning.mapping_engine import MappingEngine
from acn_mw.layer2_positioning.pose_manager import PoseManager
from acn_mw.layer2_positioning.quality import (
    coefficient,
    planned_zoom,
    quality_of_view,
    zoomed_distance,
    zoomed_distance2,
    zoomed_reach2,
)
from acn_mw.sim.plant import CameraOptics
from tests.harness import config

C1, C2, Q_MIN = coefficient(7.9), coefficient(15.0), 0.75
ZOOM = (7.9 / 2, 6.0)  # hold at half the fixed-optics reach, a 6× lens


def test_the_reach_at_q_min_grows_with_the_zoom_range():
    """Eq. 4.1: tan(α/2) = (w·l_res/2)/d, so a z-fold focal length reaches z-fold: Q = q_min
    on the view axis at 7.9 m fixed, at 6 × 7.9 m with a 6× lens."""
    for zoom, reach in ((None, 7.9), (ZOOM, 6 * 7.9), ((7.9 / 2, 3.0), 3 * 7.9)):
        assert quality_of_view(0, 0, reach, 0, -1.0, 0, C1, C2, zoom) == pytest.approx(Q_MIN)
        assert quality_of_view(0, 0, reach * 1.01, 0, -1.0, 0, C1, C2, zoom) < Q_MIN
    d = np.array([1.0, 3.95, 10.0, 23.7, 30.0, 60.0])
    assert planned_zoom(d, ZOOM).tolist() == pytest.approx([1.0, 1.0, 10.0 / 3.95, 6.0, 6.0, 6.0])
    # the face stays the wanted size from hold to zoom_max × hold, then shrinks as without zoom at d/6
    assert zoomed_distance(d, ZOOM).tolist() == pytest.approx([1.0, 3.95, 3.95, 3.95, 5.0, 10.0])
    assert zoomed_distance(d, None).tolist() == d.tolist() and planned_zoom(d, None).tolist() == [1.0] * 6
    # the view angle's factor does not change with the zoom
    assert quality_of_view(0, 0, 20.0, 0, -1.0, 0.3, C1, C2, ZOOM) == pytest.approx(
        math.exp(C1 * 3.95**2) * quality_of_view(0, 0, 1e-9, 0, -1.0, 0.3, 0.0, C2))


def test_the_quick_filter_s_reach_inverts_the_effective_distance():
    rng = np.random.default_rng(4)
    d2 = rng.uniform(0, 60.0, 2000) ** 2
    for limit in (1.0, 3.95**2 - 1e-6, 3.95**2 + 1e-6, 20.0, 40.0):
        assert ((zoomed_distance2(d2, ZOOM) <= limit) == (d2 <= zoomed_reach2(limit, ZOOM))).all(), limit
    assert zoomed_reach2(20.0, None) == 20.0 and zoomed_reach2(math.inf, ZOOM) == math.inf


def test_a_pan_only_head_with_a_zoom_gets_a_pose_and_its_zoom_for_a_far_target():
    """A target walking straight at a PTZ head from 20 m away: with fixed optics no pose before
    it is within 7.9 m; with a 6× lens the best pose is at once, at the zoom 20/3.95 that holds
    the target at 3.95 m (Q = exp(c1·3.95²) = 0.93)."""
    mapping = MappingEngine((0.0, 0.0), 45.0, 1.0, 0.0, 0.0, mobile=False)
    camera = (0.0, 0.0, 0.0, 0.0, 0.0)  # facing +x (the target comes from there)
    target = [np.array([v]) for v in (20.0, 0.0, -1.5, 0.0)]
    fixed = PoseManager(C1, C2, Q_MIN, 90.0, zoom=None)
    best = fixed.best_poses(0.0, camera, mapping, *target)
    assert all(p.capture_time >= (20.0 - 7.9) / 1.5 and p.zoom == 1.0 for p in best)  # once within 7.9 m
    zoomed = PoseManager(C1, C2, Q_MIN, 90.0, zoom=ZOOM)
    (pose,) = zoomed.best_poses(0.0, camera, mapping, *target)
    assert pose.capture_time == pytest.approx(0.0, abs=0.05)
    assert pose.quality == pytest.approx(math.exp(C1 * 3.95**2), rel=1e-3)
    assert pose.zoom == pytest.approx(20.0 / 3.95, rel=1e-2)
    assert zoomed.corridor > fixed.corridor


def test_config_zoom_is_a_ptz_head_s_and_the_plant_judges_with_it():
    base = config().model_dump(mode="json")
    ptz = {**base, "actuation": {**base["actuation"], "kind": "ptz"}}
    cfg = NodeConfig.model_validate({**ptz, "quality": {"zoom_max": 6}})
    hold, zoom_max = cfg.quality.zoom()
    assert hold == pytest.approx(3.95, rel=1e-3) and zoom_max == 6
    assert NodeConfig.model_validate(ptz).quality.zoom() is None
    with pytest.raises(ValueError, match="only a kind = \"ptz\" head zooms"):
        NodeConfig.model_validate({**base, "quality": {"zoom_max": 6}})
    optics = CameraOptics.of(cfg)
    assert optics.zoom == cfg.quality.zoom()
    assert optics.depth_m == pytest.approx(6 * CameraOptics.of(NodeConfig.model_validate(ptz)).depth_m)


def _ptz_moves(quality: dict) -> list:
    from acn_mw.layer3_coordination.actions import MoveTo
    from tests.harness import Camera, of_type, request

    base = config().model_dump(mode="json")
    cfg = NodeConfig.model_validate({**base, "actuation": {**base["actuation"], "kind": "ptz"}, "quality": quality})
    cam = Camera(cfg)
    cx, cy = cam.core.center
    cam.pose(0.0, cx, cy)
    for k, t in enumerate((1.0, 2.0)):  # 11 m away, walking at the head at 1 m/s
        cam.request(t, request(7, cx + 11.0 - k, cy, t, vx=-1.0))
    cam.run_until(8.0)
    return of_type(cam.actions, MoveTo)


def test_the_core_commands_the_planned_zoom_of_a_ptz_head():
    """MoveTo carries PoseChoice.zoom for a head that plans its zoom, and no zoom otherwise."""
    zoomed = _ptz_moves({"zoom_max": 6})
    assert zoomed and all(m.zoom is not None and 1.0 <= m.zoom <= 6.0 for m in zoomed), zoomed
    assert zoomed[0].zoom == pytest.approx(11.0 / 3.95, rel=0.2)  # holds the far target at 3.95 m
    fixed = _ptz_moves({})
    assert fixed and all(m.zoom is None for m in fixed), fixed
