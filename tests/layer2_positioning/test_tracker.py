"""The constant-velocity Kalman filter and the multi-target tracker, against known motion."""

from collections import Counter

import numpy as np
import pytest
from filterpy.common import Q_continuous_white_noise
from filterpy.kalman import KalmanFilter

from acn_mw.layer2_positioning.tracker import (
    LOOK_RATE,
    MultiTargetTracker,
    TargetFilter,
    TrackerSettings,
    hellinger,
    predict,
    predict_many,
    process_noise,
    transition,
)

SIGMA = 0.3
R = np.eye(2) * SIGMA**2


def walk(v=(1.2, -0.5), p0=(2.0, 3.0), dt=0.1, steps=100, seed=1):
    rng = np.random.default_rng(seed)
    t = np.arange(steps) * dt
    truth = np.asarray(p0) + np.outer(t, v)
    return t, truth, truth + rng.normal(0, SIGMA, truth.shape)


def test_error_shrinks_below_the_measurements():
    t, truth, z = walk()
    f = TargetFilter(t[0], z[0], R)
    estimates = [f.x[:2].copy()]
    for k in range(1, len(t)):
        assert f.update(t[k], z[k], R)
        estimates.append(f.x[:2].copy())
    settled = slice(20, None)
    raw = np.sqrt(np.mean(np.sum((z[settled] - truth[settled]) ** 2, axis=1)))
    filtered = np.sqrt(np.mean(np.sum((np.array(estimates)[settled] - truth[settled]) ** 2, axis=1)))
    assert filtered < 0.6 * raw, (filtered, raw)
    # the reported uncertainty is honest: position and velocity errors within χ²₂ 0.997 of it
    err = f.x[:2] - truth[-1]
    assert err @ np.linalg.inv(f.covariance[:2, :2]) @ err < 11.8
    verr = f.x[2:] - (1.2, -0.5)
    assert verr @ np.linalg.inv(f.covariance[2:, 2:]) @ verr < 11.8
    assert np.hypot(*verr) < 0.8


def test_matches_filterpy():
    t, _, z = walk(steps=40, seed=4)
    ours = TargetFilter(t[0], z[0], R, q=0.3, speed_std=1.5)
    ref = KalmanFilter(dim_x=4, dim_z=2)
    ref.x = np.array([z[0, 0], z[0, 1], 0.0, 0.0])
    ref.P = np.diag([SIGMA**2, SIGMA**2, 1.5**2, 1.5**2])
    ref.H = np.array([[1.0, 0, 0, 0], [0, 1.0, 0, 0]])
    ref.R = R
    for k in range(1, len(t)):
        dt = t[k] - t[k - 1]
        ref.F = np.array([[1, 0, dt, 0], [0, 1, 0, dt], [0, 0, 1, 0], [0, 0, 0, 1.0]])
        ref.Q = Q_continuous_white_noise(dim=2, dt=dt, spectral_density=0.3, block_size=2, order_by_dim=False)
        ref.predict()
        ref.update(z[k])
        ours.update(t[k], z[k], R)
        np.testing.assert_allclose(ours.x, ref.x, atol=1e-9)
        np.testing.assert_allclose(ours.covariance, ref.P, atol=1e-9)


def test_prediction_at_any_time():
    f = TargetFilter(0.0, (0.0, 0.0), R, velocity=(1.0, 2.0), speed_std=0.1)
    pos, cov = f.position_at(2.0)
    np.testing.assert_allclose(pos, (2.0, 4.0))
    _, cov_later = f.position_at(4.0)
    assert np.all(np.linalg.eigvalsh(cov_later - cov) > 0)  # uncertainty grows with the horizon
    assert f.t == 0.0  # predicting does not change the filter
    x, p = f.predict(1.0)
    assert x.shape == (4,) and p.shape == (4, 4) and np.allclose(p, p.T)


def test_out_of_sequence_updates_are_exact():
    t, _, z = walk(steps=12, seed=2)
    in_order = TargetFilter(t[0], z[0], R)
    for k in range(1, 12):
        in_order.update(t[k], z[k], R)
    shuffled = TargetFilter(t[0], z[0], R)
    for k in (1, 3, 2, 6, 4, 5, 9, 7, 8, 11, 10):
        assert shuffled.update(t[k], z[k], R)
    np.testing.assert_allclose(shuffled.x, in_order.x, atol=1e-12)
    np.testing.assert_allclose(shuffled.covariance, in_order.covariance, atol=1e-12)
    assert shuffled.t == t[11] and shuffled.updates == in_order.updates == 12


def test_too_old_is_refused():
    f = TargetFilter(0.0, (0, 0), R, history=3)
    for k in range(1, 6):
        f.update(k * 0.1, (0.1 * k, 0), R)
    before = f.x.copy()
    assert not f.update(0.15, (5.0, 5.0), R)
    assert f.refused == 1
    np.testing.assert_array_equal(f.x, before)


def test_batched_functions_agree_with_single():
    filters = [TargetFilter(0.1 * k, (k, -k), R * (k + 1), velocity=(0.5, k)) for k in range(5)]
    x, p = predict_many(filters, 3.0)
    for k, f in enumerate(filters):
        xs, ps = f.predict(3.0)
        np.testing.assert_allclose(x[k], xs)
        np.testing.assert_allclose(p[k], ps)
    assert transition(np.zeros((2, 3))).shape == (2, 3, 4, 4)
    q = process_noise(1.0, 0.3)
    assert q[2, 2] == pytest.approx(0.3) and q[0, 0] == pytest.approx(0.1) and q[0, 2] == pytest.approx(0.15)
    x1, _ = predict(np.array([0, 0, 1.0, 1.0]), np.eye(4), 2.0, 0.0)
    np.testing.assert_allclose(x1, (2, 2, 1, 1))


def crossing(steps=60, dt=0.1, seed=3):
    """Two walkers crossing in an X at t = 3 s, each detection with noise."""
    rng = np.random.default_rng(seed)
    t = np.arange(steps) * dt
    a = np.column_stack([-4.5 + 1.5 * t, -3.0 + 1.0 * t])
    b = np.column_stack([4.5 - 1.5 * t, -3.0 + 1.0 * t])
    return t, a, b, rng


@pytest.mark.parametrize("seed", [3, 5, 8])
def test_crossing_tracks_keep_their_ids(seed):
    t, a, b, rng = crossing(seed=seed)
    tracker = MultiTargetTracker(TrackerSettings())
    sigma = 0.15
    cov = np.eye(2) * sigma**2
    before: dict[int, set[str]] = {}
    after: dict[int, set[str]] = {}
    for k, tk in enumerate(t):
        order = rng.permutation(2)  # detections come in no particular order
        truth = [("a", a[k]), ("b", b[k])]
        dets = [truth[i] for i in order]
        z = np.array([p for _, p in dets]) + rng.normal(0, sigma, (2, 2))
        tracks = tracker.step(tk, z, [cov, cov], payloads=[name for name, _ in dets])
        # within a few frames of the crossing the two are closer than the noise: either may
        # be updated with the other's detection; what must hold is who is who on either side
        side = before if tk < 2.5 else after if tk > 3.5 else None
        for track in tracks:
            if side is not None and track.detection is not None:
                side.setdefault(track.id, set()).add(track.payload)
    assert tracker.started == 2 and len(tracker.confirmed()) == 2
    assert before == after and sorted(map(sorted, before.values())) == [["a"], ["b"]], (before, after)


def test_birth_confirmation_and_death():
    s = TrackerSettings(confirm_hits=3, confirm_window=5, max_coast_s=0.5)
    tracker = MultiTargetTracker(s, first_id=100)
    cov = np.eye(2) * 0.01
    # a walker seen for 10 steps, then gone; one clutter detection at step 2
    for k in range(10):
        z = [[0.1 * k, 0.0]] + ([[8.0, 8.0]] if k == 2 else [])
        tracker.step(0.1 * k, z, [cov] * len(z))
        if k == 1:
            assert not tracker.tracks[0].confirmed
        if k == 2:
            assert tracker.tracks[0].confirmed and tracker.tracks[0].id == 100
    assert [tr.id for tr in tracker.tracks] == [100]  # the clutter track ended unconfirmed
    for k in range(10, 17):
        tracker.step(0.1 * k, np.zeros((0, 2)), np.zeros((0, 2, 2)))
    assert tracker.tracks == [] and tracker.confirmed_total == 1 and tracker.ended == 2
    tracker.step(2.0, [[3.0, 3.0]], [cov])
    assert tracker.tracks[0].id == 102  # ids are never reused
    with pytest.raises(ValueError, match="confirm_hits"):
        MultiTargetTracker(TrackerSettings(confirm_hits=6, confirm_window=5))


def test_a_track_keeps_the_running_mean_of_its_looks():
    red, blue = np.array([1.0, 0.0, 0.0]), np.array([0.0, 0.0, 1.0])
    assert hellinger(red, red) == pytest.approx(0.0) and hellinger(red, blue) == pytest.approx(1.0)
    assert hellinger([0.5, 0.5, 0.0], [0.0, 0.5, 0.5]) == pytest.approx(np.sqrt(0.5))
    assert hellinger(np.stack([red, blue]), red[None, :]).tolist() == pytest.approx([0.0, 1.0])  # broadcasts
    tracker = MultiTargetTracker(TrackerSettings(confirm_hits=1))
    cov = np.eye(2) * 0.01
    tracker.step(0.0, [[0.0, 0.0], [5.0, 0.0]], [cov, cov], looks=[red, None])
    assert tracker.tracks[0].look.tolist() == red.tolist() and tracker.tracks[1].look is None
    tracker.step(0.1, [[0.1, 0.0], [5.0, 0.0]], [cov, cov], looks=[blue, ()])
    first = tracker.tracks[0].look
    assert first.tolist() == pytest.approx([1 - LOOK_RATE, 0.0, LOOK_RATE]) and first.sum() == pytest.approx(1.0)
    assert tracker.tracks[1].look is None  # () is no look
    for k in range(2, 40):
        tracker.step(0.1 * k, [[0.1 * k, 0.0]], [cov], looks=[blue])
    assert hellinger(tracker.tracks[0].look, blue) < 0.01  # the old colours fade


@pytest.mark.parametrize("look_gate, taken", [(1.0, True), (0.7, False)])
def test_a_track_coasting_where_someone_else_steps_in_does_not_take_him_over(look_gate, taken):
    """A walker in red tracked for 2 s is then hidden; 0.4 s later a walker in blue steps out
    0.2 m from where the red one would be. By position alone the coasting red track takes the
    blue walker's detections (his id handed to someone else); with the look gate (the blue
    detections 0.85 from the red track's running look) the blue walker starts a track of his own
    and the red track coasts and ends."""
    red, blue = np.array([0.7, 0.2, 0.1, 0.0]), np.array([0.0, 0.1, 0.2, 0.7])
    assert hellinger(red, blue) > 0.7
    tracker = MultiTargetTracker(TrackerSettings(look_gate=look_gate, max_coast_s=1.0))
    cov = np.eye(2) * 0.05**2
    for k in range(20):
        tracker.step(0.1 * k, [[0.1 * k * 1.2, 0.0]], [cov], looks=[red])
    first = tracker.tracks[0].id
    for k in range(20, 24):
        tracker.step(0.1 * k, np.zeros((0, 2)), np.zeros((0, 2, 2)))
    for k in range(24, 45):
        tracker.step(0.1 * k, [[0.1 * k * 1.2 + 0.2, 0.05]], [cov], looks=[blue])
    holder = [tr.id for tr in tracker.tracks if tr.detection is not None]
    assert (holder == [first]) == taken
    assert tracker.started == (1 if taken else 2)
    assert not taken or tracker.tracks[0].look is not None
    if not taken:
        assert [tr.id for tr in tracker.tracks] == [first + 1]  # the red track ended
    mixed = MultiTargetTracker(TrackerSettings(look_gate=look_gate))
    for k in range(20):  # looks too few to trust (fewer than 5 hits): position alone decides
        looks = [red] if k < 3 else [blue]
        mixed.step(0.1 * k, [[0.1 * k, 0.0]], [cov], looks=looks)
    assert mixed.started == 1


def test_assign_is_scipy_s_assignment_with_or_without_conflicts():
    """The shortcut (no conflict), the tried matchings (small groups) and SciPy (large groups)
    give exactly the pairs linear_sum_assignment gives on the whole matrix."""
    from scipy.optimize import linear_sum_assignment

    from acn_mw.layer2_positioning.tracker import SMALL_GROUP, _groups, assign

    rng = np.random.default_rng(3)
    paths = Counter()
    for _ in range(1500):
        cost = rng.uniform(0, 40, (rng.integers(1, 9), rng.integers(1, 9)))
        gate = float(rng.choice([5.0, 13.8, 25.0]))
        within = cost <= gate
        rows, cols = linear_sum_assignment(np.where(within, cost, gate * 1e3))
        expected = [(int(i), int(j)) for i, j in zip(rows, cols) if within[i, j]]
        assert assign(cost, gate) == expected
        if (within.sum(axis=0) <= 1).all() and (within.sum(axis=1) <= 1).all():
            paths["shortcut"] += 1
        else:
            for r, c in _groups(within):
                paths["tried" if within[np.ix_(r, c)].sum() <= SMALL_GROUP else "scipy"] += 1
    assert min(paths.values()) > 50, paths  # every path was taken


def test_a_node_s_vision_and_the_tracker_module_do_not_load_scipy():
    import json
    import subprocess
    import sys

    probe = ("import json, sys; import acn_mw.vision, acn_mw.layer2_positioning.tracker; "
             "print(json.dumps('scipy' in sys.modules))")
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True).stdout
    assert json.loads(out) is False
