"""The DRofACN state machine (Fig. 5.3, Alg. 4–6): every entry of its table is one a run takes,
and an event the table does not allow is refused by name."""

import pytest

from acn_mw.config.scenario import ScenarioConfig
from acn_mw.layer3_coordination import drofacn
from acn_mw.layer3_coordination.states import TRANSITIONS, Event, IllegalTransition, State, next_state
from acn_mw.sim.simulation import simulate


def test_every_transition_of_the_table_is_taken_by_a_loaded_network(monkeypatch):
    """A loaded 4×4 network with ENRA (overlapping actuation ranges) losing 30 % of its
    camera-to-camera messages: cameras schedule, reschedule to better targets, arrive, finish
    processing, and yield — while moving, and while observing a target another camera (which
    had not heard of them) captured or scheduled meanwhile."""
    taken = set()

    def recording(state, event):
        taken.add((state, event))
        return next_state(state, event)

    monkeypatch.setattr(drofacn, "next_state", recording)
    simulate(ScenarioConfig(grid=4, area_m=100.0, rate=6.0, duration_s=150.0, warmup_s=10.0, seed=2,
                            loss_c2c=0.3, enra={"enabled": True}, drofacn={"profile": "thesis"}))
    assert taken == set(TRANSITIONS), f"never taken: {set(TRANSITIONS) - taken}"


@pytest.mark.parametrize("state, event", [(s, e) for s in State for e in Event if (s, e) not in TRANSITIONS])
def test_illegal_transitions_name_state_and_event(state, event):
    with pytest.raises(IllegalTransition) as err:
        next_state(state, event)
    assert f"event {event.value!r} is not allowed in state {state.value}" == str(err.value)
