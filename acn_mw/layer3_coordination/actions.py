"""What the cores ask their driver to do. The daemon executes these over Zenoh and the
actuator socket; the simulator executes them on its virtual network and plant."""

from __future__ import annotations

from dataclasses import dataclass

from acn_mw.layer1_comm.messages import CaptureReport, CenterOfMovementUpdate
from acn_mw.layer1_comm.wire import TIM, Heartbeat


@dataclass(frozen=True, slots=True)
class Send:
    """Broadcast to the neighbours on the camera-to-camera channel of the message's type."""

    message: Heartbeat | TIM | CenterOfMovementUpdate


@dataclass(frozen=True, slots=True)
class MoveTo:
    """Drive to (x, y) m and face ``orientation_deg`` (Alg. 5 l. 2)."""

    x: float
    y: float
    orientation_deg: float


@dataclass(frozen=True, slots=True)
class Stop:
    """Brake to rest (Alg. 2 l. 19: the neighbour wins, stop moving)."""


@dataclass(frozen=True, slots=True)
class Capture:
    """Start capturing ``target_id`` now (Alg. 6 l. 2); the result comes back as
    ``handle_capture_result``."""

    target_id: int
    expected_quality: float


@dataclass(frozen=True, slots=True)
class CaptureDone:
    """Image processing finished (Alg. 6 l. 5): publish the report for evaluation."""

    report: CaptureReport
    success: bool


@dataclass(frozen=True, slots=True)
class CenterMoved:
    """ENRA moved the center of movement (Alg. 7 l. 34): listen where the camera now is."""

    x: float
    y: float


Action = Send | MoveTo | Stop | Capture | CaptureDone | CenterMoved
