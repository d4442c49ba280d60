"""The pose manager's plan for an uncertain prediction, against Monte Carlo draws of the target."""

import json
from dataclasses import replace
import math
import subprocess
import sys

import numpy as np
import pytest

from acn_mw.layer2_positioning.geometry import bearing_deg, in_field_of_view, view_angle_deg
from acn_mw.layer2_positioning.mapping_engine import MappingEngine
from acn_mw.layer2_positioning.pose_manager import WAIT_SHARE, PoseManager, corridor_points, entry_pose
from acn_mw.layer2_positioning.prediction import covariance_at
from acn_mw.layer2_positioning.quality import coefficient, quality_of_view

C1, C2, Q_MIN = coefficient(7.9), coefficient(15.0), 0.75


def monte_carlo(camera, target, velocity, cov, tau, q, span=48.0, draws=200_000, seed=0):
    """Share of draws of the target's true state at the capture that the plant would accept."""
    pp, pv, vv = (float(v) for v in covariance_at(*cov, tau, q))
    block = np.array([[pp, pv], [pv, vv]])
    rng = np.random.default_rng(seed)
    ex = rng.multivariate_normal([0, 0], block, draws)  # (position, velocity) error along x
    ey = rng.multivariate_normal([0, 0], block, draws)
    tx, ty = target[0] + ex[:, 0], target[1] + ey[:, 0]
    vx, vy = velocity[0] + ex[:, 1], velocity[1] + ey[:, 1]
    facing = bearing_deg(camera[0], camera[1], target[0], target[1])
    depth = 7.9 * 5
    ok = quality_of_view(camera[0], camera[1], tx, ty, vx, vy, C1, C2) > Q_MIN
    ok &= in_field_of_view(tx, ty, camera[0], camera[1], facing, span, depth)
    return ok.mean()


CASES = [
    # camera, predicted target, velocity, covariance block (p00, p01, p11), τ
    ((5.0, 0.0), (0.0, 0.0), (1.5, 0.0), (0.01, 0.005, 0.01), 1.0),
    ((6.5, 0.3), (0.0, 0.0), (1.5, 0.0), (0.0025, 0.0, 0.002), 1.0),
    ((3.0, 0.0), (0.0, 0.0), (1.5, 0.0), (0.06, 0.03, 0.04), 1.0),
    ((4.0, 0.5), (0.0, 0.0), (0.0, 1.5), (0.02, 0.01, 0.02), 0.5),
    ((2.0, 0.0), (0.0, 0.0), (1.5, 0.0), (0.25, 0.1, 0.1), 1.0),
]


@pytest.mark.parametrize("camera, target, velocity, cov, tau", CASES)
def test_success_probability_matches_draws_of_the_target(camera, target, velocity, cov, tau):
    q = 0.02
    pm = PoseManager(C1, C2, Q_MIN, 90.0, 48.0, process_noise=q)
    d2 = (camera[0] - target[0]) ** 2 + (camera[1] - target[1]) ** 2
    beta = view_angle_deg(target[0], target[1], velocity[0], velocity[1], camera[0], camera[1])
    p = pm.success_probability(np.array([d2]), np.array([beta]), np.array([math.hypot(*velocity)]),
                               np.array([tau]), tuple(np.array([c]) for c in cov))[0]
    assert p == pytest.approx(monte_carlo(camera, target, velocity, cov, tau, q), abs=0.08)


def test_without_uncertainty_a_pose_above_q_min_is_certain():
    pm = PoseManager(C1, C2, Q_MIN, 90.0, 48.0)
    p = pm.success_probability(np.array([25.0]), np.array([3.0]), np.array([1.5]), np.array([1.0]),
                               (np.array([1e-9]), np.array([0.0]), np.array([1e-9])))
    assert p[0] == pytest.approx(1.0)


def test_planning_for_uncertainty_takes_safer_poses_and_throughput_the_earliest():
    """A target walking +x at 1.5 m/s toward a camera's range: the thesis's rule picks the
    highest Q, throughput the earliest likely capture; a vague prediction has no likely pose
    far ahead."""
    mapping = MappingEngine((12.5, 0.0), 12.5, 0.5, 5.0, 2.5, mobile=True)
    camera = (12.5, 0.0, 0.0, 0.0, 180.0)
    target = [np.array([v]) for v in (2.0, 0.0, 1.5, 0.0)]
    quality = PoseManager(C1, C2, Q_MIN, 90.0, 48.0).best_poses(0.0, camera, mapping, *target)[0]
    fast = PoseManager(C1, C2, Q_MIN, 90.0, 48.0, value="throughput").best_poses(0.0, camera, mapping, *target)[0]
    assert fast.capture_time < quality.capture_time and fast.quality < quality.quality
    sure = (np.array([0.0025]), np.array([0.0]), np.array([0.0004]))
    vague = (np.array([0.25]), np.array([0.0]), np.array([0.2]))
    planner = PoseManager(C1, C2, Q_MIN, 90.0, 48.0, value="throughput", process_noise=0.001)
    likely = planner.best_poses(0.0, camera, mapping, *target, cov=sure)[0]
    assert likely.probability >= 0.9
    assert planner.best_poses(0.0, camera, mapping, *target, cov=vague) == []


def test_an_idle_camera_waits_on_the_path_past_the_entry_facing_the_target():
    center, radius, d_limit = (12.5, 12.5), 12.5, 7.9
    x, y, heading, t_in = entry_pose(center, radius, d_limit, -10.0, 12.5, 1.5, 0.0)
    assert t_in == pytest.approx(10.0 / 1.5)  # enters at x = 0
    assert (x, y) == pytest.approx((WAIT_SHARE * d_limit, 12.5)) and abs(heading) == pytest.approx(180.0)
    # A path grazing the disc: the wait is at most half its chord past the entry, inside A_r.
    x, y, _, _ = entry_pose(center, radius, d_limit, -10.0, 24.5, 1.5, 0.0)
    half_chord = math.sqrt(radius**2 - 12.0**2)  # 3.5 m < WAIT_SHARE·D
    assert x == pytest.approx(12.5) and math.hypot(x - 12.5, y - 12.5) <= radius
    assert x - (12.5 - half_chord) == pytest.approx(half_chord)
    assert entry_pose(center, radius, d_limit, 5.0, 12.5, 1.5, 0.0) is None  # inside already
    assert entry_pose(center, radius, d_limit, -10.0, 12.5, -1.5, 0.0) is None  # walking away
    assert entry_pose(center, radius, d_limit, -10.0, 30.0, 1.5, 0.0) is None  # passing by
    assert entry_pose(center, radius, d_limit, -10.0, 12.5, 0.0, 0.0) is None  # standing


def test_quadrature_is_numpys_hermite_gauss_rule():
    """The pose manager's written-out five-point rule is, bit for bit, numpy's (weights normalised)."""
    from acn_mw.layer2_positioning import pose_manager

    nodes, weights = np.polynomial.hermite_e.hermegauss(5)
    assert pose_manager._NODES.tolist() == nodes.tolist()
    assert pose_manager._WEIGHTS.tolist() == (weights / weights.sum()).tolist()


def test_normal_cdf_is_scipys_ndtr_to_the_last_bits():
    """The node's own Φ agrees with ``scipy.special.ndtr`` to 1e-15 over the line, tails and
    saturation included, and keeps the argument's shape."""
    from scipy.special import ndtr

    from acn_mw.layer2_positioning.pose_manager import normal_cdf

    x = np.concatenate((np.linspace(-40.0, 40.0, 20001), np.random.default_rng(1).normal(0.0, 3.0, 20000)))
    assert np.max(np.abs(normal_cdf(x) - ndtr(x))) <= 1e-15
    assert normal_cdf(np.array([-np.inf, 0.0, np.inf])).tolist() == [0.0, 0.5, 1.0]
    assert normal_cdf(x[:40000].reshape(4, -1)).shape == (4, 10000)


def test_planning_for_uncertainty_loads_no_scipy():
    """A node plans under the robust default without SciPy (issue 17: +14.7 MB of RSS)."""
    probe = ("import json, sys, numpy as np; from acn_mw.layer2_positioning.pose_manager import PoseManager; "
             f"pm = PoseManager({C1!r}, {C2!r}, {Q_MIN!r}, 90.0); "
             "p = pm.success_probability(np.array([25.0]), np.array([3.0]), np.array([1.5]), np.array([1.0]), "
             "(np.array([0.04]), np.array([0.0]), np.array([0.01]))); "
             "print(json.dumps([float(p[0]), 'scipy' in sys.modules]))")
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True).stdout
    probability, scipy_loaded = json.loads(out)
    assert 0.0 < probability <= 1.0 and not scipy_loaded


@pytest.mark.parametrize("seed", range(60))
def test_earliest_likely_is_the_full_ranking_without_computing_it(seed):
    """``throughput`` under uncertainty picks, per target, what ranking every pose by (capture
    time, −probability, order) picks — ties in time included (capture times on a 0.5 s raster),
    across the batches of many targets."""
    rng = np.random.default_rng(seed)
    pm = PoseManager(C1, C2, Q_MIN, 90.0, value="throughput", horizon_s=2.0)
    n, targets = int(rng.integers(1, 300)), int(rng.integers(1, 12))
    ti = np.sort(rng.integers(0, targets, n))
    t_cap = np.round(rng.uniform(0.0, 6.0, n) * 2.0) / 2.0
    d2, beta = rng.uniform(1.0, 60.0, n), rng.uniform(-40.0, 40.0, n)
    speed = rng.uniform(0.5, 2.0, n)
    cov = tuple(rng.uniform(0.001, 0.2, targets) * s for s in (1.0, 0.1, 0.5))
    threshold = float(rng.uniform(0.3, 0.95))
    prob = pm.success_probability(d2, beta, speed, np.minimum(t_cap, 2.0), tuple(c[ti] for c in cov))
    likely = np.flatnonzero(prob >= threshold)
    order = likely[np.lexsort((-prob[likely], t_cap[likely], ti[likely]))]
    ranked = ti[order]
    expected = [(int(k), float(prob[k])) for k in order[np.concatenate(([True], ranked[1:] != ranked[:-1]))]] \
        if order.size else []
    assert pm._earliest_likely(ti, t_cap, d2, beta, speed, cov, threshold) == expected


@pytest.mark.parametrize("seed", range(40))
def test_corridor_points_are_the_full_test_of_every_point(seed):
    """The row-by-row search finds exactly the (target, point) pairs, in ``np.nonzero`` order,
    that testing every point of the actuation range finds: odd radii and steps, far centers,
    ptz heads, axis-parallel and nearly axis-parallel headings, targets on grid lines, a zero
    and a wide corridor."""
    rng = np.random.default_rng(seed)
    for _ in range(25):
        radius, step = float(rng.choice([0.3, 3.7, 12.5, 25.0])), float(rng.choice([0.25, 0.37, 0.5, 2.0]))
        center = tuple(rng.uniform(-1000.0, 1000.0, 2))
        mapping = MappingEngine(center, radius, step, 5.0, 2.5, mobile=rng.random() > 0.1)
        n = int(rng.integers(1, 30))
        tx = center[0] + rng.uniform(-3 * radius, 3 * radius, n)
        ty = center[1] + rng.uniform(-3 * radius, 3 * radius, n)
        tx = np.where(rng.random(n) < 0.3, center[0] + np.round((tx - center[0]) / step) * step, tx)
        heading = np.where(rng.random(n) < 0.2, rng.choice([0.0, math.pi / 2, math.pi, -math.pi / 2], n),
                           rng.uniform(-math.pi, math.pi, n))
        ux, uy = np.cos(heading), np.sin(heading)
        tiny = rng.random(n) < 0.1
        ux = np.where(tiny, rng.choice([1e-13, -1e-13, 1e-10, 0.0], n), ux)
        uy = np.where(tiny, np.where(uy < 0, -1.0, 1.0) * np.sqrt(1.0 - ux * ux), uy)
        keep = np.flatnonzero(rng.random(n) < 0.8)
        corridor = float(rng.choice([0.0, step / 2, step, 1.05, 3.0]))
        rel_x, rel_y = mapping.px[None, :] - tx[keep, None], mapping.py[None, :] - ty[keep, None]
        along = ux[keep, None] * rel_x + uy[keep, None] * rel_y
        lateral = np.abs(ux[keep, None] * rel_y - uy[keep, None] * rel_x)
        ti, pj = np.nonzero((lateral <= corridor) & (along >= 0.0))
        got_ti, got_pj = corridor_points(mapping, tx, ty, ux, uy, keep, corridor)
        assert got_ti.tolist() == keep[ti].tolist() and got_pj.tolist() == pj.tolist()


@pytest.mark.parametrize("uncertain", [False, True])
def test_throughput_takes_a_fast_targets_best_pose_within_the_slack_and_a_walkers_earliest(uncertain):
    """Issue 12: for a target faster than the camera (15 m/s against 5) the earliest likely pose
    (q ≈ 0.78 in the sweep) lost the robust profile half the thesis's captures; with ``slack_s``
    it takes the best quality captured at most that much later. A walker keeps the earliest pose."""
    mapping = MappingEngine((0.0, 0.0), 62.5, 0.5, 5.0, 2.5, mobile=True)
    camera = (0.0, 0.0, 0.0, 0.0, 0.0)
    cov = (np.array([0.0025]), np.array([0.001]), np.array([0.001])) if uncertain else None
    plan = {}
    for speed, start in ((15.0, -100.0), (1.5, -12.0)):
        target = [np.array([v]) for v in (start, 6.0, speed, 0.0)]
        for slack in (0.0, 4.0):
            pm = PoseManager(C1, C2, Q_MIN, 90.0, 48.0, value="throughput", process_noise=0.001, slack_s=slack)
            plan[speed, slack] = pm.best_poses(0.0, camera, mapping, *target, cov=cov)[0]
    earliest, slacked = plan[15.0, 0.0], plan[15.0, 4.0]
    assert slacked.quality > earliest.quality + 0.1
    assert earliest.capture_time < slacked.capture_time <= earliest.capture_time + 4.0
    assert plan[1.5, 4.0] == plan[1.5, 0.0]


@pytest.mark.parametrize("seed", range(20))
def test_success_probability_of_a_few_poses_is_the_numpy_pass_bit_for_bit(seed):
    """A few poses are computed in Python floats (issue 17: numpy's per-call cost); every bit
    is the numpy pass's over the same poses — far and near, head-on and sideways, vague and
    sure covariances, τ beyond the horizon."""
    from acn_mw.layer2_positioning import pose_manager

    rng = np.random.default_rng(seed)
    pm = PoseManager(C1, C2, Q_MIN, 90.0, float(rng.uniform(20.0, 90.0)), value="throughput",
                     process_noise=float(rng.choice([0.0, 0.02, 0.5])))
    n = 4 * pose_manager._SMALL + 3  # above _SMALL: numpy's pass
    d2 = rng.uniform(0.0, 80.0, n) ** rng.choice([1.0, 2.0])
    beta, speed = rng.uniform(0.0, 180.0, n), rng.uniform(0.0, 3.0, n)
    tau = np.minimum(rng.uniform(0.0, 8.0, n), 2.0)
    cov = tuple(rng.uniform(0.0, 0.5, n) * s for s in (1.0, 0.2, 0.6))
    whole = pm.success_probability(d2, beta, speed, tau, cov)
    for size in (1, 4, pose_manager._SMALL):
        parts = [pm.success_probability(d2[i:i + size], beta[i:i + size], speed[i:i + size], tau[i:i + size],
                                        tuple(c[i:i + size] for c in cov)) for i in range(0, n, size)]
        assert np.concatenate(parts).tobytes() == whole.tobytes()


@pytest.mark.parametrize("value", ["quality", "throughput"])
@pytest.mark.parametrize("seed", range(15))
def test_one_target_alone_gets_the_pose_it_gets_among_others(seed, value):
    """A call for one target (its arithmetic in Python floats, broadcast as scalars) gives, bit
    for bit, the pose the same target gets in a call for several — moving and resting cameras,
    with and without a covariance."""
    rng = np.random.default_rng(seed)
    center = (float(rng.uniform(0.0, 250.0)), float(rng.uniform(0.0, 250.0)))
    mapping = MappingEngine(center, 12.5, 0.5, 5.0, 2.5, mobile=True)
    pm = PoseManager(C1, C2, Q_MIN, 90.0, 48.0, value=value, success_probability=0.5, process_noise=0.02,
                     horizon_s=2.0)
    n = 6
    angle = rng.uniform(-math.pi, math.pi, n)
    tx, ty = center[0] - 15.0 * np.cos(angle) + rng.normal(0, 3, n), center[1] - 15.0 * np.sin(angle) + rng.normal(0, 3, n)
    heading = angle + rng.normal(0.0, 0.3, n)
    tvx, tvy = 1.5 * np.cos(heading), 1.5 * np.sin(heading)
    tvx[0] = tvy[0] = 0.0  # one standing target: no pose
    moving = rng.random() < 0.5
    camera = (center[0] + rng.normal(0, 2), center[1] + rng.normal(0, 2), *(rng.normal(0, 1, 2) if moving else (0.0, 0.0)),
              float(rng.uniform(-180, 180)))
    cov = tuple(rng.uniform(0.0002, 0.004, n) * s for s in (1.0, 0.1, 0.5)) if rng.random() < 0.7 else None
    together = {c.target_index: c for c in pm.best_poses(3.0, camera, mapping, tx, ty, tvx, tvy, cov)}
    found = 0
    for i in range(n):
        alone = pm.best_poses(3.0, camera, mapping, tx[i:i + 1], ty[i:i + 1], tvx[i:i + 1], tvy[i:i + 1],
                              None if cov is None else tuple(c[i:i + 1] for c in cov))
        expected = together.get(i)
        assert alone == ([] if expected is None else [replace(expected, target_index=0)])
        found += expected is not None
    assert 1 <= found <= n - 1
