"""Config bounds a deployment can meet (issue 14 item 5): ``acn config check`` refuses what a
node cannot run, naming the key — each case below was once accepted and broke the node."""

import re

import pytest

from acn_mw.commands import main

CAM = "deploy/grid3x3/cam4.toml"


def with_value(tmp_path, key: str, value: str):
    """cam4.toml of the example grid with ``key = value`` in place of its line."""
    text = open(CAM, encoding="utf-8").read()
    name = key.rsplit(".", 1)[-1]
    section = key.rsplit(".", 1)[0] if "." in key else None
    lines, current, done = [], None, False
    for line in text.splitlines():
        header = re.match(r"^\[([^\]]+)\]", line)
        if header:
            current = header.group(1)
        if current == section and re.match(rf"^{name}\s*=", line) and not done:
            line, done = f"{name} = {value}", True
        lines.append(line)
    assert done, key
    path = tmp_path / "cam.toml"
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


@pytest.mark.parametrize("key, value, named", [
    ("actuation.actuation_radius_m", "3000", "actuation.actuation_radius_m"),
    ("actuation.actuation_radius_m", "1500", "candidate points"),
    ("timers.heartbeat_s", "1e-300", "timers.heartbeat_s"),
    ("timers.scheduler_s", "1e-9", "timers.scheduler_s"),
    ("actuation.center", "[nan, nan]", "actuation.center.0"),
    ("actuation.v_max_m_s", "inf", "actuation.v_max_m_s"),
    ("id", "1e3", "id"),
    ("zenoh.lease_s", "0.5", "zenoh.lease_s"),
    ("zenoh.lease_s", "1.2", "8/3 of timers.scheduler_s"),  # a running camera would take itself for given up
])
def test_config_check_refuses_what_the_node_cannot_run(tmp_path, capsys, key, value, named):
    assert main(["config", "check", str(with_value(tmp_path, key, value))]) == 1
    err = capsys.readouterr().err
    assert named in err and "Traceback" not in err, err


def test_the_example_configs_still_pass(capsys):
    assert main(["config", "check", CAM]) == 0
    assert main(["config", "check", "deploy/grid3x3/world.toml"]) == 0
    assert main(["config", "check", str(CAM), "--json"]) == 0
    capsys.readouterr()


def test_a_wide_actuation_range_fits_with_a_coarser_grid(tmp_path, capsys):
    path = with_value(tmp_path, "actuation.actuation_radius_m", "1500")
    text = path.read_text().replace("grid_step_m = 0.5", "grid_step_m = 10.0")
    path.write_text(text)
    assert main(["config", "check", str(path)]) == 0, capsys.readouterr().err
