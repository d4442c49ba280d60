"""No person requested twice: the perceiver's re-identification on a rendered crowd with ground truth.

The real motion detector on 60 s of :func:`~acn_mw.sim.people_video.crowd_scene` (16
walkers crossing both ways in front of and behind a panel), the perceiver's core, and every
request matched to the walker it is about (``benchmarks/bench_reid.py`` runs more crowds).
Marked slow: 600 frames rendered and detected take 25–80 s on the shared two cores.
"""

import cv2
import numpy as np
import pytest

from acn_mw.config.perceiver import PerceiverConfig
from acn_mw.layer0_sensing.people import MotionDetector
from acn_mw.layer2_positioning.homography import GroundHomography
from acn_mw.perceiver.core import PerceiverCore
from acn_mw.sim.people_video import crowd_scene, identities

FPS = 10.0


@pytest.fixture(scope="module")
def crowd():
    cv2.setNumThreads(1)
    scene = crowd_scene(60.0, 16, seed=3)
    rng = np.random.default_rng(103)
    detector = MotionDetector(fps=FPS)
    return scene, [detector.detect(scene.render(k / FPS, rng)) for k in range(int(60 * FPS))]


def requests(scene, found, tracker):
    cfg = PerceiverConfig.model_validate({"id": 1, "source": {"uri": "crowd.avi"},
                                          "homography": {"matrix": scene.camera.homography.tolist()},
                                          "tracker": tracker})
    core = PerceiverCore(cfg, GroundHomography(cfg.homography.matrix))
    sent = []
    for k, detections in enumerate(found):
        core.on_frame(1000.0 + k / FPS, detections)
        sent.extend((k / FPS, tim) for tim in core.requests())
    return identities(sent, scene), core


@pytest.mark.slow
def test_a_crowd_s_broken_tracks_keep_their_people_s_target_ids(crowd):
    scene, found = crowd
    off, _ = requests(scene, found, {"reassociate_s": 0})
    assert off["people_multi_id"] >= 4  # the occlusions do break tracks: without re-identification
    on, core = requests(scene, found, {})
    assert on["people_multi_id"] == 0 and core.reassociated >= 6
    assert on["people"] >= off["people"] - 1  # at most one walker handed another's id
    blind, _ = requests(scene, found, {"reassociate_look": 1.0})
    assert blind["people"] < on["people"]  # without the colours, more walkers get someone else's id


@pytest.mark.slow
def test_a_person_pushing_a_trolley_is_one_target_not_two():
    """Half of a crowd's walkers push a trolley 0.7 m ahead of them: a second moving blob the
    tracker follows on its own. Without merging, those walkers are requested under two ids at
    once; merging the younger of two tracks moving together into the older leaves at most one."""
    cv2.setNumThreads(1)
    scene = crowd_scene(60.0, 16, seed=1, carts=8)
    rng = np.random.default_rng(101)
    detector = MotionDetector(fps=FPS)
    found = [detector.detect(scene.render(k / FPS, rng)) for k in range(int(60 * FPS))]
    apart, _ = requests(scene, found, {"merge_m": 0.0})
    assert apart["people_multi_id"] >= 5
    merged, core = requests(scene, found, {})
    assert merged["people_multi_id"] <= 1 and core.merged >= 4
    assert merged["people"] >= apart["people"] - 1
