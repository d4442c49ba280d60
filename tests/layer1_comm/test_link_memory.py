"""A node's Zenoh link makes its random generators only when it has losses or link faults to
draw for (issue 17: numpy.random is 3.5 MB of a light node's RSS)."""

import json
import subprocess
import sys

PROBE = """
import json, sys
import zenoh
from acn_mw.config.grid import node_config
from acn_mw.config.scenario import ScenarioConfig
from acn_mw.layer1_comm.zenoh_io.link import NodeLink
scenario = ScenarioConfig.model_validate(json.loads(sys.argv[1]))
session = zenoh.open(zenoh.Config.from_json5(json.dumps({"mode": "peer", "scouting": {"multicast": {"enabled": False}}})))
link = NodeLink(session, node_config(scenario, 1), lambda *a: None, lambda k: None)
print(json.dumps(["numpy.random" in sys.modules, link._rng is not None, link.link_faults.rng is not None]))
session.close()
"""


def probe(scenario: dict) -> list[bool]:
    out = subprocess.run([sys.executable, "-c", PROBE, json.dumps(scenario)], capture_output=True, text=True,
                         check=True, timeout=60).stdout
    return json.loads(out.splitlines()[-1])


def test_a_loss_free_link_loads_no_numpy_random():
    assert probe({"grid": 2}) == [False, False, False]


def test_a_lossy_link_draws_from_its_seeded_generator():
    assert probe({"grid": 2, "loss_c2c": 0.2}) == [True, True, False]
