"""Ψ (Eq. 5.9), its argmax and certainty (§6.1), the sub-frame peak and the drift fit (Eq. 5.5)."""

import math

import numpy as np
import pytest

from acn_mw.layer3_coordination.acfsync.cooperative.correlation import (
    certainty, correlate, fit_drift, offset_of_curves, peaks, psi, subframe_peak)

T = 0.04


def spiky_curve(n, rng, spikes=None):
    spikes = n // 10 if spikes is None else spikes
    s = rng.exponential(0.01, n)
    for i in rng.choice(np.arange(5, n - 5), spikes, replace=False):
        s[i] += rng.uniform(0.05, 0.2)
    return s


def test_psi_is_the_mean_product_at_each_lag():
    a = np.array([1.0, 2.0, 3.0])
    b = np.array([0.0, 1.0, 2.0, 3.0, 0.0])
    # a[i] faces b[1 + i + k]: k = 0 is the perfect match.
    got = psi(a, b, np.array([-1, 0, 1]), b_origin=1)
    assert got == pytest.approx([(1 * 0 + 2 * 1 + 3 * 2) / 3, (1 + 4 + 9) / 3, (1 * 2 + 2 * 3 + 0) / 3])


@pytest.mark.parametrize("shift", [-30, -7, 0, 7, 23, 49])
@pytest.mark.parametrize("zero_mean", [True, False])
def test_correlation_finds_a_known_shift(shift, zero_mean):
    rng = np.random.default_rng(abs(shift) + 10 * zero_mean)
    full = spiky_curve(400, rng)
    # A: 50 values from frame 150 on; B: the same scene with its clock `shift` frames ahead.
    ts_a = np.arange(150, 200) * T
    ts_b = np.arange(0, 400) * T + shift * T
    corr = correlate(ts_a, full[150:200], ts_b, full, T, 49, zero_mean=zero_mean)
    assert corr.offset_frames == shift
    assert corr.offset_subframe == pytest.approx(shift, abs=0.5)
    assert corr.offset_s == pytest.approx(shift * T, abs=T / 2)
    assert corr.certainty > 0.1


def test_frame_phase_goes_into_the_offset():
    rng = np.random.default_rng(3)
    full = spiky_curve(300, rng)
    # B's frames are stamped 12 ms later than A's for the same content, plus 5 frames.
    corr = correlate(np.arange(100, 150) * T, full[100:150], np.arange(300) * T + 5 * T + 0.012, full, T, 49)
    assert corr.offset_frames == 5
    assert corr.grid_offset_s == pytest.approx(0.012, abs=1e-9)
    assert corr.offset_s == pytest.approx(5 * T + 0.012, abs=T / 4)


def test_centre_moves_the_search_window():
    rng = np.random.default_rng(4)
    full = spiky_curve(600, rng)
    ts_b = np.arange(600) * T + 120 * T  # 120 frames: beyond ±49 around 0
    wrong = correlate(np.arange(200, 250) * T, full[200:250], ts_b, full, T, 49)
    right = correlate(np.arange(200, 250) * T, full[200:250], ts_b, full, T, 49, centre_s=118 * T)
    assert wrong.offset_frames != 120
    assert right.offset_frames == 120
    assert right.lags[0] == 118 - 49 and right.lags[-1] == 118 + 49


def test_subframe_offset_from_a_sampled_peak():
    # Ψ sampled from a parabola whose vertex is at 0.3: the vertex is found exactly.
    lags = np.arange(-3, 4)
    values = 10.0 - (lags - 0.3) ** 2
    best = int(np.argmax(values))
    assert lags[best] + subframe_peak(values, best) == pytest.approx(0.3)
    assert subframe_peak(values, 0) == 0.0  # at an end: no shape to read


def test_subframe_offset_of_a_fractional_shift():
    # A smooth curve shifted by 3.4 frames: the sub-frame estimate is within 0.15 frame.
    t = np.arange(300)
    s = np.exp(-0.5 * ((t - 150) / 3.0) ** 2) + 0.5 * np.exp(-0.5 * ((t - 180) / 2.5) ** 2)
    s_b = np.exp(-0.5 * ((t - 153.4) / 3.0) ** 2) + 0.5 * np.exp(-0.5 * ((t - 183.4) / 2.5) ** 2)
    corr = correlate(t[140:190] * T, s[140:190], t * T, s_b, T, 49)
    assert corr.offset_frames == 3
    assert corr.offset_subframe == pytest.approx(3.4, abs=0.15)


@pytest.mark.parametrize("values, expected", [
    ([0, 1, 0, 0.5, 0], 1.0),          # the highest peak twice the second: 1
    ([0, 2, 0, 2, 0], 0.0),            # two equal peaks: 0
    ([0, 3, 1, 1, 1, 0], math.inf),    # one peak (a plateau is no peak without a lower neighbour on both sides)
    ([1, 0, 0.25, 0, 0.5], 1.0),       # ends count as peaks: 1 / 0.5 − 1
    ([0, 0, 0, 0], 0.0),               # no peak at all
    ([0, 4, 4, 0, 1, 0], 3.0),         # a plateau of equal maxima is one peak
])
def test_certainty_on_hand_made_peaks(values, expected):
    assert certainty(np.array(values, float)) == pytest.approx(expected)


def test_peaks_are_local_maxima_only():
    assert list(peaks(np.array([0, 1, 0, 3, 3, 2, 5]))) == [1, 3, 6]
    assert list(peaks(np.array([2, 2, 2]))) == []


def test_drift_fit_ignores_wrong_offsets():
    rng = np.random.default_rng(5)
    t = np.linspace(0, 20_000, 30)
    theta = 0.120 + 10e-6 * t + rng.normal(0, 0.002, t.size)
    theta[[3, 11, 17, 25]] += [0.4, -0.8, 1.2, 0.9]  # four events matched to a wrong peak
    fit = fit_drift(t, theta, inlier_floor=0.02)
    assert fit.drift_ppm == pytest.approx(10.0, abs=1.0)
    assert fit.offset_at(0.0) == pytest.approx(0.120, abs=0.005)
    assert not fit.inliers[[3, 11, 17, 25]].any()
    assert fit.inliers.sum() == 26
    with pytest.raises(ValueError):
        fit_drift(np.array([1.0]), np.array([0.0]))


def test_offset_of_curves_per_event_and_combined():
    rng = np.random.default_rng(6)
    s_a = spiky_curve(500, rng)
    s_b = np.concatenate([rng.exponential(0.01, 9), s_a])[:500]  # B lags by 9 frames
    result = offset_of_curves(s_a, s_b, T)
    assert result.combined.offset_frames == 9
    assert len(result.events) >= 3
    assert all(e.correlation.offset_frames == 9 for e in result.events)
    # Over 20 s the drift is below the offsets' resolution; the fit still gives the offset.
    assert result.drift is not None and result.drift.offset_at(10.0) == pytest.approx(9 * T, abs=T / 2)
