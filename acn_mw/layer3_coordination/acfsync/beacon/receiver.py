"""The beacon receiver of ACFSync mode 1 (thesis §5.3.3, Alg. 9): camera frames in, clock fixes out.

Sans-IO: the node (or a video decoder, or the simulator) calls ``feed(now, frame)`` for every
camera frame, with ``now`` the local-clock time at which the frame was stamped, and gets the
beacon frames that frame completed. Each :class:`BeaconFix` passed the RLL, CRC and range
checks; nothing else is ever returned, so the caller may set its clock from every fix::

    receiver = BeaconReceiver(BeaconReceiverConfig(reception_delay_s=0.14))
    for fix in receiver.feed(clock.now(), frame):
        clock.adjust(fix.offset_s)

With the dynamic mask the receiver keeps the last ``replay_frames`` grey frames; when the mask
changes (the beacon was just found, or moved) σ(t) of those frames is measured again under the
new mask, so a beacon frame that started before the beacon was found can still be decoded.
Frames that are not images, change size, or come with a non-finite ``now`` are counted in
``bad_frames``, logged once and dropped.
"""

from __future__ import annotations

import logging
import math
import cv2
import numpy as np

from acn_mw.config.acfsync import BeaconReceiverConfig
from acn_mw.layer3_coordination.acfsync.beacon.mask import DynamicMask, FixedMask, FrameRing, Region
from acn_mw.layer3_coordination.acfsync.beacon.signal import BeaconFix, SignalDecoder

log = logging.getLogger(__name__)

__all__ = ["BeaconFix", "BeaconReceiver", "BeaconReceiverConfig"]


class BeaconReceiver:
    """Finds the beacon, measures σ(t) and decodes time stamps from it.

    ``fixed_mask`` (a boolean image) overrides ``config.roi`` in fixed-mask mode.
    """

    def __init__(self, config: BeaconReceiverConfig | None = None, fixed_mask: np.ndarray | None = None,
                 log: logging.Logger | logging.LoggerAdapter = log):
        self.log = log
        self.config = config or BeaconReceiverConfig()
        cfg = self.config
        if cfg.mask == "fixed":
            if fixed_mask is not None:
                region = Region.from_mask(np.asarray(fixed_mask, bool))
            elif cfg.roi is not None:
                x, y, w, h = cfg.roi
                region = Region(y, x, np.ones((h, w), bool))
            else:
                raise ValueError("a fixed mask needs roi = [x, y, width, height] or a mask image")
            self.mask: DynamicMask | FixedMask = FixedMask(region)
        else:
            self.mask = DynamicMask(cfg)
        self.signal = SignalDecoder(cfg)
        self.frames = 0
        self.bad_frames = 0
        self.mask_changes = 0
        self._shape: tuple[int, int] | None = None
        self._last_now = -math.inf
        self._ring = FrameRing(cfg.replay_frames if cfg.mask == "dynamic" else 0)
        self._fixes: list[BeaconFix] = []

    @property
    def rejected(self) -> dict[str, int]:
        """Beacon frames refused so far, by reason: length, marker, rll, crc, range."""
        return dict(self.signal.rejected)

    @property
    def fixes(self) -> list[BeaconFix]:
        """Every fix returned so far."""
        return list(self._fixes)

    def feed(self, now: float, frame: np.ndarray) -> list[BeaconFix]:
        """One camera frame stamped ``now`` (local clock) → the beacon frames it completed."""
        gray = self._gray(now, frame)
        if gray is None:
            return []
        self.frames += 1
        t = now - self.config.reception_delay_s
        self._ring.append(gray)
        changed = self.mask.observe(gray, self._ring)
        if changed:
            self.mask_changes += 1
            self.signal.push(t, None)
            region = self.mask.region
            fixes = self.signal.remeasure(
                [None] * len(self._ring) if region is None else self._ring.sigmas(region).tolist())
        else:
            fixes = self.signal.push(t, self.mask.sigma(gray))
        self._fixes.extend(fixes)
        return fixes

    def _gray(self, now: float, frame: np.ndarray) -> np.ndarray | None:
        problem = None
        if not isinstance(frame, np.ndarray) or frame.dtype != np.uint8 or frame.ndim not in (2, 3):
            problem = "not an 8-bit image"
        elif frame.ndim == 3 and frame.shape[2] not in (1, 3, 4):
            problem = f"{frame.shape[2]} channels"
        elif not math.isfinite(now) or now <= self._last_now:
            problem = f"time {now} is not after the previous frame's {self._last_now}"
        elif self._shape is not None and frame.shape[:2] != self._shape:
            problem = f"size {frame.shape[1]}x{frame.shape[0]} differs from the first frame's"
        if problem:
            if not self.bad_frames:
                self.log.warning("beacon receiver: dropping a frame: %s (further ones counted in bad_frames)", problem)
            self.bad_frames += 1
            return None
        self._last_now = now
        self._shape = frame.shape[:2]
        if frame.ndim == 2:
            return frame
        if frame.shape[2] == 1:
            return frame[:, :, 0]
        code = cv2.COLOR_BGR2GRAY if frame.shape[2] == 3 else cv2.COLOR_BGRA2GRAY
        return cv2.cvtColor(frame, code)
