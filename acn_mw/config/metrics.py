"""``[metrics]``: where a daemon serves its Prometheus metrics (DESIGN.md §12, Operations).

Off unless ``listen`` is given, e.g. ``listen = "127.0.0.1:9464"`` (9464 is the customary
port of an OpenTelemetry Prometheus exporter; give each daemon of a host its own). The page
is ``http://HOST:PORT/metrics`` in Prometheus's text exposition format. It shows counters of
the camera, not images or positions of people, but keep it on loopback or a management
network: it has no authentication.
"""

from __future__ import annotations

from pydantic import Field, field_validator

from acn_mw.config.base import Strict, split_listen


class MetricsSection(Strict):
    """The Prometheus endpoint of one daemon (``acn-node``, ``acn perceiver``)."""

    listen: str | None = Field(
        None, description="HOST:PORT of the /metrics page, e.g. 127.0.0.1:9464 (port 0: any free port); "
                          "absent: no metrics")

    @field_validator("listen")
    @classmethod
    def _listen_is_host_port(cls, value: str | None) -> str | None:
        if value is not None:
            split_listen(value)
        return value
