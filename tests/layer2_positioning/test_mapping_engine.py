"""The mapping engine's points and drive times (thesis §4.2.4)."""

import numpy as np

from acn_mw.layer0_sensing.motion import travel_times
from acn_mw.layer2_positioning.mapping_engine import MappingEngine


def fresh_drive_times(mapping, x, y, index):
    """The drive times of a camera at rest computed from scratch (no remembered table)."""
    px, py = mapping.px[index], mapping.py[index]
    dist = np.hypot(px - x, py - y)
    return travel_times(dist, np.zeros(dist.shape), mapping.v_max, mapping.accel)


def test_a_camera_at_rest_gets_the_drive_times_of_where_it_stands_now():
    """The table kept for a camera at rest is the one of its current spot and center: the same
    values, bit for bit, as computing them anew — after it moved, after ENRA moved the center."""
    mapping = MappingEngine((12.5, 12.5), 12.5, 0.5, 5.0, 2.5, mobile=True)
    rng = np.random.default_rng(3)
    for x, y, center in [(12.5, 12.5, None), (12.5, 12.5, None), (14.0, 9.25, None), (14.0, 9.25, (13.0, 12.0)),
                         (13.0, 12.0, None)]:
        if center is not None:
            mapping.set_center(center)
        index = np.sort(rng.choice(mapping.px.size, 50, replace=False))
        assert mapping.drive_times(x, y, 0.0, 0.0, index).tolist() == fresh_drive_times(mapping, x, y, index).tolist()
        whole = mapping.drive_times(x, y, 0.0, 0.0)
        assert whole.tolist() == fresh_drive_times(mapping, x, y, np.arange(mapping.px.size)).tolist()
        whole[:] = -1.0  # the caller's copy: the table is not changed through it
        assert mapping.drive_times(x, y, 0.0, 0.0, index).min() >= 0.0
    moving = mapping.drive_times(13.0, 12.0, 1.0, 0.0, index)
    assert moving.tolist() != fresh_drive_times(mapping, 13.0, 12.0, index).tolist()  # moving: its own speed counts


def test_a_ptz_head_is_always_at_its_pose():
    mapping = MappingEngine((5.0, 5.0), 12.5, 0.5, 5.0, 2.5, mobile=False)
    assert mapping.drive_times(5.0, 5.0, 0.0, 0.0, np.array([0, 0])).tolist() == [0.0, 0.0]
    assert mapping.drive_times(5.0, 5.0, 0.0, 0.0).tolist() == [0.0]
