"""The fault schedule file (acn up --faults, acn sim --faults): what each kind takes, and refuses."""

import pytest

from acn_mw.config.base import ConfigError, load_toml
from acn_mw.config.faults import SIMULATED_KINDS, Fault, FaultSchedule, load_schedule

EXAMPLE = """
[[fault]]
at_s = 40
kind = "kill"
nodes = [4]

[[fault]]
at_s = 50
kind = "delay"
nodes = [0, 1]
peers = [3]
duration_s = 15
delay_ms = 200
jitter_ms = 50

[[fault]]
at_s = 60
kind = "partition"
groups = [[0, 1, 3], [2, 4, 5]]
duration_s = 10

[[fault]]
at_s = 70
kind = "router_restart"
"""


def test_the_issues_example_loads(tmp_path):
    path = tmp_path / "faults.toml"
    path.write_text(EXAMPLE)
    schedule = load_schedule(path)
    kill, delay, partition, router = schedule.fault
    assert kill.nodes == [4] and kill.end_s is None
    assert (delay.delay_ms, delay.jitter_ms, delay.end_s) == (200.0, 50.0, 65.0)
    assert partition.groups == [[0, 1, 3], [2, 4, 5]] and router.end_s == 70.0
    assert [f.kind for f in schedule.link_faults()] == ["delay", "partition"]
    schedule.check(6)
    with pytest.raises(ValueError, match="fault 4 .router_restart at 70 s.: router_restart faults are not supported"):
        schedule.check(6, SIMULATED_KINDS)
    with pytest.raises(ValueError, match="fault 1 .kill at 40 s.: camera 4 is not in this network of 4 cameras"):
        schedule.check(4)
    with pytest.raises(ValueError, match="starts after the scenario's end"):
        schedule.check(6, duration_s=65.0)


@pytest.mark.parametrize("fault, message", [
    ({"at_s": 1, "kind": "kill"}, "a kill fault needs nodes"),
    ({"at_s": 1, "kind": "freeze", "nodes": [1]}, "a freeze fault needs duration_s"),
    ({"at_s": 1, "kind": "kill", "nodes": [1], "duration_s": 3}, "duration_s does not apply to a kill fault"),
    ({"at_s": 1, "kind": "loss", "nodes": [1], "duration_s": 3, "delay_ms": 5}, "delay_ms does not apply"),
    ({"at_s": 1, "kind": "delay", "nodes": [1], "duration_s": 3}, "needs delay_ms or jitter_ms"),
    ({"at_s": 1, "kind": "partition", "groups": [[1, 2]], "duration_s": 3}, "at least two non-empty groups"),
    ({"at_s": 1, "kind": "partition", "groups": [[1, 2], [2, 3]], "duration_s": 3}, "camera 2 is in two groups"),
    ({"at_s": 1, "kind": "router_restart", "nodes": [1]}, "nodes does not apply"),
    ({"at_s": -1, "kind": "kill", "nodes": [1]}, "greater than or equal to 0"),
    ({"at_s": 1, "kind": "kill", "nodes": [-3]}, "camera id -3"),
    ({"at_s": 1, "kind": "loss", "nodes": [1], "duration_s": 3, "p": 1.5}, "less than or equal to 1"),
    ({"at_s": 1, "kind": "reboot", "nodes": [1]}, "kill"),
    ({"at_s": 1, "kind": "kill", "nodes": [1], "pick": "holder"}, "nodes or pick, not both"),
    ({"at_s": 1, "kind": "restart", "pick": "holder"}, "pick does not apply to a restart fault"),
    ({"at_s": 1, "kind": "kill", "pick": "busiest"}, "holder"),
])
def test_each_kind_takes_what_it_needs_and_nothing_else(fault, message):
    with pytest.raises(ValueError, match=message):
        Fault.model_validate(fault)


def test_a_kill_or_freeze_may_pick_the_holder_instead_of_naming_nodes():
    kill = Fault.model_validate({"at_s": 1, "kind": "kill", "pick": "holder"})
    freeze = Fault.model_validate({"at_s": 1, "kind": "freeze", "pick": "holder", "duration_s": 4})
    assert kill.nodes == [] and kill.pick == freeze.pick == "holder"


def test_a_bad_key_is_named_with_its_table(tmp_path):
    path = tmp_path / "faults.toml"
    path.write_text('[[fault]]\nat_s = 1\nkind = "kill"\nnodes = [1]\nnode = [2]\n')
    with pytest.raises(ConfigError) as err:
        load_toml(FaultSchedule, path)
    assert "fault.0.node" in err.value.render()


def test_which_messages_a_link_fault_hits():
    delay = Fault(at_s=0, kind="delay", nodes=[0, 1], peers=[3], duration_s=1, delay_ms=10)
    assert delay.hits(0, 3) and delay.hits(3, 1) and not delay.hits(0, 2) and not delay.hits(2, 3)
    everyone = Fault(at_s=0, kind="loss", nodes=[4], duration_s=1)
    assert everyone.hits(4, 7) and everyone.hits(7, 4) and not everyone.hits(5, 7)
    cut = Fault(at_s=0, kind="partition", groups=[[0, 1], [2]], duration_s=1)
    assert cut.hits(0, 2) and cut.hits(2, 1) and not cut.hits(0, 1) and not cut.hits(0, 5)
    assert cut.active(0.0) and cut.active(0.99) and not cut.active(1.0)
