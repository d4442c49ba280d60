"""The scenario of a simulated run and the world process (DESIGN.md §7, §8).

``ScenarioConfig`` holds every parameter of one evaluation run: the flags of ``acn sim`` /
``acn up`` (DESIGN.md §8) plus the camera, quality, timer, mapping and ENRA sections the
cameras run with. It is written whole into the report's ``scenario`` key. ``WorldConfig`` adds
what the ``acn world`` process needs to serve it over Zenoh and the actuator sockets.
"""

from __future__ import annotations

import re
from typing import Literal

from pydantic import Field, field_validator, model_validator

from acn_mw.config.base import Strict
from acn_mw.config.node import (
    NAME_PATTERN,
    CameraSection,
    DrofacnSection,
    EnraSection,
    MappingSection,
    QualitySection,
    TimersSection,
    ZenohSection,
)

GRID = re.compile(r"^\s*(\d+)\s*[xX×]\s*(\d+)\s*$")


def parse_grid(text: str | int) -> int:
    """``"10x10"`` → 10. Only square grids: the thesis's layout is n×n on an A×A area."""
    if isinstance(text, int):
        return text
    match = GRID.match(str(text))
    if not match:
        raise ValueError(f"grid {text!r} is not of the form NxN, e.g. 3x3")
    rows, cols = int(match.group(1)), int(match.group(2))
    if rows != cols:
        raise ValueError(f"grid {text!r} is not square: the layout is n×n (DESIGN.md §7)")
    return rows


class ClockScenario(Strict):
    """The cameras' clocks in a simulated run, and what their frames show (DESIGN.md §6, §3.1.3).

    Every camera's local clock starts ``offset`` off true time and runs ``drift`` fast, each drawn
    uniformly within ± the bounds from the seed; with ``views`` the cameras get frames and run
    the clock task, resynchronising by the same ACFSync cores as the daemon: ``beacon`` — an
    optical beacon in every camera's view (mode 1, §5.3.3); ``scene`` — every camera sees one
    scene of people walking, from its own side (mode 2 with its neighbours, §5.3.4). ``none``:
    no frames, no clock task (the thesis's DRofACN evaluation)."""

    offset_max_s: float = Field(0.0, ge=0, le=3600, description="bound of each camera's initial clock offset, s")
    drift_max_ppm: float = Field(0.0, ge=0, le=1000, description="bound of each camera's clock drift ρ, ppm")
    views: Literal["none", "beacon", "scene"] = Field("none", description="the cameras' frames: none, an optical "
                                                      "beacon in every view, or one shared scene of people")
    fps: float = Field(25.0, gt=0, le=100, description="frame rate of the cameras' views (§3.1.3)")
    width: int = Field(352, ge=32, le=1408, description="width of the rendered views, px (CIF, 352: the size ACFSync's "
                       "defaults are for; at QCIF a blinking beacon loses enough feature points to read as Moving)")


class ScenarioConfig(Strict):
    """One evaluation scenario; defaults are the thesis's headline (§6.2.2)."""

    grid: int = Field(10, ge=1, le=100, description="n of the n×n camera grid (written NxN on the command line)")
    area_m: float = Field(250.0, gt=0, le=1e5, description="side A of the square surveillance area, m")
    rate: float = Field(15.0, ge=0, le=1000, description="ToI arrival rate r, ToIs/s (Poisson)")
    duration_s: float = Field(800.0, gt=0, le=86400, description="whole simulated span, warm-up included, s")
    warmup_s: float = Field(200.0, ge=0, le=86400, description="initial span not counted, s")
    seed: int = Field(1, ge=0, le=2**63 - 1, description="seed of every random draw of the run")
    policy: Literal["drofacn", "ptz", "nocoord", "oracle"] = Field(
        "drofacn", description="drofacn; ptz: cameras fixed at their center, pan only; nocoord: no TIMs; "
                               "oracle: a clairvoyant centralized planner (sim only; an achievable bound)"
    )
    target_speed_m_s: float = Field(1.5, gt=0, le=100, description="ToI speed, m/s")
    camera_speed_m_s: float = Field(5.0, gt=0, le=100, description="camera v_max, m/s")
    camera_acceleration_m_s2: float = Field(2.5, gt=0, le=100, description="camera acceleration, m/s²")
    pan_rate_deg_s: float = Field(90.0, gt=0, le=3600, description="pan speed of a ptz head, °/s")
    trajectory: Literal["straight", "parabolic"] = Field("straight", description="shape of the ToIs' paths")
    parabola_bend: float = Field(
        0.5, ge=0, le=2, description="parabolic paths: largest sideways offset at the far side, in units of A"
    )
    spread_m: float | None = Field(
        None, gt=0, description="width of the entry band centred on each side, m (None: the whole side)"
    )
    sensing_factor: float = Field(2.0, gt=0, le=100, description="perceiver sensing radius in units of a_r")
    loc_error_m: float = Field(0.0, ge=0, le=1000, description="perceiver localization error h, m (uniform disc)")
    perceiver_rate_hz: float = Field(1.0, gt=0, le=100, description="target requests per second f_p")
    loss_c2c: float = Field(0.0, ge=0, le=1, description="camera-to-camera loss probability, per receiver")
    loss_perceiver: float = Field(0.0, ge=0, le=1, description="perceiver-to-camera loss probability, per receiver")
    latency_min_s: float = Field(0.002, ge=0, le=10, description="δ_lat lower bound, s")
    latency_max_s: float = Field(0.020, ge=0, le=10, description="δ_lat upper bound, s")
    transmission_factor: float = Field(3.0, ge=2, le=100, description="transmission range in units of a_r (§3.1: ≥ 2)")
    camera: CameraSection = Field(default_factory=CameraSection)
    quality: QualitySection = Field(default_factory=QualitySection)
    timers: TimersSection = Field(default_factory=TimersSection)
    mapping: MappingSection = Field(default_factory=MappingSection)
    drofacn: DrofacnSection = Field(default_factory=DrofacnSection)
    enra: EnraSection = Field(default_factory=EnraSection)
    clocks: ClockScenario = Field(default_factory=ClockScenario)

    @field_validator("grid", mode="before")
    @classmethod
    def _grid(cls, value):
        return parse_grid(value) if isinstance(value, str) else value

    @model_validator(mode="after")
    def _consistent(self) -> "ScenarioConfig":
        if self.warmup_s >= self.duration_s:
            raise ValueError(f"warmup_s ({self.warmup_s}) must be shorter than duration_s ({self.duration_s})")
        if self.latency_min_s > self.latency_max_s:
            raise ValueError(f"latency_min_s ({self.latency_min_s}) exceeds latency_max_s ({self.latency_max_s})")
        if self.spread_m is not None and self.spread_m > self.area_m:
            raise ValueError(f"spread_m ({self.spread_m}) exceeds area_m ({self.area_m})")
        if self.quality.zoom_max > 1.0 and self.policy != "ptz":
            raise ValueError(f"quality.zoom_max = {self.quality.zoom_max:g}: only a pan/tilt head zooms "
                             f"(policy ptz); the policy {self.policy!r} moves mobile cameras")
        return self

    @property
    def actuation_radius_m(self) -> float:
        """a_r = A/(2n) (thesis §6.2.1)."""
        return self.area_m / (2 * self.grid)

    @property
    def cameras(self) -> int:
        return self.grid * self.grid


LOCAL_DEFAULTS = {"grid": 3, "area_m": 75.0, "duration_s": 90.0, "warmup_s": 20.0, "rate": 0.5}
"""A network on one machine (``acn up``, ``acn config grid``): a 75 m square keeps the thesis's
camera density (a_r = 12.5 m as on 10×10 over 250 m), and ToIs cross it in 50 s, so counted
targets leave before a 90 s run ends."""


class ActuatorBinding(Strict):
    """Where the world serves one camera's simulated drive."""

    camera_id: int = Field(ge=0, le=0xFFFFFFFE, description="camera id")
    address: str = Field(min_length=1, description="HOST:PORT or Unix socket path to listen on")


class WorldSection(Strict):
    """The ``acn world`` process: its Zenoh session, actuator sockets and report."""

    network: str = Field("acn", pattern=NAME_PATTERN, description="network name, the <net> of the keys")
    zenoh: ZenohSection = Field(default_factory=ZenohSection)
    actuators: list[ActuatorBinding] = Field(default_factory=list, description="one per camera")
    report: str | None = Field(None, description="write the JSON report here at the end")
    clock_offset_s: float = Field(0.0, ge=-86400, le=86400, description="offset of the perceivers' clock, s")


class WorldConfig(Strict):
    """``world.toml``: the scenario and how the world process serves it."""

    world: WorldSection = Field(default_factory=WorldSection)
    scenario: ScenarioConfig = Field(default_factory=ScenarioConfig)
