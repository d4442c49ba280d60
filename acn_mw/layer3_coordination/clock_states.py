"""The clock task's states and transitions as a table (thesis §3.1.3, §4.2.5; h11-style).

A clock drifting by at most ρ deviates by δ after δ/ρ, so the Reconfiguration Manager
resynchronises it every δ/ρ (4,000 s with ρ = 10 ppm, δ = 40 ms) as a recovery task: mode 1
(the optical beacon, §5.3.3) when a beacon is in view, else mode 2 (cooperative, §5.3.4) with a
view neighbour once the camera is Listening. The task's life is this table; which mode it
starts is decided from what it knows (a beacon in view, the view neighbours, Moving or not)
by :class:`~acn_mw.layer3_coordination.clock_task.ClockTask`. A transition not in the table
raises :class:`~acn_mw.layer3_coordination.states.IllegalTransition`, naming state and event.
"""

from __future__ import annotations

from enum import Enum

from acn_mw.layer3_coordination.states import IllegalTransition


class ClockState(Enum):
    SYNCED = "synced"  # waiting for the next resynchronisation: δ/ρ after the last, retry_s after a failure
    DUE = "due"  # due, with nothing to synchronise with yet (no beacon in view, no view neighbour, Moving)
    BEACON = "beacon"  # mode 1: decoding the beacon until a frame decodes or beacon_timeout_s passes
    COOPERATIVE = "cooperative"  # mode 2: armed with a view neighbour until an offset or the attempt's end


class ClockEvent(Enum):
    DEADLINE = "deadline"  # the time of the next resynchronisation came
    START_BEACON = "start_beacon"  # due, and a beacon is in view
    START_COOPERATIVE = "start_cooperative"  # due, Listening, and a view neighbour to ask
    FIX = "fix"  # mode 1: a beacon frame decoded
    SYNCHRONISED = "synchronised"  # mode 2 gave an offset — as initiator, or answering a neighbour
    FAILED = "failed"  # the attempt's time ran out without an offset
    GIVE_WAY = "give_way"  # a beacon came into view while a mode-2 attempt had sent nothing yet


S, E = ClockState, ClockEvent
TRANSITIONS: dict[tuple[ClockState, ClockEvent], ClockState] = {
    (S.SYNCED, E.DEADLINE): S.DUE,
    (S.DUE, E.START_BEACON): S.BEACON,
    (S.DUE, E.START_COOPERATIVE): S.COOPERATIVE,
    (S.BEACON, E.FIX): S.SYNCED,
    (S.BEACON, E.FAILED): S.SYNCED,  # retry_s later
    (S.COOPERATIVE, E.SYNCHRONISED): S.SYNCED,
    (S.COOPERATIVE, E.FAILED): S.SYNCED,  # retry_s later, with the next view neighbour
    (S.COOPERATIVE, E.GIVE_WAY): S.DUE,
    # A camera answering a neighbour's request is synchronised too, whatever it was doing.
    (S.SYNCED, E.SYNCHRONISED): S.SYNCED,
    (S.DUE, E.SYNCHRONISED): S.SYNCED,
    (S.BEACON, E.SYNCHRONISED): S.SYNCED,
}


def next_clock_state(state: ClockState, event: ClockEvent) -> ClockState:
    try:
        return TRANSITIONS[(state, event)]
    except KeyError:
        raise IllegalTransition(state, event) from None
