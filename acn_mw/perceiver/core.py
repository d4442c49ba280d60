"""What a perceiver makes of its detections: ground positions, tracks, target requests (thesis §3.2).

A perceiver "reports every salient target within its sensing range" once per 1/f_p as a
target request TR = (ID, p, t_occ) (Eq. 3.6); on the wire that is the 30-byte TIM of
DESIGN.md §4 with camera id ``NO_CAMERA`` and observed = scheduled = 0. Here, per frame:

1. each detection's foot point (pixels) is mapped onto the ground by the homography, and
   its pixel uncertainty — a share of the box's width across and of its height along
   (``[tracker] foot_std_frac``) — is carried onto the ground through the homography's
   Jacobian, so a far person is located with the larger uncertainty he deserves;
   detections above the horizon are dropped (counted);
2. the multi-target tracker (layer 2) associates them with its tracks;
3. once per f_p period — measured on the frames' exposure times, so the requests describe
   the newest frame — every salient track (confirmed, and meeting ``[salience]``) becomes a
   TIM: position and velocity of its filter at that frame's exposure time, t_occ that time.

Target ids: the perceiver's id in the top 12 bits and the track's number in the low 20, so
the ids of different perceivers never collide. The first track number is derived from the
clock when the perceiver starts (tenths of a second since midnight, mod 2²⁰), so a
restarted perceiver does not hand out again the ids the cameras still remember.

Sans-IO: frames' times and detections in, TIMs out; the process around it is
:mod:`acn_mw.perceiver.process`.
"""

from __future__ import annotations

import math

import numpy as np

from acn_mw.config.perceiver import TRACK_ID_BITS, PerceiverConfig
from acn_mw.layer0_sensing.people import Detection
from acn_mw.layer1_comm.wire import NO_CAMERA, TIM, timestamp_ms, to_mm
from acn_mw.layer2_positioning.homography import GroundHomography
from acn_mw.layer2_positioning.tracker import MultiTargetTracker, Track, TrackerSettings

TRACK_MASK = (1 << TRACK_ID_BITS) - 1


def first_track_number(now: float) -> int:
    """The first track number of a perceiver started at local time ``now`` (s since midnight)."""
    return int(now * 10) & TRACK_MASK


def inside(polygon: np.ndarray, x: float, y: float) -> bool:
    """Even–odd rule: whether (x, y) lies in the polygon (K×2)."""
    xs, ys = polygon[:, 0], polygon[:, 1]
    xn, yn = np.roll(xs, -1), np.roll(ys, -1)
    crosses = (ys > y) != (yn > y)
    with np.errstate(divide="ignore", invalid="ignore"):
        at = xs + (y - ys) * (xn - xs) / (yn - ys)
    return bool(np.count_nonzero(crosses & (x < at)) % 2)


class PerceiverCore:
    """Detections per frame in, target requests once per f_p period out."""

    def __init__(self, cfg: PerceiverConfig, homography: GroundHomography, first_track: int = 1):
        t = cfg.tracker
        self.cfg = cfg
        self.homography = homography
        self.tracker = MultiTargetTracker(
            TrackerSettings(q=t.process_noise, speed_std=t.speed_std_m_s, gate=t.gate, confirm_hits=t.confirm_hits,
                            confirm_window=t.confirm_window, max_coast_s=t.max_coast_s),
            first_id=first_track)
        self.period = 1.0 / cfg.f_p_hz
        self.region = np.asarray(cfg.salience.region, dtype=float) if cfg.salience.region else None
        self.frame_time: float | None = None
        self.next_due: float | None = None
        self.frames = 0
        self.detections = 0
        self.off_ground = 0
        self.periods = 0
        self.published = 0
        self.salient_ids: set[int] = set()

    def target_id(self, track: Track) -> int:
        return (self.cfg.id << TRACK_ID_BITS) | (track.id & TRACK_MASK)

    def on_frame(self, t: float, detections: list[Detection]) -> None:
        """The detections of the frame exposed at local time ``t`` (s)."""
        self.frames += 1
        self.detections += len(detections)
        self.frame_time = t
        if self.next_due is None:
            self.next_due = t + self.period
        positions, covariances, kept = self._ground(detections)
        self.tracker.step(t, positions, covariances, kept)

    def _ground(self, detections: list[Detection]) -> tuple[np.ndarray, np.ndarray, list[Detection]]:
        if not detections:
            return np.zeros((0, 2)), np.zeros((0, 2, 2)), []
        feet = np.array([d.foot for d in detections])
        ground = self.homography.to_ground(feet)
        ok = np.isfinite(ground).all(axis=1)
        self.off_ground += int((~ok).sum())
        across, along = self.cfg.tracker.foot_std_frac
        floor = self.cfg.tracker.min_foot_std_px
        su = np.maximum([across * d.w for d in detections], floor)
        sv = np.maximum([along * d.h for d in detections], floor)
        pixel_cov = np.zeros((len(detections), 2, 2))
        pixel_cov[:, 0, 0], pixel_cov[:, 1, 1] = su**2, sv**2
        cov = self.homography.covariance_to_ground(feet[ok], pixel_cov[ok])
        return ground[ok], cov, [d for d, good in zip(detections, ok) if good]

    def salient(self, t: float) -> list[Track]:
        """The confirmed tracks that meet the ``[salience]`` rules at ``t``."""
        s = self.cfg.salience
        out = []
        for track in self.tracker.tracks:
            if not track.confirmed or t - track.born < s.min_age_s or t - track.last_seen > s.max_coast_s:
                continue
            x, p = track.filter.predict(t)
            if math.hypot(x[2], x[3]) < s.min_speed_m_s:
                continue
            if math.sqrt(max(np.linalg.eigvalsh(p[:2, :2]))) > s.max_position_std_m:
                continue
            if self.region is not None and not inside(self.region, x[0], x[1]):
                continue
            out.append(track)
        return out

    def requests(self) -> list[TIM]:
        """The TIMs due after the latest frame: one per salient track once per period, else []."""
        t = self.frame_time
        if t is None or self.next_due is None or t < self.next_due:
            return []
        self.periods += 1
        self.next_due += self.period * max(1, math.floor((t - self.next_due) / self.period) + 1)
        out = []
        for track in self.salient(t):
            x, _ = track.filter.predict(t)
            target = self.target_id(track)
            out.append(TIM(target, NO_CAMERA, to_mm(x[0], "x"), to_mm(x[1], "y"), to_mm(x[2], "vx"),
                           to_mm(x[3], "vy"), timestamp_ms(t), 0, 0))
            self.salient_ids.add(target)
        self.published += len(out)
        return out
