"""The pose manager (thesis §4.2.4, Fig. 4.4; Alg. 3 l. 10–17): the best pose for a target.

For every candidate point p_j of the actuation range the camera would arrive at
t_p = now + arrival(p_j); the target's position at t_p is predicted linearly (Alg. 3 l. 12)
and the imaging quality Q(p_j, p_tr) of Eq. 5.4 evaluated — the heat map of Fig. 4.4. The
best point whose predicted target position lies in A_r is the target's pose.

Exact pruning, so the heat map need not be computed where it cannot matter: Q > q_min needs
(d, β) inside the ellipse c1·d² + c2·β² > ln q_min, so the camera must stand ahead of the
target within a lateral distance L = max_d d·sin β_max(d) of its predicted path (about 1.05 m
for the defaults). Points outside that corridor are skipped; the result is the same as
evaluating all points, for every pose the scheduler could accept.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from acn_mw.layer2_positioning.geometry import bearing_deg, view_angle_deg
from acn_mw.layer2_positioning.mapping_engine import MappingEngine
from acn_mw.layer0_sensing.motion import pan_time


def corridor_half_width(c1: float, c2: float, q_min: float) -> float:
    """Largest sideways offset of a camera from a target's path that can still give Q > q_min."""
    log_q = math.log(q_min)
    d_lim = math.sqrt(log_q / c1)
    d = np.linspace(0.0, d_lim, 4001)
    beta = np.sqrt(np.maximum((log_q - c1 * d * d) / c2, 0.0))
    return float(np.max(d * np.sin(np.radians(np.minimum(beta, 90.0))))) * 1.001 + 1e-6


@dataclass(frozen=True, slots=True)
class PoseChoice:
    """The best pose found for one target."""

    target_index: int
    quality: float
    x: float
    y: float
    orientation_deg: float
    capture_time: float


class PoseManager:
    def __init__(self, c1: float, c2: float, q_min: float, pan_rate: float):
        self.c1, self.c2, self.q_min, self.pan_rate = c1, c2, q_min, pan_rate
        self.corridor = corridor_half_width(c1, c2, q_min)

    def best_poses(self, now: float, camera: tuple[float, float, float, float, float], mapping: MappingEngine,
                   tx: np.ndarray, ty: np.ndarray, tvx: np.ndarray, tvy: np.ndarray) -> list[PoseChoice]:
        """Best pose per target with Q > q_min, targets given by their position at ``now``.

        ``camera``: (x, y, vx, vy, orientation) of the camera now; ``mapping``: its candidate
        points and drive model; ``tx, ty, tvx, tvy``: targets' predicted positions at ``now``
        and velocities (m/s).
        """
        (cx, cy), radius = mapping.center, mapping.actuation_radius
        speed = np.hypot(tvx, tvy)
        moving = speed > 0
        ux = np.where(moving, tvx / np.where(moving, speed, 1.0), 0.0)
        uy = np.where(moving, tvy / np.where(moving, speed, 1.0), 0.0)
        # A target whose path misses A_r, or has left it behind, has no pose: skip it early.
        to_cx, to_cy = cx - tx, cy - ty
        passes = moving & (np.abs(ux * to_cy - uy * to_cx) <= radius) & (ux * to_cx + uy * to_cy >= -radius)
        keep = np.flatnonzero(passes)
        if keep.size == 0:
            return []
        px, py = mapping.px, mapping.py
        rel_x = px[None, :] - tx[keep, None]
        rel_y = py[None, :] - ty[keep, None]
        along = ux[keep, None] * rel_x + uy[keep, None] * rel_y
        lateral = np.abs(ux[keep, None] * rel_y - uy[keep, None] * rel_x)
        ti, pj = np.nonzero((lateral <= self.corridor) & (along >= 0.0))
        if ti.size == 0:
            return []
        ti = keep[ti]
        drive = mapping.drive_times(camera[0], camera[1], camera[2], camera[3], pj)
        orientation_deg = camera[4]
        cam_x, cam_y = px[pj], py[pj]
        t_cap = drive
        vx, vy = tvx[ti], tvy[ti]
        # The head must also have turned to face the target (one refinement: the turn is short).
        for _ in range(2):
            fx, fy = tx[ti] + vx * t_cap, ty[ti] + vy * t_cap
            facing = bearing_deg(cam_x, cam_y, fx, fy)
            t_cap = np.maximum(drive, pan_time(orientation_deg, facing, self.pan_rate))
        fx, fy = tx[ti] + vx * t_cap, ty[ti] + vy * t_cap
        d2 = (fx - cam_x) ** 2 + (fy - cam_y) ** 2
        beta = view_angle_deg(fx, fy, vx, vy, cam_x, cam_y)
        q = np.exp(self.c1 * d2 + self.c2 * beta * beta)
        in_range = (fx - cx) ** 2 + (fy - cy) ** 2 <= radius**2
        ok = in_range & (q > self.q_min)
        if not ok.any():
            return []
        ti, q, cam_x, cam_y, t_cap = ti[ok], q[ok], cam_x[ok], cam_y[ok], t_cap[ok]
        facing = bearing_deg(cam_x, cam_y, fx[ok], fy[ok])
        # Highest quality per target (ties: the earliest capture).
        order = np.lexsort((t_cap, -q, ti))
        first = order[np.r_[True, ti[order][1:] != ti[order][:-1]]]
        return [
            PoseChoice(int(ti[k]), float(q[k]), float(cam_x[k]), float(cam_y[k]), float(facing[k]),
                       now + float(t_cap[k]))
            for k in first
        ]
