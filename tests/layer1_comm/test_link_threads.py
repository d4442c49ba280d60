"""A node's Zenoh link runs its callbacks on Zenoh's own threads (issue 17: a light node): its 30
subscriptions start no Python thread each, messages still arrive, and moving the center — all
subscriptions undeclared and declared again — while messages pour in does not deadlock."""

import json
import subprocess
import sys

PROBE = """
import json, os, sys, threading, time
import zenoh
from acn_mw.config.grid import node_config
from acn_mw.config.scenario import ScenarioConfig
from acn_mw.layer1_comm.zenoh_io.link import NodeLink
from acn_mw.layer1_comm.zenoh_io.session import free_tcp_port

endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"

def session(**section):
    conf = {"mode": "peer", "scouting": {"multicast": {"enabled": False}}, **section}
    return zenoh.open(zenoh.Config.from_json5(json.dumps(conf)))

def threads():
    return len(os.listdir("/proc/self/task"))

a = session(listen={"endpoints": [endpoint]})
b = session(connect={"endpoints": [endpoint]})
time.sleep(0.5)
scenario = ScenarioConfig(grid=2)
cfg_a, cfg_b = node_config(scenario, 0), node_config(scenario, 1)
heard = []
got = threading.Event()

def deliver(channel, sender, data):
    heard.append((channel, sender, data))
    got.set()

before = threads()
link_a = NodeLink(a, cfg_a, deliver, lambda k: None)
link_b = NodeLink(b, cfg_b, lambda *args: None, lambda k: None)
link_a.place(cfg_a.actuation.center, 0)
link_b.place(cfg_b.actuation.center, 1)
time.sleep(0.5)
added = threads() - before
for _ in range(200):  # the two peers match subscriptions within a few seconds on a loaded host
    link_b.send("hb", b"x" * 30)
    if got.wait(0.1):
        break
first = heard[0] if heard else None

stop = threading.Event()
def pour():
    while not stop.is_set():
        link_b.send("tim", b"y" * 40)
        time.sleep(0.001)
pourer = threading.Thread(target=pour)
pourer.start()
far = (cfg_a.actuation.center[0] + 60.0, cfg_a.actuation.center[1])
for k in range(20):  # every turn re-declares the 28 subscriptions of a new cell
    link_a.place(far if k % 2 == 0 else cfg_a.actuation.center, 0)
stop.set()
pourer.join()
print(json.dumps({"added": added, "first": [first[0], first[1], len(first[2])] if first else None,
                  "heard": len(heard)}))
link_a.close()
link_b.close()
a.close()
b.close()
"""


def test_link_callbacks_run_on_zenoh_threads_and_moving_while_hearing_does_not_deadlock():
    out = subprocess.run([sys.executable, "-c", PROBE], capture_output=True, text=True, check=True,
                         timeout=60).stdout
    result = json.loads(out.splitlines()[-1])
    # 2 × 30 subscriptions: with a Python thread per callback (zenoh-python's default) this is 60
    assert result["added"] <= 2, result
    assert result["first"] == ["hb", 1, 30]
    assert result["heard"] > 1
