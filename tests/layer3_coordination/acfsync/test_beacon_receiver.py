"""The beacon receiver on rendered frames: encode → render → decode, bad input, corrupted frames."""

import math

import cv2
import numpy as np
import pytest
from pydantic import ValidationError

from acn_mw.layer3_coordination.acfsync.beacon.code import (
    MARKER,
    crc8,
    data_bits,
    format_hhmmss,
    nrzi,
    rll_encode,
)
from acn_mw.layer3_coordination.acfsync.beacon.mask import FrameRing, Region
from acn_mw.layer3_coordination.acfsync.beacon.receiver import BeaconReceiver, BeaconReceiverConfig
from acn_mw.layer3_coordination.acfsync.beacon.signal import SignalDecoder
from acn_mw.sim.beacon_video import BeaconRenderer, BeaconScene, transmitted_frames

NOON = 43_200


_last_video: dict = {}


def rendered(scene: BeaconScene, seconds: float, seed: int, start: float):
    """The renderer and its frames (read-only). The last video is kept: the dynamic- and the
    fixed-mask test of a scene, run one after the other, decode the same frames, and rendering
    is ~85 % of a run's CPU."""
    key = (scene.model_dump_json(), seconds, seed, start)
    if key not in _last_video:
        _last_video.clear()
        renderer = BeaconRenderer(scene, start, int(seconds * scene.fps), np.random.default_rng(seed))
        frames = [renderer.frame(j) for j in range(renderer.frames)]
        for frame in frames:
            frame.flags.writeable = False
        _last_video[key] = renderer, frames
    return _last_video[key]


def run_video(scene: BeaconScene, seconds: float, mask: str = "dynamic", seed: int = 3, start: float = NOON,
              delay: float = 0.0):
    renderer, frames = rendered(scene, seconds, seed, start)
    config = BeaconReceiverConfig(mask=mask, roi=renderer.led_roi if mask == "fixed" else None,
                                  reception_delay_s=delay)
    receiver = BeaconReceiver(config)
    for j, frame in enumerate(frames):
        receiver.feed(j / scene.fps + delay, frame)
    return renderer, receiver


def check_all_decoded(renderer, receiver):
    wholly_seen = [int(s) % 86_400 for s in transmitted_frames(renderer)]
    shown = renderer.frame_start_times()  # also those seen in part: decoded or not, never wrong
    got = {fix.seconds: fix for fix in receiver.fixes}
    assert len(got) == len(receiver.fixes)
    assert set(wholly_seen) <= set(got) <= {int(s) % 86_400 for s in shown}, (receiver.rejected, sorted(got))
    period = renderer.period
    for seconds, fix in got.items():
        true_start = next(s for s in shown if int(s) % 86_400 == seconds)
        # the camera's local clock reads j/fps at frame j's exposure start
        local_true = (true_start - renderer.exposure_start(0))
        error = fix.local_start - local_true
        assert abs(error) < 0.5 * period, (seconds, error)
        assert fix.frame == round(local_true / period)
        assert math.isclose(fix.offset_s % 86_400, (seconds - local_true) % 86_400, abs_tol=0.5 * period)


@pytest.mark.parametrize("mask", ["dynamic", "fixed"])
@pytest.mark.parametrize("scene", [
    BeaconScene(),
    BeaconScene(noise=4.0, jpeg_quality=60, clutter=0.5, area_px=40),
    BeaconScene(fps=25 * 1.0377, phase_s=0.013, jpeg_quality=70),  # Fig. 5.10's rate mismatch
    BeaconScene(fps=25 * 0.97, phase_s=0.41, noise=3.0, area_px=25),
    BeaconScene(fps=30.0, phase_s=1.3, intensity=0.3, jpeg_quality=80),
], ids=["clean", "noisy-jpeg-clutter", "rate-1.0377", "rate-0.97-small", "30fps-dim"])
def test_round_trip(scene, mask):
    renderer, receiver = run_video(scene, 6.5, mask)
    check_all_decoded(renderer, receiver)
    assert receiver.bad_frames == 0


@pytest.mark.parametrize("mask", ["dynamic", "fixed"])
@pytest.mark.parametrize("scene", [
    BeaconScene(gain=4.0, intensity=0.4, fps=25 * 1.0001, phase_s=0.021, jpeg_quality=75, noise=3.0),
    BeaconScene(gain=4.0, intensity=1.0, fps=25 * 1.0001, phase_s=0.009, jpeg_quality=75, noise=3.0),
    BeaconScene(gain=4.0, intensity=1.0, fps=25 * 1.0001, phase_s=0.033, clutter=0.3),
], ids=["gain4-0.4", "gain4-1.0", "gain4-1.0-late-phase-clutter"])
def test_round_trip_over_exposed(scene, mask):
    """Saturation: a partly lit sample reads fully lit, so high runs read up to a cycle long —
    every frame here is refused or missed by the plain reading. At the camera's own rate
    (100 ppm off the beacon's) the bias is the same for every run; fitted, it recovers them."""
    renderer, receiver = run_video(scene, 6.5, mask)
    wholly_seen = {int(s) % 86_400 for s in transmitted_frames(renderer)}
    got = {fix.seconds: fix for fix in receiver.fixes}
    assert wholly_seen <= set(got) <= {int(s) % 86_400 for s in renderer.frame_start_times()}, receiver.rejected
    for seconds, fix in got.items():
        true_start = next(s for s in renderer.frame_start_times() if int(s) % 86_400 == seconds)
        error = fix.local_start - (true_start - renderer.exposure_start(0))
        # Where in a saturated sample the edge lies is lost; half the bias per edge keeps the
        # start within half a frame.
        assert abs(error) < 0.5 * renderer.period, (seconds, error)


def test_over_exposure_with_a_sliding_phase_is_refused_not_misread():
    """At 1.0377 camera frames per cycle the saturation bias differs from run to run: lengths
    are ambiguous by a cycle. Frames are then lost (as the thesis's Fig. 6.23 loses them),
    but none is decoded to a wrong time."""
    scene = BeaconScene(gain=4.0, intensity=0.7, fps=25 * 1.0377, phase_s=0.013)
    renderer, receiver = run_video(scene, 20.0, "fixed")
    assert {f.seconds for f in receiver.fixes} <= {int(s) % 86_400 for s in renderer.frame_start_times()}


@pytest.mark.parametrize("rate, fps, exposure", [
    (1.05, 25.0, 0.25), (1.038, 25.0, 0.5), (1.03, 25.0, 0.25), (1.0, 30.0, 0.25),
], ids=["1.05-exposure-quarter", "1.038-exposure-half", "1.03-exposure-quarter", "30fps-exposure-quarter"])
def test_off_rate_camera_with_a_short_exposure(rate, fps, exposure):
    """A camera off the beacon's rate with an exposure shorter than its frame period (issue 16):
    a run of L cycles covers L·spc ± 1 samples, and the plain reading lost 30 … 100 % of the
    frames at 1.03 … 1.05. The lattice reading decodes them; none may be wrong. The frames are
    stamped at the camera's nominal rate (a video file's), not its true one."""
    true_fps = fps * rate
    scene = BeaconScene(fps=true_fps, phase_s=0.017, exposure_s=exposure / true_fps, clutter=0.5,
                        jpeg_quality=75, noise=3.0)
    renderer = BeaconRenderer(scene, NOON, int(20 * true_fps), np.random.default_rng(11))
    receiver = BeaconReceiver()
    for j in range(renderer.frames):
        receiver.feed(j / fps, renderer.frame(j))
    sent = {int(s) % 86_400 for s in transmitted_frames(renderer)}
    got = [fix.seconds for fix in receiver.fixes]
    assert set(got) <= {int(s) % 86_400 for s in renderer.frame_start_times()}  # none wrong
    assert len(sent & set(got)) >= len(sent) - 1, (sorted(sent - set(got)), receiver.rejected)


def test_round_trip_over_midnight_and_bgr_frames():
    scene = BeaconScene(noise=2.0)
    renderer = BeaconRenderer(scene, 86_394, 250, np.random.default_rng(5))
    receiver = BeaconReceiver()
    for j in range(renderer.frames):
        gray = renderer.frame(j)
        receiver.feed(1000.0 + j / 25, np.dstack([gray, gray, gray]))
    assert [format_hhmmss(f.seconds) for f in receiver.fixes] == ["23:59:54", "23:59:56", "23:59:58", "00:00:00",
                                                                  "00:00:02"]
    offsets = [f.offset_s for f in receiver.fixes]
    assert max(offsets) - min(offsets) < 0.02  # continuous across midnight


def test_reception_delay_is_subtracted():
    renderer, receiver = run_video(BeaconScene(), 5.0, "fixed", delay=0.14)
    check_all_decoded(renderer, receiver)


def test_dynamic_mask_finds_the_led():
    renderer, receiver = run_video(BeaconScene(area_px=60, clutter=0.5), 3.0)
    region = receiver.mask.region
    found = np.zeros(renderer.led_mask.shape, bool)
    found[region.y0:region.y1, region.x0:region.x1] = region.inside
    near_led = cv2.dilate(renderer.led_mask.astype(np.uint8), np.ones((5, 5), np.uint8)).astype(bool)
    assert (found & near_led).sum() >= 0.95 * found.sum()  # nothing far from the LED (clutter, noise)
    assert (found & renderer.led_mask).sum() >= 0.8 * renderer.led_mask.sum()  # most of the LED


def test_no_beacon_no_fix():
    scene = BeaconScene(intensity=0.0, clutter=1.0, noise=3.0)
    _, receiver = run_video(scene, 6.0)
    assert receiver.fixes == []


def test_bad_frames_are_counted_and_dropped(caplog):
    receiver = BeaconReceiver()
    frame = np.zeros((288, 352), np.uint8)
    assert receiver.feed(0.0, frame) == []
    assert receiver.feed(0.04, np.zeros((288, 352), np.float32)) == []  # not 8-bit
    assert receiver.feed(0.08, np.zeros((100, 100), np.uint8)) == []  # other size
    assert receiver.feed(-0.5, frame) == []  # time going back
    assert receiver.feed(float("nan"), frame) == []
    assert receiver.feed(0.12, np.zeros((288, 352, 2), np.uint8)) == []
    assert receiver.bad_frames == 5 and receiver.frames == 1
    assert sum("dropping a frame" in r.message for r in caplog.records) == 1  # logged once


def test_fixed_mask_needs_a_region():
    with pytest.raises(ValueError, match="roi"):
        BeaconReceiver(BeaconReceiverConfig(mask="fixed"))
    with pytest.raises(ValidationError):
        BeaconReceiverConfig(reference_window=25, typo=1)
    with pytest.raises(ValidationError):
        BeaconReceiverConfig(roi=(0, 0, 0, 5))
    mask = np.zeros((50, 60), bool)
    mask[10:14, 20:25] = True
    receiver = BeaconReceiver(BeaconReceiverConfig(mask="fixed"), fixed_mask=mask)
    assert receiver.mask.region.area == 20


# --- corrupted frames never set the clock -----------------------------------------------

def sigma_of_levels(levels, spc=1.0, phase=0.3, low=40.0, high=200.0, noise=1.0, seed=0):
    """An ideal camera: σ of each sample is the lit fraction of its exposure (Eq. 5.6)."""
    rng = np.random.default_rng(seed)
    lit = np.concatenate([[0.0], np.cumsum(levels, dtype=float)])
    n = int((levels.size - 2) * spc)
    a = (np.arange(n) + phase) / spc
    b = a + 1 / spc

    def cum(c):
        whole = np.floor(c).astype(int)
        return lit[whole] + (c - whole) * levels[np.minimum(whole, levels.size - 1)]

    frac = (cum(b) - cum(a)) * spc
    return low + (high - low) * frac + noise * rng.standard_normal(n)


def decode_levels(levels, **kw):
    decoder = SignalDecoder(BeaconReceiverConfig())
    fixes = []
    for j, x in enumerate(sigma_of_levels(np.asarray(levels, np.uint8), **kw)):
        fixes += decoder.push(j / 25.0, x)
    return decoder, fixes


def frame_with(data):
    return MARKER + rll_encode(data)


def test_wrong_crc_and_out_of_range_are_refused():
    good = data_bits(1000)
    wrong_crc = good[:16] + f"{int(good[16:], 2) ^ 0x10:08b}"
    big = 60_000
    out_of_range = f"{big:016b}{crc8(big.to_bytes(2, 'big')):08b}"
    stream = frame_with(good) + frame_with(wrong_crc) + frame_with(out_of_range) + frame_with(data_bits(1003)) \
        + MARKER[:4]
    decoder, fixes = decode_levels(nrzi(stream))
    assert [f.timestamp for f in fixes] == [1000, 1003]
    assert decoder.rejected["crc"] == 1 and decoder.rejected["range"] == 1


def test_random_corruption_never_yields_a_wrong_time():
    rng = np.random.default_rng(11)
    sent = list(range(20_000, 20_040))
    stream = "".join(MARKER + rll_encode(data_bits(ts)) for ts in sent) + MARKER[:4]
    levels = np.asarray(nrzi(stream), np.uint8)
    corrupted = set()
    for k in range(len(sent)):
        if k % 2:  # flip the LED over a few random cycles of every other frame's data
            cycles = k * 50 + 14 + rng.choice(36, size=int(rng.integers(1, 4)), replace=False)
            levels[cycles] ^= 1
            corrupted.add(sent[k])
    decoder, fixes = decode_levels(levels, spc=1.0377, noise=2.0)
    decoded = [f.timestamp for f in fixes]
    assert set(decoded) <= set(sent) - corrupted  # nothing corrupted got through, nothing invented
    assert len(set(sent) - corrupted - set(decoded)) <= 2  # neighbours of a corrupted frame may go too
    assert sum(decoder.rejected.values()) >= len(corrupted) // 2


# --- what made frames and clock fixes go wrong ------------------------------------------

def frames_levels(first_ts, count):
    return np.asarray(nrzi("".join(frame_with(data_bits(first_ts + k)) for k in range(count)) + MARKER[:4]), np.uint8)


def test_a_passing_shift_of_the_dark_level_does_not_cost_the_frame():
    """Clutter passing the LED's partly covered edge adds to σ for ~15 samples; a long run under
    it must keep its length (window-wide levels read the 8-cycle run of 21614 as 7)."""
    levels = frames_levels(21_613, 4)
    x = sigma_of_levels(levels, phase=0.5)
    start = 50 + 20  # frame 21614: its 8-cycle run is cycles 23 … 30
    bump = np.interp(np.arange(x.size), [start - 3, start, start + 15, start + 18], [0, 1, 1, 0])
    x -= 0.13 * (200.0 - 40.0) * bump
    decoder = SignalDecoder(BeaconReceiverConfig())
    fixes = [f for j, v in enumerate(x) for f in decoder.push(j / 25.0, v)]
    assert [f.timestamp for f in fixes] == [21_614, 21_615, 21_616]  # the first starts with the stream
    assert not decoder.rejected


def late_stamps(n, rng, base=0.14, jitter=0.005, stall_p=0.03, stall=(0.05, 0.20)):
    """Frame stamps over a camera link: capture + delay; stalls hold up the frames behind them."""
    capture = np.arange(n) / 25.0
    delay = base + jitter * rng.standard_normal(n)
    stalls = rng.random(n) < stall_p
    delay[stalls] += rng.uniform(*stall, stalls.sum())
    return capture, np.maximum.accumulate(capture + delay)


def test_stalled_stamps_do_not_move_the_frame_start():
    """Delays are one-sided: the capture grid under the stamps, not their median, times the frame.

    A congested link (a stall on one frame in ten): timing each edge from its own stamps, with
    the period from the median stamp difference, was off by up to 80 ms.
    """
    rng = np.random.default_rng(1)
    levels = frames_levels(20_000, 30)
    x = sigma_of_levels(levels, spc=1.0, phase=0.3, noise=1.0)
    capture, stamps = late_stamps(x.size, rng, stall_p=0.1)
    decoder = SignalDecoder(BeaconReceiverConfig(reception_delay_s=0.14))
    fixes = [f for v, t in zip(x, stamps) for f in decoder.push(t - 0.14, v)]
    assert len(fixes) >= 28
    true_start = {20_000 + k: (k * 50 - 0.3) / 25.0 for k in range(30)}  # sample j is exposed from (j + 0.3)/25
    errors = np.array([f.local_start - true_start[f.timestamp] for f in fixes])
    assert np.all(np.abs(errors - np.median(errors)) < 0.006), np.round(errors * 1000, 1)
    assert abs(np.median(errors)) < 0.006  # a constant part of the jitter, taken up by the calibration


def test_frame_period_from_stalled_stamps():
    _, stamps = late_stamps(400, np.random.default_rng(1))
    decoder = SignalDecoder(BeaconReceiverConfig())
    for t in stamps:
        decoder.push(t, 100.0)
    assert decoder.frame_period() == pytest.approx(0.04, abs=3e-5)  # 50 cycles later: < 1.5 ms


def test_mask_kept_when_sampling_half_way_between_cycles():
    """At half a cycle's phase every edge is a half-lit sample; the mask must not come and go."""
    scene = BeaconScene(phase_s=0.021, area_px=30, clutter=0.3, noise=3.0, jpeg_quality=75, intensity=0.5)
    renderer, receiver = run_video(scene, 10.0, seed=1)
    check_all_decoded(renderer, receiver)
    assert receiver.mask_changes <= 3


def test_frame_ring_keeps_the_latest_frames_in_order():
    ring = FrameRing(4)
    region = Region(1, 2, np.ones((2, 3), bool))
    for k in range(6):
        ring.append(np.full((5, 6), k * 10, np.uint8))
    assert len(ring) == 4
    assert ring.sigmas(region).tolist() == [20.0, 30.0, 40.0, 50.0]
    assert ring.sigmas(region, last=2).tolist() == [40.0, 50.0]
    assert len(FrameRing(0)) == 0 and FrameRing(3).sigmas(region).size == 0
