"""The people detectors on rendered walkers and on OpenCV's vtest.avi (read through the layer's video reader)."""

import json
import math
import re
from pathlib import Path

import cv2
import numpy as np
import pytest

from acn_mw.layer0_sensing.people import DetectorError, HogDetector, MotionDetector, open_detector
from acn_mw.layer0_sensing.video import VideoReader
from acn_mw.layer2_positioning.homography import GroundHomography
from acn_mw.sim.people_video import crossing_scene
from acn_mw.sim.sample_video import SampleUnavailable, vtest_path

# Foot points of the people in vtest frames 250 and 550 (768×576), counted by eye on the
# frames; at 250 two walk shoulder to shoulder (645 and 665).
VTEST_PEOPLE = {
    250: [(50, 244), (207, 224), (399, 327), (561, 264), (645, 185), (665, 185), (617, 353)],
    550: [(139, 229), (420, 200), (613, 242), (656, 408), (196, 512), (260, 510)],
}
WARMUP = 100


@pytest.fixture(scope="module")
def vtest_detections():
    try:
        path = vtest_path()
    except SampleUnavailable as exc:
        pytest.skip(str(exc))
    out = {}
    with VideoReader(str(path)) as video:
        for frame in VTEST_PEOPLE:
            # 10 s of background learning, starting on a frame with people in it: their
            # ghosts must not count either
            detector = MotionDetector(fps=10.0)
            video.seek(frame - WARMUP)
            for _ in range(WARMUP + 1):
                image = video.read()
                found = detector.detect(image)
            out[frame] = (image, found)
    return out


def covers(d, point, slack=6):
    u, v = point
    return d.x - slack <= u <= d.x + d.w + slack and abs(d.y + d.h - v) <= 0.3 * d.h


def test_rendered_walkers_are_found_where_they_stand():
    scene = crossing_scene()
    ground = GroundHomography(scene.camera.homography)
    detector = MotionDetector(fps=10.0, min_height_px=12)
    rng = np.random.default_rng(1)
    found = missed = extra = 0
    errors = []
    for k in range(80):
        t = k / 10
        detections = detector.detect(scene.render(t, rng))
        if t < 1.0:
            continue
        truth = np.array(list(scene.truth(t).values()))
        feet = ground.to_ground(np.array([d.foot for d in detections]).reshape(-1, 2))
        dist = np.linalg.norm(truth[:, None, :] - feet[None, :, :], axis=2) if len(feet) else np.full((len(truth), 1), 9.0)
        near = dist.min(axis=1)
        found += int((near < 0.5).sum())
        missed += int((near >= 0.5).sum())
        extra += int((dist.min(axis=0) >= 0.5).sum()) if len(feet) else 0
        errors.extend(near[near < 0.5])
    # the two cross at t ≈ 3.5 s: for a few frames they are one blob
    assert found / (found + missed) > 0.85, (found, missed)
    assert extra / (found + extra) < 0.1, (found, extra)
    assert np.median(errors) < 0.25  # m on the ground, at ~13 m from a CIF camera


def test_vtest_people_found(vtest_detections):
    for k, people in VTEST_PEOPLE.items():
        image, found = vtest_detections[k]
        hits = sum(any(covers(d, p) for d in found) for p in people)
        strays = [d for d in found if not any(covers(d, p) for p in people)]
        assert hits >= len(people) - 1, (k, hits, found)
        assert len(strays) <= 1, (k, strays)
        assert all(0 < d.score <= 1 for d in found)


def test_hog_confirms_people_and_not_grass(vtest_detections):
    image, found = vtest_detections[550]
    hog = HogDetector()
    big = [d for d in found if d.h > 90]  # the three nearest: a camera's close-up is larger still
    confirmed = [hog.confirm(image, d.box) for d in big]
    assert sum(c is not None for c in confirmed) >= 2
    for c, d in zip(confirmed, big):
        if c is not None:
            assert abs(c.foot[0] - d.foot[0]) < d.h / 2 and abs(c.foot[1] - d.foot[1]) < d.h / 2
    assert hog.confirm(image, (430.0, 420.0, 50.0, 130.0)) is None  # the grass by the tripod


def test_bad_model_files_are_named(tmp_path):
    with pytest.raises(DetectorError, match="does not exist"):
        HogDetector(model=str(tmp_path / "people.yml"))
    junk = tmp_path / "junk.yml"
    junk.write_text("%YAML:1.0\nnothing: 1\n")
    with pytest.raises(DetectorError, match="not a HOG descriptor"):
        HogDetector(model=str(junk))
    saved = tmp_path / "hog.yml"
    reference = cv2.HOGDescriptor()
    reference.setSVMDetector(cv2.HOGDescriptor_getDefaultPeopleDetector())
    reference.save(str(saved))
    assert HogDetector(model=str(saved)).window == (64, 128)
    with pytest.raises(DetectorError, match="not motion or hog"):
        open_detector("yolo")


def test_frames_must_keep_their_size():
    detector = MotionDetector()
    detector.detect(np.zeros((288, 352, 3), np.uint8))
    with pytest.raises(ValueError, match="704×576 after frames of 352×288"):
        detector.detect(np.zeros((576, 704, 3), np.uint8))


def test_a_person_s_colours_are_his_own_and_stay_his():
    """The motion detector's look of each rendered walker: the same walker's looks 0.5 s apart
    are close (median 0.12), two walkers dressed differently far apart (median 0.87;
    Hellinger distances)."""
    from acn_mw.layer0_sensing.people import LOOK_BINS, colour_histogram
    from acn_mw.layer2_positioning.tracker import hellinger

    scene = crossing_scene()  # walker 0 in red-brown, 1 in blue, 2 in black
    ground = GroundHomography(scene.camera.homography)
    detector = MotionDetector(fps=10.0, min_height_px=12)
    rng = np.random.default_rng(3)
    looks: dict[int, list] = {0: [], 1: []}
    for k in range(40):
        t = k / 10
        found = detector.detect(scene.render(t, rng))
        if t < 2.0:
            continue
        truth = scene.truth(t)
        for d in found:
            x, y = ground.to_ground(np.array([d.foot]))[0]
            near = [w for w, (px, py) in truth.items() if w in looks and np.hypot(x - px, y - py) < 0.6]
            if len(near) == 1:
                assert len(d.look) == int(np.prod(LOOK_BINS)) and sum(d.look) == pytest.approx(1.0)
                looks[near[0]].append(np.array(d.look))
    assert len(looks[0]) > 10 and len(looks[1]) > 10
    same = [hellinger(a, b) for w in looks for a, b in zip(looks[w], looks[w][5:])]
    other = [hellinger(a, b) for a in looks[0] for b in looks[1]]
    # one frame's look can be off (the two overlap where they cross: 0.51 at worst here); the
    # tracker's running mean of the looks rides that out
    assert np.percentile(same, 90) < 0.3 and np.percentile(other, 10) > 0.7, (np.percentile(same, 90),
                                                                              np.percentile(other, 10))
    hsv = cv2.cvtColor(scene.background(), cv2.COLOR_BGR2HSV)
    assert colour_histogram(hsv, np.zeros(hsv.shape[:2], bool)) == ()


CLOSEUPS = Path(__file__).parent / "closeups"


def closeup(name: str) -> tuple[np.ndarray, tuple[float, ...]]:
    """A real close-up of a live vtest run (an e-PTZ camera's crop, the HOG box inside it)."""
    boxes = json.loads((CLOSEUPS / "boxes.json").read_text())
    return cv2.imread(str(CLOSEUPS / f"{name}.jpg")), tuple(boxes[name])


def test_a_person_s_close_up_colours_are_his_not_the_ground_s():
    """The man in the red and navy jacket, taken live 49 s apart: on pavement, a woman in black
    beside him, then on the lawn. The box's colours put the two close-ups 0.42 apart (beyond the
    seen-before gate's 0.35: he was stored twice); his own pixels, told from the ground by
    GrabCut, 0.31. Two men in dark jackets and jeans stay apart either way."""
    from acn_mw.layer0_sensing.people import body_look, box_look
    from acn_mw.layer2_positioning.tracker import hellinger

    def apart(look, a: str, b: str) -> float:
        return float(hellinger(np.asarray(look(*closeup(a))), np.asarray(look(*closeup(b)))))

    assert apart(box_look, "red_jacket_pavement", "red_jacket_lawn") > 0.35
    assert apart(body_look, "red_jacket_pavement", "red_jacket_lawn") < 0.33
    assert apart(body_look, "dark_jacket_bald", "dark_jacket_young") > 0.38
    image, box = closeup("red_jacket_lawn")
    look = body_look(image, box)
    assert sum(look) == pytest.approx(1.0) and look == body_look(image, box)  # the same every time
    assert body_look(image, (0.0, 0.0, image.shape[1], image.shape[0])) == box_look(image, (0.0, 0.0, image.shape[1],
                                                                                         image.shape[0]))
    assert body_look(image, (5000.0, 0.0, 50.0, 100.0)) == ()


LOOKS_SET = Path(__file__).parents[2] / "benchmarks" / "data" / "looks"
"""85 real close-ups of live vtest runs, labelled by eye with the person they show (10 persons)."""


def labelled(name: str) -> dict[tuple[str, int], np.ndarray]:
    """Each labelled close-up's look, by (person, vtest frame); several runs' close-ups of one
    person at one moment keep the first."""
    from acn_mw.layer0_sensing.people import LOOKS

    out = {}
    for e in json.loads((LOOKS_SET / "labels.json").read_text()):
        out.setdefault((e["person"], e["frame"]),
                       np.asarray(LOOKS[name](cv2.imread(str(LOOKS_SET / e["image"])), tuple(e["box"]))))
    return out


def distances(name: str) -> tuple[np.ndarray, np.ndarray]:
    """Hellinger distances of the pairs the seen-before gate could judge (within its 60 s, vtest's
    600 frames): one person's close-ups at least a second apart, and different persons'."""
    from itertools import combinations

    from acn_mw.layer2_positioning.tracker import hellinger

    same, different = [], []
    for ((p, f), a), ((q, g), b) in combinations(labelled(name).items(), 2):
        if abs(f - g) <= 600 and (p != q or abs(f - g) >= 10):
            (same if p == q else different).append(float(hellinger(a, b)))
    return np.array(same), np.sort(different)


def test_the_upper_and_lower_body_apart_tell_one_person_from_another_better_than_the_body_s_colours():
    """On the labelled live close-ups, the stripes look (the gate's default) keeps more of one
    person's pairs within the limit at the same share of different persons' pairs within it
    (5 %: 0.72 against the GrabCut body look's 0.59), and at the gate's limits (0.45 against the
    body look's 0.35) as many of one person's pairs with a quarter of the lookalikes (26 / 94)."""
    from acn_mw.config.vision import SeenBeforeSection

    settings = SeenBeforeSection()
    assert settings.appearance == "stripes" and settings.look is None and settings.limit == 0.45
    s_new, d_new = distances("stripes")
    s_old, d_old = distances("body")
    assert len(s_new) == len(s_old) > 400 and len(d_new) == len(d_old) > 2500

    def within_at(same: np.ndarray, different: np.ndarray, share: float) -> float:
        return float(np.mean(same <= different[int(share * len(different))]))

    assert within_at(s_new, d_new, 0.05) >= within_at(s_old, d_old, 0.05) + 0.1
    assert within_at(s_new, d_new, 0.01) >= within_at(s_old, d_old, 0.01) + 0.1
    assert np.mean(s_new <= settings.limit) >= np.mean(s_old <= 0.35) - 0.05
    assert np.sum(d_new <= settings.limit) * 3 < np.sum(d_old <= 0.35)


def test_the_bald_man_on_two_grounds_is_one_and_the_young_man_is_not_him():
    """Real close-ups the body look got wrong: the bald man in the olive jacket at frames 192 and
    320 (pavement; a sign beside him, then the lawn's edge) 0.96 apart by his body's colours,
    0.35 by his upper and lower body; the young man at frame 417 and the bald man at 320, both
    in dark jackets over jeans, 0.18 by the body's colours (within its 0.35) and 0.65 apart by the
    stripes: the young man's black jumper under the open jacket is not the olive jacket."""
    from acn_mw.config.vision import SeenBeforeSection
    from acn_mw.layer2_positioning.tracker import hellinger

    limit = SeenBeforeSection().limit
    new, old = labelled("stripes"), labelled("body")
    assert hellinger(new["bald", 192], new["bald", 320]) < limit < 0.9 < hellinger(old["bald", 192], old["bald", 320])
    assert hellinger(old["young", 417], old["bald", 320]) < 0.35 < 0.6 < hellinger(new["young", 417], new["bald", 320])
    assert hellinger(new["young", 417], new["bald", 320]) > limit


def test_the_stripes_look_is_two_halves_of_the_box_s_middle():
    from acn_mw.layer0_sensing.people import BODY_WIDTH_PX, LOOK_BINS, colour_histogram, stripes_look

    image, box = closeup("red_jacket_lawn")
    look = stripes_look(image, box)
    bins = int(np.prod(LOOK_BINS))
    assert len(look) == 2 * bins and sum(look) == pytest.approx(1.0) and sum(look[:bins]) == pytest.approx(0.5)
    assert look == stripes_look(image, box)
    x, y, w, h = box
    assert w > 2 * BODY_WIDTH_PX  # the live box is shrunk: the look is that of the same box at the set's scale
    middle = image[math.floor(y + 0.15 * h):math.ceil(y + h), math.floor(x + 0.3 * w):math.ceil(x + 0.7 * w)]
    scale = BODY_WIDTH_PX / w
    small = cv2.resize(middle, (round(middle.shape[1] * scale), round(middle.shape[0] * scale)),
                       interpolation=cv2.INTER_AREA)
    upper = small[:round(0.35 * h * small.shape[0] / middle.shape[0])]
    assert np.allclose(np.asarray(look[:bins]) * 2, colour_histogram(cv2.cvtColor(upper, cv2.COLOR_BGR2HSV)))
    full = image[round(y + 0.15 * h):round(y + 0.5 * h), round(x + 0.3 * w):round(x + 0.7 * w)]
    assert not np.allclose(np.asarray(look[:bins]) * 2, colour_histogram(cv2.cvtColor(full, cv2.COLOR_BGR2HSV)))
    # the red jacket is above, the navy trousers below: the upper half holds most of the red hues
    red = [k for k in range(bins) if k // (LOOK_BINS[1] * LOOK_BINS[2]) in (0, LOOK_BINS[0] - 1)]
    assert sum(look[k] for k in red) > 3 * sum(look[bins + k] for k in red)
    assert stripes_look(image, (5000.0, 0.0, 50.0, 100.0)) == ()
    assert stripes_look(image, (10.0, 10.0, 0.0, 100.0)) == ()


def test_a_person_cut_by_the_image_s_edge_keeps_the_stripe_that_is_seen():
    """The lower body below the image (or a stripe only a row of which is in it): the upper body
    alone weighs 1, the lower half is 0 — such a look is the same person's half-seen look again,
    and lies beyond every limit from a whole look; the upper body cut off likewise."""
    from acn_mw.config.vision import SeenBeforeSection
    from acn_mw.layer0_sensing.people import LOOK_BINS, colour_histogram, stripes_look
    from acn_mw.layer2_positioning.tracker import hellinger

    bins = int(np.prod(LOOK_BINS))
    image = np.zeros((100, 100, 3), np.uint8)
    image[:, :] = (0, 0, 200)  # red everywhere
    image[50:] = (200, 0, 0)  # blue from row 50 down
    whole = stripes_look(image, (20.0, 0.0, 60.0, 100.0))
    assert sum(whole[:bins]) == pytest.approx(0.5) and sum(whole[bins:]) == pytest.approx(0.5)
    red = colour_histogram(cv2.cvtColor(image[:1, :1], cv2.COLOR_BGR2HSV))
    blue = colour_histogram(cv2.cvtColor(image[99:, :1], cv2.COLOR_BGR2HSV))
    for box in [(0.0, 60.0, 60.0, 100.0), (0.0, 49.0, 60.0, 100.0)]:  # the lower stripe: none, then 1 of its 50 rows
        cut = stripes_look(image, box)
        assert len(cut) == 2 * bins and np.allclose(cut[:bins], blue) and not any(cut[bins:])
        assert hellinger(cut, stripes_look(image, (0.0, 55.0, 60.0, 100.0))) < 0.01  # the same half again
    upper_cut = stripes_look(image, (0.0, -50.0, 60.0, 100.0))  # rows -35 … 0: the upper stripe out of the image
    assert not any(upper_cut[:bins]) and np.allclose(upper_cut[bins:], red)
    all_blue = np.full_like(image, (200, 0, 0))
    assert hellinger(cut, stripes_look(all_blue, (20.0, 0.0, 60.0, 100.0))) == pytest.approx(math.sqrt(1 - 0.5 ** 0.5))
    assert math.sqrt(1 - 0.5 ** 0.5) > SeenBeforeSection().limit  # never taken for a whole look
    assert stripes_look(image, (0.0, 200.0, 60.0, 100.0)) == ()  # below the image


def test_bench_looks_prints_the_figures_and_names_a_bad_labels_file(tmp_path):
    import subprocess
    import sys

    bench = Path(__file__).parents[2] / "benchmarks" / "bench_looks.py"
    out = subprocess.run([sys.executable, str(bench), "--look", "stripes", "body", "--limits", "0.45", "--worst", "1"],
                         capture_output=True, text=True, timeout=120, check=True).stdout.splitlines()
    assert out[0].startswith("85 close-ups of 10 persons")
    figures = {}
    for name in ("stripes", "body"):
        line = next(line for line in out if line.startswith(f"{name}: AUC"))
        assert "(517 one person's pairs, 2963 different)" in line, line
        auc, = re.findall(r"AUC (\d\.\d+)", line)
        same, different = re.search(r"≤ 0\.45: one person's (\d\.\d+), different (\d+)", line).groups()
        at_1 = re.search(r"1 % different ≤ \d\.\d+: one person's (\d\.\d+)", line).group(1)
        figures[name] = float(auc), float(same), int(different), float(at_1)
    # bounds, not this build's digits (libjpeg and OpenCV round differently): 0.92 / 0.89, 0.52 / 0.35 at 1 %
    assert figures["stripes"][0] > figures["body"][0] + 0.015
    assert figures["stripes"][3] > figures["body"][3] + 0.1
    assert figures["stripes"][1] >= 0.45 and figures["stripes"][2] * 5 < figures["body"][2]  # 29 / 360 lookalikes
    assert any(line.startswith("  farthest one person's: ") for line in out)
    bad = tmp_path / "labels.json"
    bad.write_text('[{"image": "absent.jpg", "person": "x", "frame": 1, "box": [0, 0, 1, 1]}]')
    run = subprocess.run([sys.executable, str(bench), "--labels", str(bad)], capture_output=True, text=True, timeout=60)
    assert run.returncode == 2 and "absent.jpg" in run.stderr.strip() and "Traceback" not in run.stderr
