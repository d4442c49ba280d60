"""Two cooperative cores, fed two rendered views of one scene, exchange real encoded messages
(Alg. 10–11) and agree on their clock offset of 7 frames (issue 7, item 8, in process)."""

import numpy as np
import pytest

from acn_mw.layer1_comm.sync_messages import decode_sync
from acn_mw.layer3_coordination.acfsync.cooperative.protocol import CooperativeSync, State
from acn_mw.layer3_coordination.actions import AdjustClock, SendSync, SyncOutcome
from acn_mw.config.acfsync import SyncSection
from acn_mw.layer3_coordination.acfsync.cooperative.saliency import SaliencyMeter
from acn_mw.sim.scenes import circle_camera, render_frame, watch_scene

T = 0.040
OFFSET_FRAMES = 7


class Node:
    def __init__(self, node_id, camera, clock_offset, phase, config, rng):
        self.id, self.camera = node_id, camera
        self.clock_offset, self.phase = clock_offset, phase
        self.meter = SaliencyMeter(config, self.local(0.0))
        self.coop = CooperativeSync(node_id, config, self.meter.curve)
        self.rng = rng
        self.steps, self.results = [], []

    def local(self, true_t):
        return true_t + self.clock_offset

    def apply(self, actions, outbox, true_t):
        for action in actions:
            if isinstance(action, SendSync):
                outbox.append((true_t + 0.004, self.id, action.message.encode()))
            elif isinstance(action, AdjustClock):
                self.clock_offset += action.delta_s
                self.meter.on_clock_step(action.delta_s)
                self.coop.on_clock_step(action.delta_s)
                self.steps.append(action)
            elif isinstance(action, SyncOutcome):
                self.results.append(action)


def test_two_views_agree_on_seven_frames():
    angle = 20.0
    config = SyncSection(fps=25.0)
    scene = watch_scene(1, stop_at_s=2.2, start_x=-3.3)
    a = Node(1, circle_camera(0.0), 100.0, 0.0, config, np.random.default_rng(1))
    b = Node(2, circle_camera(angle), 100.0 + OFFSET_FRAMES * T, 0.011, config, np.random.default_rng(2))
    a.coop.set_view_neighbours({2})
    b.coop.set_view_neighbours({1})
    a.coop.arm(a.local(0.0), peer=2)
    wire = []  # (deliver at true time, sender, bytes)
    for k in range(200):
        for node, other in ((a, b), (b, a)):
            t = k * T + node.phase
            frame = render_frame(scene, node.camera, t, 2.0, node.rng)
            now = node.local(t)
            sample = node.meter.feed(frame, now)
            node.apply(node.coop.on_frame(now, sample), wire, t)
            node.apply(node.coop.handle_timer(now), wire, t)
            due = [m for m in wire if m[0] <= t and m[1] == other.id]
            for m in due:
                wire.remove(m)
                node.apply(node.coop.on_message(node.local(t), decode_sync(m[2])), wire, t)
        if any(r.ok for r in a.results) and any(r.ok for r in b.results):
            break
    # Events of plain walking may correlate too weakly (certainty < min_certainty): the
    # initiator is then armed again and tries the next event.
    assert all(r.reason in ("", "low certainty") for r in a.results + b.results), a.results + b.results
    ok_a = next(r for r in a.results if r.ok)
    ok_b = next(r for r in b.results if r.ok)
    # Both measured θ = B − A from the same two curves.
    assert ok_a.offset_s == pytest.approx(ok_b.offset_s)
    assert abs(ok_a.offset_s / T - OFFSET_FRAMES) <= 1.0
    # Split correction: each stepped half; the clocks now agree to within a frame.
    assert len(a.steps) == 1 and len(b.steps) == 1
    assert abs(b.clock_offset - a.clock_offset) <= T
    assert a.coop.state is State.IDLE
