"""``acn map``: what the live map listens to, where it serves the page, what it remembers.

The map is a Zenoh client like any other (DESIGN.md §12, Operations): it needs the router's
endpoint and the network's name, an address for its web page, and optionally the capture
store's directory for thumbnails. The rest says how long it keeps what it heard; the
defaults follow the node's own timers (DESIGN.md §7).
"""

from __future__ import annotations

from pydantic import Field, field_validator

from acn_mw.config.base import Strict, split_listen
from acn_mw.config.node import NAME_PATTERN, ZenohSection


class MapConfig(Strict):
    """The live map's session, web server and memory."""

    network: str = Field("acn", pattern=NAME_PATTERN, description="network name, the <net> of the keys")
    zenoh: ZenohSection = Field(default_factory=ZenohSection, description="how the map reaches the router")
    listen: str = Field("127.0.0.1:8080", description="HOST:PORT of the web page and its websocket (port 0: any)")
    captures: str | None = Field(None, description="capture store directory, for thumbnails (<camera>/<target>-<ms>.jpg)")
    push_period_s: float = Field(0.1, gt=0, le=10, description="how often changes are pushed to the browsers")
    track_s: float = Field(30.0, gt=0, le=3600, description="how much of a target's track is drawn")
    target_silence_s: float = Field(
        5.0, gt=0, le=3600, description="a target not heard of for this long leaves the map (the node's target_timeout_s)")
    camera_ttl_s: float = Field(
        10.0, gt=0, le=36000, description="a camera without a heartbeat for this long is shown as silent (Alg. 1 TTL)")
    observation_s: float = Field(
        1.0, gt=0, le=60, description="how long a camera is shown in OBSERVATION after its capture report (§6.2.2)")
    view_depth_m: float = Field(
        7.9, gt=0, le=10_000, description="depth of the drawn field-of-view wedge: d_max of Eq. 4.1 (not on the wire)")
    max_captures: int = Field(200, ge=1, le=100_000, description="captures remembered for a browser that connects")

    @field_validator("listen")
    @classmethod
    def _listen_is_host_port(cls, value: str) -> str:
        split_listen(value)
        return value
