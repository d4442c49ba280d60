"""The camera core's counters that the node's metrics read (``CameraCore.stats``): drops by channel
and reason, captures by outcome, scheduler runs, targets and neighbours held."""

from acn_mw.layer1_comm.messages import CenterOfMovementUpdate
from acn_mw.layer3_coordination.actions import Capture, MoveTo

from .harness import Camera, config, of_type, request
from .test_camera import heartbeat


def test_drops_are_counted_by_channel_and_reason():
    cam = Camera(config(0))  # ENRA off
    cam.receive(0.0, "hb", 3, heartbeat(1).encode())  # camera 3's key, camera 1's heartbeat
    cam.hear(0.1, "hb", heartbeat(1))
    update = CenterOfMovementUpdate(sender_id=1, timestamp_ms=0, com_x_mm=0, com_y_mm=0, actuation_radius_mm=1)
    cam.hear(0.2, "com", update)
    cam.receive(0.3, "tim", 1, b"short")
    stats = cam.core.stats()
    assert stats["dropped_by_channel"] == {"hb": {"sender_mismatch": 1}, "com": {"disabled": 1}}
    assert stats["dropped"] == {"sender_mismatch": 1, "disabled": 1} and stats["decode_errors"] == {"tim": 1}
    assert stats["neighbours"] == 1


def test_scheduler_runs_and_captures_by_outcome():
    cam = Camera(config(0))
    for k in range(3):  # a target walking at the camera
        cam.run_until(0.2 + k)
        cam.request(0.2 + k, request(5, 2.0 + 1.5 * k, 12.5, 0.2 + k))
    cam.run_until(3.0)
    stats = cam.core.stats()
    assert stats["scheduler_runs"] == 6 and stats["targets_known"] == 1  # every 0.5 s from the start
    move = of_type(cam.actions, MoveTo)[-1]
    cam.arrived(3.1, move.move_id)
    capture = of_type(cam.actions, Capture)[-1]
    cam.core.capture_result(cam.local(3.2), capture.target_id, False)
    cam.run_until(4.5)
    assert cam.core.stats()["captures"] == {"confirmed": 0, "failed": 1}
