"""What the layer-3 cores ask for. The camera core (:mod:`acn_mw.camera`) puts the messages of
:class:`Send` and :class:`SendSync` on the wire itself; everything else reaches the driver — the
daemon executes it over the actuator socket and its local clock, the simulator on its plant
and its cameras' simulated clocks."""

from __future__ import annotations

import math
from dataclasses import dataclass

from acn_mw.layer1_comm.messages import CaptureReport, CenterOfMovementUpdate
from acn_mw.layer1_comm.wire import TIM, Heartbeat
from acn_mw.layer1_comm.sync_messages import SyncReply, SyncRequest


@dataclass(frozen=True, slots=True)
class Send:
    """Broadcast to the neighbours on the camera-to-camera channel of the message's type."""

    message: Heartbeat | TIM | CenterOfMovementUpdate


@dataclass(frozen=True, slots=True)
class MoveTo:
    """Drive to (x, y) m and face ``orientation_deg`` (Alg. 5 l. 2). The drive's arrival is
    handed back with the same ``move_id`` (``handle_arrived(now, move_id)``), so a late arrival
    of a motion since replaced is told apart."""

    move_id: int
    x: float
    y: float
    orientation_deg: float
    zoom: float | None = None
    """The planned magnification of a ``kind = "ptz"`` head that zooms (``PoseChoice.zoom``,
    Eq. 4.1's reach × zoom); None: leave the zoom as it is."""


@dataclass(frozen=True, slots=True)
class Stop:
    """Brake to rest (Alg. 2 l. 19: the neighbour wins, stop moving)."""


@dataclass(frozen=True, slots=True)
class Capture:
    """Start capturing ``target_id`` now (Alg. 6 l. 2); the result comes back as
    ``handle_capture_result``. The target cache's prediction comes along — at (x, y) m at
    local time ``t``, moving at (vx, vy) m/s — for a driver whose image processing looks for
    the target where it should be (the daemon's vision)."""

    target_id: int
    expected_quality: float
    x: float = math.nan
    y: float = math.nan
    vx: float = 0.0
    vy: float = 0.0
    t: float = math.nan


@dataclass(frozen=True, slots=True)
class CaptureDone:
    """Image processing finished (Alg. 6 l. 5): publish the report for evaluation."""

    report: CaptureReport
    success: bool


@dataclass(frozen=True, slots=True)
class SendSync:
    """Publish an ACFSync mode-2 message on the camera's own ``acn/<net>/sync/<id>`` (Alg. 10–11)."""

    message: SyncRequest | SyncReply


@dataclass(frozen=True, slots=True)
class SyncOutcome:
    """A mode-2 synchronisation with ``peer_id`` ended (Alg. 10–11): ``ok`` with θ = ``offset_s``
    (the responder's clock minus the initiator's) and its certainty (§6.1), or why not. The clock
    task keeps it in its measurements; it never reaches a driver."""

    ok: bool
    peer_id: int
    role: str
    offset_s: float = math.nan
    certainty: float = math.nan
    reason: str = ""


@dataclass(frozen=True, slots=True)
class ListenSync:
    """Hear the sync keys of these cameras (the view neighbours) and no others."""

    node_ids: frozenset[int]


@dataclass(frozen=True, slots=True)
class AdjustClock:
    """Step the local clock by ``delta_s`` (``LocalClock.adjust``): ACFSync measured an offset.

    ``mode`` is ``"beacon"`` (mode 1: ``offset_s`` is beacon time − local time) or
    ``"cooperative"`` (mode 2: ``offset_s`` is θ, the responder's clock minus the initiator's,
    measured with ``peer_id``). The cores have already moved their own time stamps by it."""

    delta_s: float
    mode: str
    offset_s: float
    peer_id: int | None = None


@dataclass(frozen=True, slots=True)
class SetClockRate:
    """Multiply the local clock's rate by ``factor`` without a step (beyond the thesis: the drift
    ``drift_ppm`` fitted from the offsets of several resynchronisations, Eq. 5.5)."""

    factor: float
    drift_ppm: float


Action = Send | MoveTo | Stop | Capture | CaptureDone | SendSync | ListenSync | AdjustClock | SetClockRate
