"""Configuration of one camera daemon, ``acn-node --config camN.toml`` (DESIGN.md §7, §10).

Units are the human ones (m, s, degrees); the wire converts to mm and centidegrees.
Defaults are the thesis's (DESIGN.md §7); the grid generator fills in per-camera values.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from typing import Literal

from pydantic import Field, field_validator, model_validator

from acn_mw.config.base import Strict
from acn_mw.config.acfsync import AcfsyncSection
from acn_mw.config.faults import LINK_KINDS, Fault
from acn_mw.config.metrics import MetricsSection
from acn_mw.config.tls import TlsSection, check_certificate_name, tls_endpoint_problem
from acn_mw.config.vision import CapturesSection, SeenBeforeSection, VisionSection

MAX_CANDIDATE_POINTS = 250_000
"""Points of the mapping engine's grid (a_r / grid_step_m = 282): each schedule evaluates every
point for each target, so beyond this a node spends its scheduler period computing."""
MAX_ENRA_CELLS = 4_000_000
"""Cells of ENRA's event and update matrices (two float arrays, 64 MB)."""

NAME_PATTERN = r"^[A-Za-z0-9_-]{1,64}$"
"""Network names become one Zenoh key chunk: no ``/``, ``*``, ``$``, ``?`` or ``#``."""

ENDPOINT = re.compile(r"^(tcp|udp|tls|quic|unixsock-stream|ws)/.+$")

LN_075 = math.log(0.75)


class ZenohSection(Strict):
    """How the node's Zenoh session reaches the others (DESIGN.md §2)."""

    mode: Literal["client", "peer"] = Field("client", description="client of a router, or peer")
    connect: list[str] = Field(
        default_factory=lambda: ["tcp/127.0.0.1:7447"],
        description="endpoints to connect to, e.g. tcp/127.0.0.1:7447 (the router)",
        max_length=64,
    )
    listen: list[str] = Field(default_factory=list, description="endpoints to listen on (peer mode)", max_length=64)
    multicast_scouting: bool = Field(False, description="UDP multicast discovery; off on loopback")
    reconnect_max_s: float = Field(
        0.5, ge=0.1, le=60,
        description="a lost router is dialled again after 0.1 s, then doubling up to this many seconds apart")
    lease_s: float = Field(
        3.0, ge=1.0, le=3600,
        description="Zenoh's lease (transport/link/tx/lease; Zenoh's own default 10 s): the router closes the "
                    "session of a node silent this long — a frozen one — which withdraws its liveliness token; "
                    "keep-alives go 4 times a lease")
    tls: TlsSection | None = Field(
        None, description="[zenoh.tls]: mutual TLS with the network's certificates (DESIGN.md §12); "
                          "every endpoint is then tls/HOST:PORT")

    @field_validator("connect", "listen")
    @classmethod
    def _endpoints(cls, value: list[str]) -> list[str]:
        for endpoint in value:
            if not ENDPOINT.match(endpoint):
                raise ValueError(f"{endpoint!r} is not a Zenoh endpoint like tcp/127.0.0.1:7447")
        return value

    @model_validator(mode="after")
    def _tls_endpoints(self) -> "ZenohSection":
        problem = tls_endpoint_problem(self.connect + self.listen, self.tls is not None)
        if problem:
            raise ValueError(problem if self.tls else f"{problem}: add a [zenoh.tls] table (ca, certificate, key)")
        return self


class ActuationSection(Strict):
    """The camera's actuation range and motion capabilities (thesis §3.1.2, §4.2.4)."""

    kind: Literal["mobile", "ptz"] = Field(
        "mobile", description="mobile: moves in its actuation range; ptz: fixed at its center, pans only"
    )
    center: tuple[float, float] = Field(description="center of movement d (x, y), m")
    actuation_radius_m: float = Field(gt=0, le=2000, description="actuation radius a_r, m (and see mapping.grid_step_m)")
    v_max_m_s: float = Field(5.0, gt=0, le=100, description="maximum speed, m/s (thesis §6.2.5)")
    acceleration_m_s2: float = Field(2.5, gt=0, le=100, description="acceleration, m/s² (our choice)")
    pan_rate_deg_s: float = Field(90.0, gt=0, le=3600, description="pan speed of the head, °/s (our choice)")


class CameraSection(Strict):
    """Optics; the maximum distance follows from Eq. 4.1 (``layer2_positioning.geometry.max_distance``)."""

    span_angle_deg: float = Field(48.0, gt=0, lt=180, description="horizontal angular field of view α, °")
    image_width_px: int = Field(704, ge=16, le=65536, description="image width w_px (4CIF: 704)")
    required_resolution_m: float = Field(0.01, gt=0, le=1, description="l_res, m per pixel on the target")


class QualitySection(Strict):
    """Imaging quality Q = exp(c1·d²)·exp(c2·β²) (Eq. 5.4) and its threshold (§6.1)."""

    c1: float = Field(LN_075 / 7.9**2, lt=0, description="distance coefficient, 1/m² (ln 0.75 / 7.9²)")
    c2: float = Field(LN_075 / 15.0**2, lt=0, description="view-angle coefficient, 1/°² (ln 0.75 / 15²)")
    q_min: float = Field(0.75, gt=0, lt=1, description="minimum imaging quality of a successful capture")
    zoom_max: float = Field(1.0, ge=1, le=100,
                            description="kind = ptz: the head's zoom range (magnification at its longest focal "
                                        "length); Eq. 4.1's reach grows with it and the head plans its zoom "
                                        "(1: fixed optics, the thesis)")
    zoom_hold: float = Field(0.5, gt=0, le=1,
                             description="the planned zoom keeps the target at this share of the fixed-optics "
                                         "reach √(ln q_min / c1) (0.5: a face twice the least size)")

    def zoom(self) -> tuple[float, float] | None:
        """(hold_m, zoom_max) of ``layer2_positioning.quality``'s zoom model; None: fixed optics."""
        if self.zoom_max <= 1.0:
            return None
        return self.zoom_hold * math.sqrt(math.log(self.q_min) / self.c1), self.zoom_max


class TimersSection(Strict):
    """The periods of Alg. 1–3 and the observation time of §6.2.2."""

    heartbeat_s: float = Field(2.5, ge=0.05, le=3600, description="heartbeat period (Alg. 1); at most 20 a second")
    ttl_s: float = Field(10.0, ge=0.1, le=36000, description="neighbour time to live (Alg. 1)")
    scheduler_s: float = Field(0.5, ge=0.01, le=60, description="scheduling timer (Alg. 2 l. 3); at most 100 a second")
    observation_s: float = Field(1.0, ge=0.01, le=60, description="capture plus image processing (§6.2.2)")
    observation_ends_at_verdict: bool = Field(
        False,
        description="the observation (Alg. 6) ends when image processing's verdict comes, observation_s only "
                    "bounding it; off, it always lasts observation_s. For vision; the simulator's plant judges "
                    "at the capture, so on there an observation would take no time",
    )
    bag_flush_s: float = Field(
        0.0, ge=0, le=1, description="message bag flush period; 0 flushes after every step of the cores"
    )
    target_timeout_s: float = Field(
        5.0, gt=0, le=3600, description="a target not heard of for this long leaves the target cache …"
    )
    target_max_silence_s: float = Field(
        30.0, gt=0, le=3600,
        description="… unless predicted inside the perceiver's sensing range (lost requests), up to this long",
    )
    observed_memory_s: float = Field(
        300.0, gt=0, le=86400,
        description="how long an observed target is remembered while predicted to approach or be in range",
    )

    @model_validator(mode="after")
    def _ttl_covers_heartbeats(self) -> "TimersSection":
        if self.ttl_s <= self.heartbeat_s:
            raise ValueError(f"ttl_s ({self.ttl_s}) must exceed heartbeat_s ({self.heartbeat_s})")
        return self


class MappingSection(Strict):
    """The mapping engine's sampling of the actuation range (thesis §4.2.4, Fig. 4.4)."""

    grid_step_m: float = Field(0.5, gt=0, le=100, description="spacing of the candidate points p_j, m")


REPEAT_CLAIM_S = 1.0
"""``drofacn.repeat_claim_s``'s default."""

PROFILES: dict[str, dict[str, object]] = {
    "thesis": dict(prediction="two_requests", replan=False, value="quality", enra_separation=0.0,
                   idle_pose="stay", pickup_released=False, last_chance_s=0.0, enra_min_gain=0.0,
                   repeat_observed=0, repeat_claim=False, enra_gain_z=0.0, enra_gain_on="events", pose_slack_s=0.0),
    "robust": dict(prediction="kalman", replan=True, value="throughput", enra_separation=1.0,
                   idle_pose="lane", pickup_released=False, last_chance_s=3.0, enra_min_gain=0.05,
                   repeat_observed=2, repeat_claim=True, enra_gain_z=3.0, enra_gain_on="targets", pose_slack_s=4.0),
}
"""What each ``drofacn.profile`` sets where a key is not given: ``thesis`` is Alg. 2–6 as the thesis
writes them (the figures of docs/results.md's "thesis" columns), ``robust`` the options built for
a noisy world (issue 12)."""


@dataclass(frozen=True)
class DrofacnSettings:
    """The DRofACN options a camera runs with: the section's keys, the profile filling the gaps."""

    profile: str
    prediction: str
    replan: bool
    observed_by_perceivers: bool
    value: str
    enra_separation: float
    velocity_requests: int
    process_noise_m2_s3: float
    replan_horizon_s: float
    success_probability: float
    idle_pose: str
    pickup_released: bool
    last_chance_s: float
    enra_min_gain: float
    repeat_observed: int
    repeat_claim: bool
    repeat_claim_s: float
    enra_gain_z: float
    enra_gain_on: str
    pose_slack_s: float


class DrofacnSection(Strict):
    """Options of DRofACN beyond the thesis's Alg. 2–6. ``profile`` sets every key left out
    (None): ``robust`` (the default) is built for noisy perceivers, real drives and ENRA (and
    costs more CPU: on the headline over 413 s against 306 s), ``thesis`` reproduces the thesis."""

    profile: Literal["thesis", "robust"] = Field(
        "robust", description="thesis: Alg. 2-6 as written; robust: Kalman tracking, planning for its "
                              "uncertainty, throughput scheduling, ENRA centers kept apart")
    prediction: Literal["two_requests", "kalman"] | None = Field(
        None, description="two_requests: velocity from the last two requests (Alg. 3 l. 12, or the fit of "
                          "velocity_requests); kalman: a constant-velocity Kalman filter per target fed by "
                          "every request, planned for its uncertainty")
    replan: bool | None = Field(
        None, description="re-plan the pose of the current target on every tick from its newest requests"
    )
    observed_by_perceivers: bool = Field(
        True, description="perceivers hear cameras' observed TIMs and mark their requests observed, so the "
                          "observed state travels with the target (Theorem 2 across the gaps ENRA opens)")
    value: Literal["quality", "throughput"] | None = Field(
        None, description="quality: the best imaging quality wins (Alg. 3 l. 18-21); throughput: the earliest "
                          "capture likely to succeed (any capture above q_min counts; the camera is free sooner)")
    enra_separation: float | None = Field(
        None, ge=0, le=10, description="ENRA keeps a new center of movement at least this many actuation radii "
                                       "from every neighbour's (0: Alg. 7 as written)")
    velocity_requests: int = Field(
        2, ge=2, le=32,
        description="two_requests only: a target's velocity and position are fitted by least squares to its "
                    "last this many requests; 2 is the thesis's difference of the last two (Alg. 3 l. 12), more "
                    "averages out the perceivers' localization error (and lags a curving path)"
    )
    process_noise_m2_s3: float = Field(
        0.001, ge=0, le=100,
        description="kalman: acceleration power spectral density q of the targets' motion, m²/s³")
    replan_horizon_s: float = Field(
        1.0, gt=0, le=60,
        description="kalman with replan: a pose is planned for the uncertainty of a prediction at most this far "
                    "ahead of the newest request (the request period: the camera re-plans as requests arrive)")
    success_probability: float = Field(
        0.5, gt=0, lt=1,
        description="kalman: a pose is taken only if the capture succeeds with at least this probability "
                    "over the prediction's uncertainty")
    idle_pose: Literal["stay", "center", "entry", "lane"] | None = Field(
        None, description="where a camera with nothing to schedule waits: stay where it is (the thesis), at its "
                          "center of movement, on the path of the next target to enter its actuation range, "
                          "facing it (else at the center), or (lane) where it stays unless fast targets it could "
                          "not reach keep crossing its range on one lane: then on that lane")
    pickup_released: bool | None = Field(
        None, description="a neighbour's release of a target (a TIM scheduled = 0) runs the scheduling process of "
                          "an idle camera at once instead of at its next period")
    last_chance_s: float | None = Field(
        None, ge=0, le=60,
        description="throughput: a target whose predicted path meets no neighbour's actuation range (its last "
                    "chance) counts as this many seconds sooner (0: no preference)")
    enra_min_gain: float | None = Field(
        None, ge=0, le=10,
        description="ENRA moves the center only if the new actuation range holds this share more of the events "
                    "counted so far that lie in no neighbour's range than the current one (0: Alg. 7 as written)")
    enra_gain_z: float | None = Field(
        None, ge=0, le=100,
        description="ENRA's gain rule also asks the gain in own events to exceed this many standard deviations of "
                    "its counting noise, sqrt(own now + own new) (0: no such test)")
    enra_gain_on: Literal["events", "targets"] | None = Field(
        None, description="what ENRA's gain rule counts: events (Alg. 7's: each request and TIM of a target not yet "
                          "observed) or targets (each target with a request of the camera's perceiver in the range, "
                          "observed ones too: where targets pass, not where they wait uncaptured, and counted once)")
    repeat_observed: int | None = Field(
        None, ge=0, le=10,
        description="an observed TIM (a capture, Alg. 6 l. 7, or a forward, Alg. 3 l. 5) is sent again on this many "
                    "following scheduling runs, against camera-to-camera loss (0: once, as the thesis)")
    repeat_claim: bool | None = Field(
        None, description="a camera says its claim (the TIM scheduled = 1 of Alg. 3 l. 24) again while it holds the "
                          "target, every repeat_claim_s, against camera-to-camera loss (false: once, as the thesis)")
    repeat_claim_s: float = Field(
        REPEAT_CLAIM_S, ge=0, le=60,
        description="repeat_claim: the least time between two sayings of a claim, s (0: on every scheduling run)")

    pose_slack_s: float | None = Field(
        None, ge=0, le=60,
        description="throughput: the pose of a target faster than the camera's top speed is its best imaging quality "
                    "among its likely poses captured at most this many seconds after its earliest likely one (0: the "
                    "earliest, as for slower targets)")

    def settings(self) -> DrofacnSettings:
        """The options in force: the keys given, the profile's for the others."""
        chosen = {**PROFILES[self.profile], **{k: v for k, v in self.model_dump().items() if v is not None}}
        return DrofacnSettings(**chosen)


class NetworkSection(Strict):
    """One-hop reach of a camera's broadcasts (thesis §3.1; DESIGN.md §5)."""

    transmission_range_m: float = Field(gt=0, description="range between centers of movement, m")
    cell_size_m: float = Field(gt=0, description="side of a key-expression cell, m (≥ transmission range)")

    @model_validator(mode="after")
    def _cells_cover_range(self) -> "NetworkSection":
        if self.cell_size_m < self.transmission_range_m:
            raise ValueError(
                f"cell_size_m ({self.cell_size_m}) must be at least transmission_range_m "
                f"({self.transmission_range_m}), or 3×3 cells miss neighbours in range"
            )
        return self


class EnraSection(Strict):
    """ENRA, the center-of-movement reconfiguration (Alg. 7; §5.2.6, §6.2.6)."""

    enabled: bool = Field(False, description="run ENRA")
    ttu_s: float = Field(10.0, ge=0.1, le=3600, description="time to update TTU")
    node_distance: float = Field(1.95, ge=0, le=10, description="n_d: the COM moves at most n_d·a_r")
    weight_redundancy: float = Field(0.9, ge=0, le=1, description="event weight inside a neighbour's range")
    weight_coverage: float = Field(0.1, ge=0, le=1, description="event weight elsewhere")
    cell_m: float = Field(1.0, gt=0, le=100, description="resolution of the event matrix E, m")


class ActuatorSection(Strict):
    """Where the node's Layer 0 reaches its position drive (DESIGN.md §10)."""

    driver: Literal["sim", "axis", "onvif", "eptz", "none"] = Field("sim", description="which server speaks for the drive")
    address: str = Field("127.0.0.1:7600", min_length=1, description="HOST:PORT (TCP) or a Unix socket path")
    token_file: str | None = Field(
        None, description="a file whose first line is the token of a TCP server started with acn actuator "
                          "--token-file (a Unix socket takes none: its file's permissions decide)")

    @model_validator(mode="after")
    def _token_is_readable(self) -> "ActuatorSection":
        if self.token_file is not None:
            if ":" not in self.address or self.address.startswith(("/", ".")):
                raise ValueError(f"token_file is for a TCP address; {self.address!r} is a Unix socket")
            read_token(self.token_file)
        return self


def read_token(path: str) -> str:
    """The first line of a token file; ValueError naming the file when it cannot be used."""
    try:
        with open(path, encoding="utf-8") as f:
            token = f.readline().rstrip("\r\n")
    except (OSError, UnicodeDecodeError) as exc:
        raise ValueError(f"token file {path}: cannot read it ({getattr(exc, 'strerror', None) or exc})") from None
    if not 16 <= len(token) <= 256:
        raise ValueError(f"token file {path}: the first line must be 16 … 256 characters, not {len(token)}")
    return token


class FramesSection(Strict):
    """The camera's frame source (thesis §4.2.2); ACFSync runs on its frames (§5.3).

    A ``file`` is played *as live*: frame i is exposed at host-clock time start + i/fps, the
    start being ``start_at``, or else the next whole multiple of ``start_align_s``, or else
    the moment the node opens the file; a node that comes late skips the frames it missed, as
    a live camera would. Several nodes given the same start replay recorded views together.
    """

    source: Literal["none", "synthetic", "file", "url", "device"] = Field("none", description="kind of source")
    uri: str = Field("", description="file path, RTSP/HTTP URL or device index")
    fps: float = Field(25.0, gt=0, le=1000, description="frame rate; a file is played at this rate (§3.1.3: 25 fps)")
    start_at: float | None = Field(
        None, ge=0, lt=86400,
        description="file: host-clock seconds since midnight UTC at which frame 0 is exposed (shared by the nodes)",
    )
    start_align_s: float = Field(
        0.0, ge=0, le=3600,
        description="file without start_at: start at the next whole multiple of this many host-clock seconds "
                    "(nodes started within that span begin together); 0: at once",
    )
    loop: bool = Field(True, description="file: start again at its end (false: the node then has no more frames)")
    queue_frames: int = Field(
        50, ge=1, le=10000, description="frames waiting for the cores at most; a newer frame beyond is dropped, counted"
    )
    reconnect_max_s: float = Field(
        30.0, ge=0, le=3600,
        description="url/device: a stream that stops is reopened after 1 s, 2 s, … up to this many seconds "
                    "between tries; 0: the frames end at the first failure"
    )
    publish: bool = Field(
        True, description="publish every frame once on acn/<net>/cam/<id>/frame through Zenoh shared memory "
                          "(the cross-layer frame bus), for components of any layer in any process"
    )

    @model_validator(mode="after")
    def _uri_given(self) -> "FramesSection":
        if self.source in ("file", "url", "device") and not self.uri:
            raise ValueError(f"source {self.source!r} needs a uri")
        return self


class ClockSection(Strict):
    """The node's local clock: host clock plus offset plus drift (DESIGN.md §6)."""

    offset_s: float = Field(0.0, ge=-86400, le=86400, description="offset added to the host clock, s")
    drift_ppm: float = Field(0.0, ge=-1000, le=1000, description="rate error ρ, ppm (§3.1.3: ≤ 10)")


class FaultSection(Strict):
    """Fault injection on receive (DESIGN.md §1: the fault-injection harness).

    ``loss_c2c`` and ``loss_perceiver`` hold for the whole run; ``[[faults.link]]`` are the link
    faults of a fault schedule (:mod:`acn_mw.config.faults`: delay, loss, partition), timed in
    scenario seconds, which the node's Layer 1 learns from the simulated plant
    (``acn/<net>/world/time``)."""

    loss_c2c: float = Field(0.0, ge=0, le=1, description="probability of dropping a camera-to-camera message")
    loss_perceiver: float = Field(0.0, ge=0, le=1, description="probability of dropping a target request")
    seed: int = Field(0, ge=0, le=2**63 - 1, description="seed of the loss draws")
    link: list[Fault] = Field(default_factory=list, max_length=1000,
                              description="scheduled delay, loss and partition faults (acn up --faults)")

    @field_validator("link")
    @classmethod
    def _link_kinds(cls, value: list[Fault]) -> list[Fault]:
        for f in value:
            if f.kind not in LINK_KINDS:
                raise ValueError(f"a {f.kind} fault is not a link fault (only {', '.join(LINK_KINDS)})")
        return value


class PerceiverRef(Strict):
    """A perceiver whose channel ``acn/<net>/tr/<id>`` the camera may listen to (§3.2)."""

    id: int = Field(ge=0, le=0xFFFFFFFE, description="perceiver id")
    position: tuple[float, float] = Field(description="perceiver position (x, y), m")
    sensing_radius_m: float = Field(gt=0, description="sensing radius, m")
    localization_error_m: float = Field(
        0.3, ge=0, le=100, description="radius h of its localization error, m (§3.2.2): the target tracker's "
                                       "measurement noise (the grid generator writes the scenario's)")


class NodeConfig(Strict):
    """Everything one ``acn-node`` needs."""

    id: int = Field(ge=0, le=0xFFFFFFFE, description="camera id (0xFFFFFFFF means none on the wire)")
    network: str = Field("acn", pattern=NAME_PATTERN, description="network name, the <net> of the keys")
    log_level: Literal["DEBUG", "INFO", "WARNING", "ERROR"] = Field("INFO", description="stdout log level")
    coordination: Literal["drofacn", "nocoord"] = Field(
        "drofacn", description="drofacn: cameras exchange TIMs (§5.2); nocoord: no TIMs between cameras"
    )
    zenoh: ZenohSection = Field(default_factory=ZenohSection)
    actuation: ActuationSection
    camera: CameraSection = Field(default_factory=CameraSection)
    quality: QualitySection = Field(default_factory=QualitySection)
    timers: TimersSection = Field(default_factory=TimersSection)
    mapping: MappingSection = Field(default_factory=MappingSection)
    drofacn: DrofacnSection = Field(default_factory=DrofacnSection)
    network_reach: NetworkSection
    enra: EnraSection = Field(default_factory=EnraSection)
    actuator: ActuatorSection = Field(default_factory=ActuatorSection)
    frames: FramesSection = Field(default_factory=FramesSection)
    clock: ClockSection = Field(default_factory=ClockSection)
    acfsync: AcfsyncSection = Field(default_factory=AcfsyncSection)
    faults: FaultSection = Field(default_factory=FaultSection)
    perceivers: list[PerceiverRef] = Field(default_factory=list, description="perceivers near this camera")
    metrics: MetricsSection = Field(default_factory=MetricsSection, description="[metrics]: Prometheus endpoint (off)")
    vision: VisionSection = Field(default_factory=VisionSection)
    captures: CapturesSection = Field(default_factory=CapturesSection)
    seen_before: SeenBeforeSection = Field(default_factory=SeenBeforeSection)

    @model_validator(mode="after")
    def _zoom_is_a_ptz_head_s(self) -> "NodeConfig":
        if self.quality.zoom_max > 1.0 and self.actuation.kind != "ptz":
            raise ValueError(f"quality.zoom_max = {self.quality.zoom_max:g}: only a kind = \"ptz\" head zooms "
                             f"(actuation.kind is {self.actuation.kind!r})")
        return self

    @model_validator(mode="after")
    def _grids_fit_in_memory(self) -> "NodeConfig":
        """The mapping engine samples the actuation disc every ``grid_step_m`` and ENRA's event
        matrix covers n_d·a_r in ``cell_m`` cells (§4.2.4, Alg. 7): bound both, so a config the
        checker accepts cannot ask for gigabytes (a_r = 3000 m at 0.5 m: 1.2 GB)."""
        a_r = self.actuation.actuation_radius_m
        points = math.pi * (a_r / self.mapping.grid_step_m) ** 2
        if self.actuation.kind == "mobile" and points > MAX_CANDIDATE_POINTS:
            raise ValueError(f"actuation.actuation_radius_m = {a_r:g} with mapping.grid_step_m = "
                             f"{self.mapping.grid_step_m:g} gives {points:.3g} candidate points (at most "
                             f"{MAX_CANDIDATE_POINTS:,}): raise grid_step_m")
        side = 2 * math.ceil(self.enra.node_distance * a_r / self.enra.cell_m) + 1
        if self.enra.enabled and side * side > MAX_ENRA_CELLS:
            raise ValueError(f"ENRA's event matrix would have {side}² cells (at most {MAX_ENRA_CELLS:,}): "
                             f"raise enra.cell_m above {self.enra.cell_m:g}")
        return self

    @model_validator(mode="after")
    def _lease_outlasts_the_scheduler(self) -> "NodeConfig":
        """A camera stopped for three quarters of a lease takes itself for given up (issue 14,
        ``camera.stopped_after``): that must be longer than two scheduling periods, the gaps of a
        camera that runs."""
        lease, period = self.zenoh.lease_s, self.timers.scheduler_s
        if 0.75 * lease - period <= period:
            raise ValueError(f"zenoh.lease_s ({lease:g}) must exceed 8/3 of timers.scheduler_s ({period:g}), "
                             f"i.e. {8 * period / 3:g}")
        return self

    @model_validator(mode="after")
    def _certificate_is_this_cameras(self) -> "NodeConfig":
        """The router's ACL grants a camera's keys by its certificate's name (DESIGN.md §12): a
        node showing another name would be denied everything it publishes."""
        check_certificate_name(self.zenoh.tls, f"cam-{self.id}", f"camera {self.id}")
        return self

    @model_validator(mode="after")
    def _sync_at_the_frame_rate(self) -> "NodeConfig":
        if self.acfsync.enabled and self.frames.source != "none" and self.acfsync.fps != self.frames.fps:
            raise ValueError(f"acfsync.fps ({self.acfsync.fps:g}) must equal frames.fps ({self.frames.fps:g}): "
                             "the saliency curve is sampled at the camera's frame rate")
        if self.id in self.acfsync.view_neighbours:
            raise ValueError(f"acfsync.view_neighbours lists the camera itself ({self.id})")
        return self
