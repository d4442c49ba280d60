"""A node without frames loads neither OpenCV, matplotlib, SciPy nor the sync stack (issue 17:
a light node); a node with frames gets its clock task as before."""

import json
import subprocess
import sys

from acn_mw.config.grid import node_config
from acn_mw.config.node import NodeConfig
from acn_mw.config.scenario import ScenarioConfig
from acn_mw.layer3_coordination.reconfiguration import ReconfigurationManager
from acn_mw.layer1_comm.neighborhood import NeighborhoodCache
from acn_mw.logs import camera_log

HEAVY = ("cv2", "matplotlib", "scipy", "acn_mw.layer3_coordination.clock_task", "acn_mw.layer0_sensing.frames")

PROBE = f"""
import json, sys
import acn_mw.commands.node
from acn_mw.camera import CameraCore
from acn_mw.config.grid import node_config
from acn_mw.config.scenario import ScenarioConfig
from acn_mw.logs import camera_log
from acn_mw.node import Node
core = CameraCore(node_config(ScenarioConfig(grid=2), 3), camera_log("t", 3))
core.start(0.0)
print(json.dumps([m for m in {HEAVY!r} if m in sys.modules]))
"""


def test_a_node_without_frames_imports_no_heavy_module():
    out = subprocess.run([sys.executable, "-c", PROBE], capture_output=True, text=True, check=True).stdout
    assert json.loads(out) == []


def test_a_camera_with_frames_still_gets_its_clock_task():
    plain = node_config(ScenarioConfig(grid=2), 1)
    data = plain.model_dump()
    data["frames"]["source"] = "synthetic"
    manager = ReconfigurationManager(NodeConfig.model_validate(data), NeighborhoodCache(10.0), camera_log("t", 1))
    assert manager.clock_task is not None and "cv2" in sys.modules
    assert ReconfigurationManager(plain, NeighborhoodCache(10.0), camera_log("t", 2)).clock_task is None


def test_a_node_seeing_through_the_frame_bus_does_not_load_the_axis_http_client():
    """aiohttp (~0.5 s of CPU at every node's start) only for an Axis snapshot source."""
    probe = ("import json, sys; import acn_mw.vision; from acn_mw.layer0_sensing.snapshot import AxisSnapshots; "
             "print(json.dumps(['aiohttp' in sys.modules]))")
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True).stdout
    assert json.loads(out) == [False]
