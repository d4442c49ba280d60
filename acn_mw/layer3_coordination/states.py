"""The DRofACN state machine (thesis Fig. 5.3, Alg. 4–6) as a table, h11-style.

A transition not in the table raises :class:`IllegalTransition`, which names the state and
the event, so a driver bug shows up as exactly that instead of a camera in a strange state.
"""

from __future__ import annotations

from enum import Enum


class State(Enum):
    IDLE = "IDLE"  # Alg. 4: wait for the next observation task
    MOVING = "MOVING"  # Alg. 5: drive to the pose of tr_cur
    OBSERVATION = "OBSERVATION"  # Alg. 6: capture and process imagery of tr_cur


class Event(Enum):
    SCHEDULE = "schedule"  # Alg. 3 l. 21–25: a target above q_cur and q_min was chosen
    ARRIVED = "arrived"  # Alg. 5 l. 5: targetDestinationReached
    PROCESSED = "processed"  # Alg. 6 l. 5: imageProcessingFinished
    YIELD = "yield"  # Alg. 2 l. 18–20: a neighbour wins the target, or it became obsolete


TRANSITIONS: dict[tuple[State, Event], State] = {
    (State.IDLE, Event.SCHEDULE): State.MOVING,
    (State.MOVING, Event.SCHEDULE): State.MOVING,  # rescheduling to a strictly better target (§5.2.3)
    (State.MOVING, Event.ARRIVED): State.OBSERVATION,
    (State.MOVING, Event.YIELD): State.IDLE,
    (State.OBSERVATION, Event.PROCESSED): State.IDLE,
    (State.OBSERVATION, Event.YIELD): State.IDLE,  # §5.2.5 case 2(b): conflict resolved mid-capture
}


class IllegalTransition(RuntimeError):
    def __init__(self, state: State, event: Event):
        self.state, self.event = state, event
        super().__init__(f"event {event.value!r} is not allowed in state {state.value}")


def next_state(state: State, event: Event) -> State:
    try:
        return TRANSITIONS[(state, event)]
    except KeyError:
        raise IllegalTransition(state, event) from None
