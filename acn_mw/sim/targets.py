"""Targets of interest crossing the surveillance area (thesis §6.2.1, Fig. 6.1; DESIGN.md §7).

ToIs arrive as a Poisson process of rate r, enter on a random side at a random point of an
entry band (the whole side, or ``spread`` metres centred on it, §6.2.6), and cross it
perpendicular to that side: on a straight line, or on a parabola that bends sideways by up to
``parabola_bend``·A at the far side. They walk at constant speed along their path and become
salient at a uniformly random point of it. All targets of a run are drawn up front, so
positions at any instant are a vectorised function of time — the world is authoritative and
cheap to query.

Parabolic paths, in the frame of the entry side (u across the area, w along the side):
w(u) = w0 + b·(u/A)². Constant speed needs the arc length S(u) = ½[u·√(1+k²u²) + asinh(k·u)/k]
with k = 2b/A², inverted by Newton's method.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from acn_mw.config.scenario import ScenarioConfig

# Entry sides: (origin of u, unit vector of u, unit vector of w) in area coordinates.
_SIDES = np.array([
    # west edge, walking +x (w along +y)
    [0.0, 0.0, 1.0, 0.0, 0.0, 1.0],
    # east edge, walking −x
    [1.0, 0.0, -1.0, 0.0, 0.0, 1.0],
    # south edge, walking +y (w along +x)
    [0.0, 0.0, 0.0, 1.0, 1.0, 0.0],
    # north edge, walking −y
    [0.0, 1.0, 0.0, -1.0, 1.0, 0.0],
])


def _arc_length(u: np.ndarray, k: np.ndarray) -> np.ndarray:
    ku = k * u
    small = np.abs(k) < 1e-12
    safe_k = np.where(small, 1.0, k)
    full = 0.5 * (u * np.sqrt(1 + ku * ku) + np.arcsinh(ku) / safe_k)
    return np.where(small, u, full)


def _u_at_arc_length(s: np.ndarray, k: np.ndarray) -> np.ndarray:
    u = s.copy()
    for _ in range(8):
        u -= (_arc_length(u, k) - s) / np.sqrt(1 + (k * u) ** 2)
    return u


@dataclass
class TargetPopulation:
    """Every ToI of a run, as arrays indexed by target id."""

    area: float
    speed: np.ndarray
    start: np.ndarray  # entry time, s
    exit: np.ndarray  # time it leaves the area, s
    salient: np.ndarray  # time it becomes salient, s
    side: np.ndarray  # index into _SIDES
    w0: np.ndarray  # entry coordinate along the side, m
    k: np.ndarray  # parabola curvature parameter (0: straight)
    b: np.ndarray  # sideways bend at u = A, m

    @classmethod
    def generate(cls, scenario: ScenarioConfig, rng: np.random.Generator) -> "TargetPopulation":
        A = scenario.area_m
        expected = scenario.rate * scenario.duration_s
        count = int(rng.poisson(expected)) if expected > 0 else 0
        start = np.sort(rng.uniform(0.0, scenario.duration_s, count))
        side = rng.integers(0, 4, count)
        spread = scenario.spread_m if scenario.spread_m is not None else A
        w0 = A / 2 + rng.uniform(-spread / 2, spread / 2, count)
        if scenario.trajectory == "parabolic":
            b = rng.uniform(-1.0, 1.0, count) * scenario.parabola_bend * A
        else:
            b = np.zeros(count)
        k = 2 * b / (A * A)
        speed = np.full(count, scenario.target_speed_m_s)
        # Where the path leaves the area: the far side (u = A), or a lateral side first.
        with np.errstate(divide="ignore", invalid="ignore"):
            limit = np.where(b > 0, A - w0, w0)
            u_side = A * np.sqrt(np.where(b != 0, limit / np.abs(b), np.inf))
        u_exit = np.minimum(A, u_side)
        exit_ = start + _arc_length(u_exit, k) / speed
        salient = start + rng.uniform(0.0, 1.0, count) * (exit_ - start)
        return cls(A, speed, start, exit_, salient, side, w0, k, b)

    def __len__(self) -> int:
        return self.start.size

    def state(self, ids: np.ndarray, t: float | np.ndarray) -> tuple[np.ndarray, ...]:
        """True (x, y, vx, vy) of targets ``ids`` at time ``t``."""
        s = self.speed[ids] * (np.asarray(t) - self.start[ids])
        k = self.k[ids]
        u = _u_at_arc_length(s, k)
        A = self.area
        w = self.w0[ids] + self.b[ids] * (u / A) ** 2
        dw = 2 * self.b[ids] * u / (A * A)
        norm = np.sqrt(1 + dw * dw)
        sides = _SIDES[self.side[ids]]
        ox, oy, ux, uy, wx, wy = (sides[:, i] for i in range(6))
        x = ox * A + ux * u + wx * w
        y = oy * A + uy * u + wy * w
        v = self.speed[ids] / norm
        vx = v * (ux + wx * dw)
        vy = v * (uy + wy * dw)
        return x, y, vx, vy

    def active(self, t: float) -> np.ndarray:
        """Ids of the targets inside the area at ``t``."""
        lo = np.searchsorted(self.start, t, side="right")
        ids = np.arange(lo)
        return ids[self.exit[:lo] > t]

    def salient_active(self, t: float) -> np.ndarray:
        """Ids of targets inside the area and salient (ToIs perceivers report) at ``t``."""
        ids = self.active(t)
        return ids[self.salient[ids] <= t]
