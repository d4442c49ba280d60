"""The simulated plant's judgement of captures by ground truth (DESIGN.md §8).

(The plant's drives are :class:`~acn_mw.layer0_sensing.sim_drive.SimulatedDrive`.)

A capture succeeds when the target is in the camera's actual field of view (Eq. 3.1–3.3, the
view as deep as d_max of Eq. 4.1) and the *true* imaging quality — from the target's true
position and heading and the camera's actual pose at the capture instant — exceeds q_min.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from acn_mw.config.node import NodeConfig
from acn_mw.layer0_sensing.sim_drive import SimulatedDrive
from acn_mw.layer2_positioning.geometry import in_field_of_view, max_distance
from acn_mw.layer2_positioning.quality import quality_of_view
from acn_mw.sim.targets import TargetPopulation


@dataclass(frozen=True, slots=True)
class Judgement:
    target_id: int
    time: float
    quality: float
    success: bool


def judge_capture(camera: "CameraOptics", targets: TargetPopulation, target_id: int, t: float,
                  x: float, y: float, orientation_deg: float) -> Judgement:
    """Ground truth of one capture at ``t`` by a camera at (x, y) looking along the orientation."""
    if not 0 <= target_id < len(targets) or not targets.start[target_id] <= t < targets.exit[target_id]:
        return Judgement(target_id, t, 0.0, False)
    ids = np.array([target_id])
    tx, ty, tvx, tvy = (float(v[0]) for v in targets.state(ids, t))
    q = float(quality_of_view(x, y, tx, ty, tvx, tvy, camera.c1, camera.c2, camera.zoom))
    seen = bool(in_field_of_view(tx, ty, x, y, orientation_deg, camera.span_deg, camera.depth_m))
    return Judgement(target_id, t, q, seen and q > camera.q_min)


@dataclass(frozen=True, slots=True)
class CameraOptics:
    """What the judgement needs of a camera: its view and the quality function."""

    span_deg: float
    depth_m: float
    c1: float
    c2: float
    q_min: float
    zoom: tuple[float, float] | None = None
    """(hold_m, zoom_max) of a zoom head (its view reaches zoom_max times as deep), None: fixed optics."""

    @classmethod
    def of(cls, cfg: NodeConfig) -> "CameraOptics":
        depth = float(max_distance(cfg.camera.span_angle_deg, cfg.camera.image_width_px,
                                   cfg.camera.required_resolution_m)) * cfg.quality.zoom_max
        return cls(cfg.camera.span_angle_deg, depth, cfg.quality.c1, cfg.quality.c2, cfg.quality.q_min,
                   cfg.quality.zoom())


def drive_settings(cfg: NodeConfig) -> dict:
    """The plant drive's kinematics for the camera ``cfg`` describes, at its center of movement."""
    act = cfg.actuation
    return dict(kind=act.kind, x=act.center[0], y=act.center[1], v_max=act.v_max_m_s,
                accel=act.acceleration_m_s2, pan_rate=act.pan_rate_deg_s)


def simulated_drive(cfg: NodeConfig, now) -> SimulatedDrive:
    """The plant's drive of camera ``cfg``, on the clock ``now()``."""
    return SimulatedDrive(now, **drive_settings(cfg))
