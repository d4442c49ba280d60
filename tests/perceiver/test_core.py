"""The perceiver's sans-IO core: detections per frame in, 30-byte TIMs once per f_p period out."""

import numpy as np
import pytest

from acn_mw.config.perceiver import PerceiverConfig
from acn_mw.layer0_sensing.people import Detection
from acn_mw.layer1_comm.wire import NO_CAMERA, TIM, timestamp_ms
from acn_mw.layer2_positioning.homography import GroundHomography
from acn_mw.perceiver.core import PerceiverCore, first_track_number, inside
from acn_mw.sim.people_video import PERSON_HEIGHT_M, OverviewCamera, Walker

CAMERA = OverviewCamera()
FPS = 10.0


def config(**changes):
    data = {"id": 5, "f_p_hz": 2.0, "source": {"uri": "clip.avi"},
            "homography": {"matrix": CAMERA.homography.tolist()}}
    data.update(changes)
    return PerceiverConfig.model_validate(data)


def detections(walkers, t, rng, noise_px=0.7):
    out = []
    for w in walkers:
        if not w.present(t):
            continue
        x, y = w.position(t)
        (foot, head), _ = CAMERA.project(np.array([[x, y, 0.0], [x, y, PERSON_HEIGHT_M]]))
        h = foot[1] - head[1]
        u, v = foot + rng.normal(0, noise_px, 2)
        tall = getattr(w, "height_share", 1.0) * h
        wide = getattr(w, "width_share", 1.0) * 0.3 * h
        out.append(Detection(u - wide / 2, v - tall, wide, tall, 0.8, getattr(w, "look", ())))
    return out


WALKERS = [Walker((-4.0, 4.0), (1.2, 0.4)), Walker((4.0, 6.0), (-1.0, 0.0))]


def run(core, walkers, seconds, t0=1000.0, seed=1):
    rng = np.random.default_rng(seed)
    sent = []
    for k in range(int(seconds * FPS)):
        t = t0 + k / FPS
        core.on_frame(t, detections(walkers, k / FPS, rng))
        tims = core.requests()
        sent.append((t, k / FPS, tims))
    return sent


def test_requests_once_per_period_with_ids_positions_and_velocities():
    core = PerceiverCore(config(), GroundHomography(CAMERA.homography), first_track=77)
    sent = run(core, WALKERS, 4.0)
    periods = [(t, tims) for t, _, tims in sent if tims]
    # every 0.5 s from the first frame + 0.5 s until 4 s: 7 periods, the first before any
    # track is min_age_s = 1 s old
    assert core.periods == 7 and len(periods) == 6
    assert np.allclose(np.diff([t for t, _ in periods]), 0.5)
    ids = set()
    for t, tims in periods:
        for tim in tims:
            assert TIM.decode(tim.encode()) == tim and len(tim.encode()) == 30
            assert tim.camera_id == NO_CAMERA and tim.observed == 0 and tim.scheduled == 0
            assert tim.t_occ_ms == timestamp_ms(t)
            ids.add(tim.target_id)
    assert ids == {(5 << 20) | 77, (5 << 20) | 78}
    last_t, last_rel, last = next((t, rel, tims) for t, rel, tims in reversed(sent) if tims)
    for tim in last:
        truth = min(WALKERS, key=lambda w: np.hypot(tim.x_mm / 1000 - w.position(last_rel)[0],
                                                    tim.y_mm / 1000 - w.position(last_rel)[1]))
        x, y = truth.position(last_rel)
        assert np.hypot(tim.x_mm / 1000 - x, tim.y_mm / 1000 - y) < 0.25
        assert np.hypot(tim.vx_mm_s / 1000 - truth.velocity[0], tim.vy_mm_s / 1000 - truth.velocity[1]) < 0.4
    assert core.published == sum(len(tims) for _, tims in periods) and core.salient_ids == ids


def test_unconfirmed_and_unsalient_tracks_are_not_requested():
    region = [(-10.0, 5.0), (10.0, 5.0), (10.0, 20.0), (-10.0, 20.0)]  # only y ≥ 5: the second walker
    core = PerceiverCore(config(salience={"region": region}), GroundHomography(CAMERA.homography))
    sent = run(core, WALKERS, 2.0)
    xs = {tim.y_mm for _, _, tims in sent for tim in tims}
    assert xs and all(y >= 5000 for y in xs)
    standing = [Walker((0.0, 5.0), (0.0, 0.0))]
    core = PerceiverCore(config(salience={"min_speed_m_s": 0.5}), GroundHomography(CAMERA.homography))
    assert all(not tims for _, _, tims in run(core, standing, 3.0))
    assert len(core.tracker.confirmed()) == 1
    # a detection seen once is no request
    core = PerceiverCore(config(), GroundHomography(CAMERA.homography))
    core.on_frame(0.0, detections(WALKERS[:1], 0.0, np.random.default_rng(0)))
    for k in range(1, 20):
        core.on_frame(k / FPS, [])
        assert core.requests() == []


def test_above_the_horizon_is_counted_not_tracked():
    core = PerceiverCore(config(), GroundHomography(CAMERA.homography))
    core.on_frame(0.0, [Detection(100, -400, 10, 30, 0.9)])  # its foot is far above the horizon
    assert core.off_ground == 1 and core.tracker.tracks == []


def test_track_numbers_and_polygons():
    assert first_track_number(0.0) == 0
    assert first_track_number(86_399.95) == 863_999 & ((1 << 20) - 1)
    square = np.array([[0, 0], [2, 0], [2, 2], [0, 2]], float)
    assert inside(square, 1, 1) and not inside(square, 3, 1) and not inside(square, 1, -0.1)


def test_config_refuses_what_cannot_work():
    with pytest.raises(ValueError, match="exactly one of matrix"):
        config(homography={})
    with pytest.raises(ValueError, match="3 rows of 3"):
        config(homography={"matrix": [[1, 0], [0, 1]]})
    with pytest.raises(ValueError, match=r"point 2 has 3 numbers"):
        config(homography={"points": [[0, 0, 0, 0], [1, 1, 1]]})
    with pytest.raises(ValueError, match="less than or equal to 4095"):
        config(id=4096)
    with pytest.raises(ValueError, match="not a URL"):
        config(source={"kind": "url", "uri": "camera.local"})


class Hidden(Walker):
    """A walker not detected while behind an occluder, ``hidden`` = (from, to) s, whose
    detections carry ``look`` (a colour histogram) when given."""

    def __init__(self, start, velocity, hidden, t_in=0.0, look=()):
        super().__init__(start, velocity, t_in=t_in)
        self.hidden = hidden
        self.look = look

    def present(self, t):
        return t >= self.t_in and not self.hidden[0] <= t < self.hidden[1]


def ids_of(sent):
    return {tim.target_id for _, _, tims in sent for tim in tims}


@pytest.mark.parametrize("hidden_s, same_id", [(2.5, True), (7.0, True), (11.0, False)])
def test_a_person_lost_behind_an_occluder_keeps_his_target_id_when_found_soon_after(hidden_s, same_id):
    """The tracker ends a track after max_coast_s (1.5 s) without a detection; the new track of the
    same walker takes over the lost one's id if it was born ≤ reassociate_s (10 s) after the loss."""
    walker = Hidden((-4.0, 5.0), (0.4, 0.0), (2.0, 2.0 + hidden_s))
    core = PerceiverCore(config(), GroundHomography(CAMERA.homography))
    sent = run(core, [walker], hidden_s + 6.0)
    assert core.tracker.started >= 2  # the tracker itself lost him
    assert (len(ids_of(sent)) == 1) == same_id
    assert core.reassociated == int(same_id)
    off = PerceiverCore(config(tracker={"reassociate_s": 0}), GroundHomography(CAMERA.homography))
    assert len(ids_of(run(off, [walker], hidden_s + 6.0))) == 2


RED = (0.7, 0.2, 0.1, 0.0)
BLUE = (0.0, 0.1, 0.2, 0.7)


@pytest.mark.parametrize("colours, handed_over", [((RED, RED), True), ((RED, (0.6, 0.3, 0.1, 0.0)), True),
                                                  ((RED, BLUE), False), ((RED, ()), True)])
def test_only_someone_dressed_alike_takes_over_a_lost_target(colours, handed_over):
    """A walker lost behind an occluder at 2 s and someone who steps out where he would be 3 s
    later: the id is handed over when their colour histograms are close (Hellinger ≤
    reassociate_look), or when one has none (position and time only), not otherwise."""
    lost = Hidden((-4.0, 5.0), (1.0, 0.0), (2.0, 99.0), look=colours[0])
    found = Hidden((1.0, 5.0), (1.0, 0.0), (0.0, 0.0), t_in=5.0, look=colours[1])  # where the lost one would be
    core = PerceiverCore(config(), GroundHomography(CAMERA.homography))
    assert (len(ids_of(run(core, [lost, found], 9.0))) == 1) == handed_over
    assert core.reassociated == int(handed_over)
    blind = PerceiverCore(config(tracker={"reassociate_look": 1.0}), GroundHomography(CAMERA.homography))
    assert len(ids_of(run(blind, [lost, found], 9.0))) == 1  # colours ignored: always handed over


def test_a_lost_target_is_not_handed_to_someone_far_from_its_predicted_path():
    """Within reassociate_m (6 m) but outside the gate of the prediction's uncertainty: a walker
    lost 0.5 s ago cannot be 4 m across his path."""
    lost = Hidden((-4.0, 5.0), (1.0, 0.0), (2.0, 99.0), look=RED)
    across = Hidden((-2.0, 1.0), (1.0, 0.0), (0.0, 0.0), t_in=2.5, look=RED)
    core = PerceiverCore(config(), GroundHomography(CAMERA.homography))
    assert len(ids_of(run(core, [lost, across], 7.0))) == 2 and core.reassociated == 0


def test_someone_else_appearing_elsewhere_gets_an_id_of_his_own():
    lost = Hidden((-4.0, 5.0), (1.2, 0.0), (2.0, 20.0))  # leaves for good at 2 s
    other = Walker((4.0, 9.0), (-1.0, 0.0), t_in=2.5)     # 4 m away from where the first would be
    core = PerceiverCore(config(), GroundHomography(CAMERA.homography))
    assert len(ids_of(run(core, [lost, other], 7.0))) == 2 and core.reassociated == 0


class Fragment(Walker):
    """A piece of a person the detector boxes on its own: ``height_share`` of a person's height
    at its foot point (a trolley pushed ahead, a bag, a split-off part of the silhouette)."""

    def __init__(self, start, velocity, t_in=0.0, t_out=float("inf"), height_share=0.4):
        super().__init__(start, velocity, t_in=t_in, t_out=t_out)
        self.height_share = height_share


def test_a_person_split_into_two_tracks_is_one_target_and_two_people_side_by_side_are_two():
    """One walker and a fragment 0.5 m ahead of him, moving with him: two confirmed tracks the
    perceiver merges (the younger absorbed) into one target id; without merging they are two
    targets — the person captured twice. Two walkers side by side 0.7 m apart, each boxed at a
    person's size, stay two."""
    person = Walker((-4.0, 5.0), (1.2, 0.0), t_in=0.3)
    fragment = Fragment((-3.5, 5.0), (1.2, 0.0), t_in=0.3)
    core = PerceiverCore(config(), GroundHomography(CAMERA.homography))
    assert len(ids_of(run(core, [person, fragment], 5.0))) == 1 and core.merged == 1
    apart = PerceiverCore(config(tracker={"merge_m": 0.0}), GroundHomography(CAMERA.homography))
    assert len(ids_of(run(apart, [person, fragment], 5.0))) == 2
    couple = [Walker((-0.35, 9.0), (0.0, -1.0)), Walker((0.35, 9.0), (0.0, -1.0))]
    core = PerceiverCore(config(), GroundHomography(CAMERA.homography))
    assert len(ids_of(run(core, couple, 5.0))) == 2 and core.merged == 0


def test_when_the_older_of_merged_tracks_ends_the_younger_speaks_for_the_target():
    """The fragment is seen first (its track is the older) and leaves after 3 s while the
    walker goes on: his requests carry on under the one target id to the end."""
    fragment = Fragment((-3.76, 5.0), (1.2, 0.0), t_out=3.0)  # 0.5 m ahead of him
    person = Walker((-4.0, 5.0), (1.2, 0.0), t_in=0.2)
    core = PerceiverCore(config(), GroundHomography(CAMERA.homography))
    sent = run(core, [fragment, person], 7.0)
    assert len(ids_of(sent)) == 1 and core.merged == 1
    late = [tims for _, rel, tims in sent if rel > 5.0 and tims]
    assert late and all(len(tims) == 1 for tims in late)
    assert abs(late[-1][0].x_mm / 1000 - person.position(6.9)[0]) < 0.5


class Drifting(Walker):
    """A walker whose velocity changes to ``then`` at ``at`` s (position continuous)."""

    def __init__(self, start, velocity, at, then):
        super().__init__(start, velocity)
        self.at, self.then = at, then

    def position(self, t):
        if t <= self.at:
            return super().position(t)
        x, y = super().position(self.at)
        return x + self.then[0] * (t - self.at), y + self.then[1] * (t - self.at)


def test_two_people_once_seen_side_by_side_are_never_merged_when_they_walk_close():
    """A couple walks side by side 0.8 m apart for 2 s — two people's boxes, apart — then closes
    in to 0.15 m and walks on together, one box largely over the other, as vtest's couple in the
    red-and-navy jacket and the black coat does. Two tracks that move together and are not seen
    side by side in those frames would be merged (the younger absorbed into the older's id);
    these were seen apart before, so they stay two targets."""
    left = Drifting((-0.4, 9.0), (0.0, -1.0), 2.0, (0.16, -1.0))
    right = Drifting((0.4, 9.0), (0.0, -1.0), 2.0, (-0.16, -1.0))
    core = PerceiverCore(config(tracker={"merge_s": 0.3}), GroundHomography(CAMERA.homography))
    sent = run(core, [left, right], 7.0)
    assert core.merged == 0 and len({tim.target_id for _, rel, tims in sent if rel > 5.5 for tim in tims}) == 2
    assert len(core._apart) == 1
    forgetful = PerceiverCore(config(tracker={"merge_s": 0.3}), GroundHomography(CAMERA.homography))
    rng = np.random.default_rng(1)
    for k in range(70):  # the rule before: a frame of two people side by side only put off the merge
        forgetful.on_frame(1000.0 + k / FPS, detections([left, right], k / FPS, rng))
        forgetful._apart.clear()
        forgetful.requests()
    assert forgetful.merged == 1


def test_a_track_last_seen_as_two_people_in_one_box_hands_its_id_to_no_one():
    """A walker whose last boxes were twice a person's width (another walker boxed with him) is
    lost; a man steps out where he would be. Whose id would it be? With ``one_person_m`` he gets
    an id of his own; the same loss with a one-person box is handed over."""
    for width, handed_over in ((2.5, False), (1.0, True)):
        lost = Hidden((-4.0, 5.0), (1.0, 0.0), (2.0, 99.0), look=RED)
        lost.width_share = width
        found = Hidden((0.0, 5.0), (1.0, 0.0), (0.0, 0.0), t_in=4.0, look=RED)
        core = PerceiverCore(config(tracker={"one_person_m": 0.95}), GroundHomography(CAMERA.homography))
        assert (len(ids_of(run(core, [lost, found], 8.0))) == 1) == handed_over, width
        assert core.reassociated == int(handed_over)
        off = PerceiverCore(config(), GroundHomography(CAMERA.homography))  # the default: no width rule
        assert len(ids_of(run(off, [lost, found], 8.0))) == 1
