import numpy as np

from acn_mw.config.scenario import ScenarioConfig
from acn_mw.sim.targets import TargetPopulation


def population(**kw):
    s = ScenarioConfig(grid=2, area_m=100.0, rate=2.0, duration_s=500.0, warmup_s=10.0, **kw)
    return TargetPopulation.generate(s, np.random.default_rng(0))


def test_straight_targets_cross_perpendicular_at_constant_speed():
    tg = population()
    assert 800 < len(tg) < 1200  # Poisson, rate 2 over 500 s
    ids = np.arange(len(tg))
    np.testing.assert_allclose(tg.exit - tg.start, 100.0 / 1.5)
    x0, y0, vx, vy = tg.state(ids, tg.start)
    on_edge = np.isclose(x0, 0) | np.isclose(x0, 100) | np.isclose(y0, 0) | np.isclose(y0, 100)
    assert on_edge.all()
    np.testing.assert_allclose(np.hypot(vx, vy), 1.5)
    assert ((np.abs(vx) == 1.5) | (np.abs(vy) == 1.5)).all()  # perpendicular to the entry side
    assert ((tg.salient >= tg.start) & (tg.salient <= tg.exit)).all()
    assert set(np.unique(tg.side)) == {0, 1, 2, 3}


def test_parabolic_targets_keep_their_speed_and_leave_on_an_edge():
    tg = population(trajectory="parabolic")
    ids = np.arange(len(tg))
    mid = (tg.start + tg.exit) / 2
    x, y, vx, vy = tg.state(ids, mid)
    np.testing.assert_allclose(np.hypot(vx, vy), 1.5, rtol=1e-9)
    # Speed along the path: the distance walked in 1 s is 1.5 m (chord ≈ arc).
    x2, y2, _, _ = tg.state(ids, mid + 1.0)
    np.testing.assert_allclose(np.hypot(x2 - x, y2 - y), 1.5, rtol=1e-3)
    xe, ye, _, _ = tg.state(ids, tg.exit)
    edge = np.isclose(xe, 0, atol=1e-6) | np.isclose(xe, 100, atol=1e-6) | np.isclose(ye, 0, atol=1e-6) | np.isclose(ye, 100, atol=1e-6)
    assert edge.all()
    assert np.abs(tg.b).max() > 10.0  # they do bend


def test_spread_narrows_the_entry_band():
    tg = population(spread_m=5.0)
    assert ((tg.w0 >= 47.5) & (tg.w0 <= 52.5)).all()


def test_active_and_salient_sets():
    tg = population()
    t = 250.0
    act = tg.active(t)
    assert ((tg.start[act] <= t) & (tg.exit[act] > t)).all()
    sal = tg.salient_active(t)
    assert set(sal) <= set(act) and (tg.salient[sal] <= t).all()
    # Steady state: about rate × crossing time targets inside.
    assert 2.0 * 100 / 1.5 * 0.8 < act.size < 2.0 * 100 / 1.5 * 1.2
