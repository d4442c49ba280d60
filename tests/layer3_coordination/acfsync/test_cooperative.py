"""The cooperative core's table, roles and corrections, on hand-made curves and hand-advanced time."""

import numpy as np
import pytest

from acn_mw.layer3_coordination.acfsync.cooperative.protocol import (
    TRANSITIONS, CooperativeSync, Event, State, SyncProtocolError)
from acn_mw.layer3_coordination.actions import AdjustClock, SendSync, SyncOutcome
from acn_mw.config.acfsync import SyncSection
from acn_mw.layer3_coordination.acfsync.cooperative.saliency import MotionState, SaliencyCurve, SaliencySample
from acn_mw.layer1_comm.sync_messages import SyncReply, SyncRequest, decode_sync

T = 0.04


def sample(t, value, event=False, state=MotionState.LISTENING):
    return SaliencySample(t, value, 100, 100, 0.0, 0.0, state, event)


def test_illegal_transition_names_state_and_event():
    core = CooperativeSync(1, SyncSection(), SaliencyCurve(10))
    with pytest.raises(SyncProtocolError, match="'send_due'.*'idle'"):
        core._fire(Event.SEND_DUE)
    assert (State.IDLE, Event.REPLY) not in TRANSITIONS


def run_pair(config, offset_frames, a_reference=False, b_reference=False, b_moving_at=None):
    """Two cores on curves of one synthetic scene, B's clock ``offset_frames`` ahead."""
    rng = np.random.default_rng(7)
    scene = rng.exponential(0.01, 400)
    scene[rng.choice(400, 40, replace=False)] += 0.2
    a = CooperativeSync(1, config, SaliencyCurve(config.history_frames), reference=a_reference)
    b = CooperativeSync(2, config, SaliencyCurve(config.history_frames), reference=b_reference)
    a.set_view_neighbours({2})
    b.set_view_neighbours({1})
    a.arm(0.0, peer=2)
    mailbox = {1: [], 2: []}
    out = {1: [], 2: []}
    for k in range(400):
        for core, other, shift in ((a, b, 0.0), (b, a, offset_frames * T)):
            now = 1000.0 + k * T + shift
            state = MotionState.MOVING if core is b and b_moving_at is not None and k >= b_moving_at else MotionState.LISTENING
            core.curve.append(now, scene[k])
            actions = core.on_frame(now, sample(now, scene[k], event=k == 150, state=state))
            for data in mailbox[core.node_id]:
                actions += core.on_message(now, decode_sync(data))
            mailbox[core.node_id] = []
            actions += core.handle_timer(now)
            for action in actions:
                if isinstance(action, SendSync):
                    mailbox[other.node_id].append(action.message.encode())
            out[core.node_id] += [x for x in actions if not isinstance(x, SendSync)]
    return a, b, out


def test_split_correction_both_measure_the_same_offset():
    a, b, out = run_pair(SyncSection(), 7)
    steps = {n: [x for x in out[n] if isinstance(x, AdjustClock)] for n in (1, 2)}
    assert len(steps[1]) == len(steps[2]) == 1
    assert steps[1][0].offset_s == steps[2][0].offset_s == pytest.approx(7 * T, abs=T / 2)
    assert steps[1][0].delta_s == pytest.approx(-steps[2][0].delta_s)
    assert steps[2][0].delta_s == pytest.approx(-3.5 * T, abs=T / 4)
    assert a.state is State.IDLE


def test_offset_beyond_the_horizon_found_from_the_send_time():
    _, _, out = run_pair(SyncSection(), 80)  # 3.2 s: more than d − 1 = 49 frames
    step = next(x for x in out[2] if isinstance(x, AdjustClock))
    assert step.offset_s == pytest.approx(80 * T, abs=T / 2)


@pytest.mark.parametrize("a_ref, b_ref, a_share, b_share", [(True, False, 0.0, -1.0), (False, True, 1.0, 0.0)])
def test_a_reference_clock_never_steps(a_ref, b_ref, a_share, b_share):
    _, _, out = run_pair(SyncSection(), 7, a_reference=a_ref, b_reference=b_ref)
    for node, share in ((1, a_share), (2, b_share)):
        steps = [x for x in out[node] if isinstance(x, AdjustClock)]
        if share == 0.0:
            assert steps == []
        else:
            assert steps[0].delta_s == pytest.approx(share * steps[0].offset_s)


def test_a_moving_responder_declines_and_the_initiator_rearms():
    a, _, out = run_pair(SyncSection(), 7, b_moving_at=160)
    assert [r.reason for r in out[2] if isinstance(r, SyncOutcome)] == ["moving"]
    assert [r.reason for r in out[1] if isinstance(r, SyncOutcome)] == ["declined"]
    assert not any(isinstance(x, AdjustClock) for x in out[1] + out[2])
    assert a.state is State.ARMED


def test_no_reply_times_out():
    config = SyncSection(reply_timeout_s=1.0)
    a = CooperativeSync(1, config, SaliencyCurve(config.history_frames))
    a.arm(0.0, peer=2)
    actions = []
    for k in range(150):
        a.curve.append(k * T, 0.1)
        actions += a.on_frame(k * T, sample(k * T, 0.1, event=k == 60))
        actions += a.handle_timer(k * T)
    request = decode_sync([x for x in actions if isinstance(x, SendSync)][0].message.encode())
    assert isinstance(request, SyncRequest) and len(request.saliency) == config.horizon_frames
    assert a.get_timer() is None and a.state is State.ARMED
    assert [r.reason for r in actions if isinstance(r, SyncOutcome)] == ["no reply"]


def test_a_stranger_addressing_us_is_declined():
    core = CooperativeSync(1, SyncSection(), SaliencyCurve(10))
    request = SyncRequest("request", 5, 1, 1, 0, 40000, False, (0,), (0.1,))
    (send,) = core.on_message(0.0, request)
    assert isinstance(send.message, SyncReply) and not send.message.accepted


def test_a_curve_full_of_gaps_is_refused_not_computed():
    config = SyncSection()
    core = CooperativeSync(1, config, SaliencyCurve(config.history_frames))
    core.arm(0.0, peer=2)
    for k in range(80):
        core.curve.append(k * T, 0.1)
        core.on_frame(k * T, sample(k * T, 0.1, event=k == 20))
    sent = core._sent
    # Two values eleven hours apart: a grid of a million frames.
    reply = SyncReply("reply", 2, 1, sent.sequence, 0, True, False, 0, (0, 39_600_000), (0.1, 0.2))
    (result,) = core.on_message(80 * T, reply)
    assert not result.ok and "gaps" in result.reason
    assert core.state is State.ARMED
