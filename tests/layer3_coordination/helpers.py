"""Shared builders for the core tests: node configs and messages in the thesis's units."""

from acn_mw.config.grid import node_config
from acn_mw.config.scenario import ScenarioConfig
from acn_mw.layer1_comm.wire import NO_CAMERA, TIM, timestamp_ms


def config(camera_id=0, grid=2, area=50.0, **scenario):
    return node_config(ScenarioConfig(grid=grid, area_m=area, **scenario), camera_id)


def request(target_id, x, y, t, scheduled=0, observed=0, camera_id=NO_CAMERA, vx=0.0, vy=0.0):
    """A TIM at (x, y) m stamped at local time t."""
    return TIM(target_id, camera_id, round(x * 1000), round(y * 1000), round(vx * 1000), round(vy * 1000),
               timestamp_ms(t), observed, scheduled)
