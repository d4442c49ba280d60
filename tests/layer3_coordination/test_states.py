import pytest

from acn_mw.layer3_coordination.states import TRANSITIONS, Event, IllegalTransition, State, next_state


def test_table_is_the_thesis_state_machine():
    assert next_state(State.IDLE, Event.SCHEDULE) is State.MOVING
    assert next_state(State.MOVING, Event.SCHEDULE) is State.MOVING
    assert next_state(State.MOVING, Event.ARRIVED) is State.OBSERVATION
    assert next_state(State.OBSERVATION, Event.PROCESSED) is State.IDLE
    assert next_state(State.MOVING, Event.YIELD) is State.IDLE
    assert next_state(State.OBSERVATION, Event.YIELD) is State.IDLE
    assert len(TRANSITIONS) == 6


@pytest.mark.parametrize("state, event", [(State.IDLE, Event.ARRIVED), (State.IDLE, Event.PROCESSED),
                                          (State.OBSERVATION, Event.SCHEDULE), (State.IDLE, Event.YIELD),
                                          (State.MOVING, Event.PROCESSED), (State.OBSERVATION, Event.ARRIVED)])
def test_illegal_transitions_name_state_and_event(state, event):
    with pytest.raises(IllegalTransition) as err:
        next_state(state, event)
    assert state.value in str(err.value) and event.value in str(err.value)
