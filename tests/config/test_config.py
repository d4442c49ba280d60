"""Configuration models: defaults from DESIGN.md §7, strictness, TOML round trip."""

import math

import pytest

from acn_mw.layer2_positioning.geometry import max_distance
from acn_mw.config import ConfigError, NodeConfig, ScenarioConfig, WorldConfig, load_toml, parse_grid
from acn_mw.config.base import to_toml
from acn_mw.config.grid import grid_centers, node_config, write_grid
from acn_mw.config.vision import SeenBeforeSection


def test_defaults_are_the_thesis_defaults():
    s = ScenarioConfig()
    assert (s.area_m, s.target_speed_m_s, s.camera_speed_m_s, s.perceiver_rate_hz) == (250.0, 1.5, 5.0, 1.0)
    assert s.quality.q_min == 0.75
    assert math.exp(s.quality.c1 * 7.9**2) == pytest.approx(0.75)
    assert math.exp(s.quality.c2 * 15.0**2) == pytest.approx(0.75)
    assert (s.timers.heartbeat_s, s.timers.ttl_s, s.timers.scheduler_s, s.timers.observation_s) == (2.5, 10.0, 0.5, 1.0)
    assert (s.enra.ttu_s, s.enra.node_distance, s.enra.weight_redundancy, s.enra.weight_coverage) == (10.0, 1.95, 0.9, 0.1)
    assert max_distance(s.camera.span_angle_deg, s.camera.image_width_px, s.camera.required_resolution_m) == \
        pytest.approx(7.9, abs=0.01)
    assert ScenarioConfig(grid=10).actuation_radius_m == 12.5


def test_grid_layout_row_major():
    centers = grid_centers(3, 75.0)
    assert centers[0].tolist() == [12.5, 12.5]
    assert centers[1].tolist() == [37.5, 12.5]
    assert centers[3].tolist() == [12.5, 37.5]
    assert centers[8].tolist() == [62.5, 62.5]


def test_node_config_from_scenario():
    s = ScenarioConfig(grid=3, area_m=75.0)
    cfg = node_config(s, 4)
    assert cfg.actuation.center == (37.5, 37.5)
    assert cfg.actuation.actuation_radius_m == 12.5
    assert cfg.network_reach.transmission_range_m == pytest.approx(37.5)
    # Sensing radius 2·a_r = 25 m: perceivers closer than 25 + 12.5 m, diagonals (35.4 m) too.
    assert sorted(p.id for p in cfg.perceivers) == list(range(9))
    assert sorted(p.id for p in node_config(s, 0).perceivers) == [0, 1, 3, 4]
    assert node_config(ScenarioConfig(grid=2, policy="ptz"), 0).actuation.kind == "ptz"
    assert node_config(ScenarioConfig(grid=2, policy="nocoord"), 0).coordination == "nocoord"


def test_parse_grid():
    assert parse_grid("10x10") == 10
    for bad in ("10", "3x4", "axb"):
        with pytest.raises(ValueError):
            parse_grid(bad)


def test_written_configs_load_back_equal(tmp_path):
    s = ScenarioConfig(grid=2, area_m=50.0, rate=0.5)
    write_grid(s, tmp_path)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cam0.toml", "cam1.toml", "cam2.toml", "cam3.toml", "world.toml"]
    assert load_toml(NodeConfig, tmp_path / "cam3.toml") == node_config(s, 3)
    world = load_toml(WorldConfig, tmp_path / "world.toml")
    assert world.scenario == s
    assert [a.address for a in world.world.actuators] == [f"127.0.0.1:{7600 + k}" for k in range(4)]


def test_misspelt_key_is_named(tmp_path):
    path = tmp_path / "cam.toml"
    text = to_toml(node_config(ScenarioConfig(grid=2), 0).model_dump(mode="json"))
    path.write_text(text.replace("v_max_m_s", "v_mx_m_s"))
    with pytest.raises(ConfigError) as err:
        load_toml(NodeConfig, path)
    paths = [p for p, _, _ in err.value.problems]
    assert "actuation.v_mx_m_s" in paths
    assert "actuation.v_max_m_s" not in paths  # it has a default, so only the unknown key is reported


def test_every_error_is_reported_with_its_value(tmp_path):
    path = tmp_path / "cam.toml"
    text = to_toml(node_config(ScenarioConfig(grid=2), 0).model_dump(mode="json"))
    text = text.replace("q_min = 0.75", "q_min = 1.5").replace('mode = "client"', 'mode = "server"')
    path.write_text(text)
    with pytest.raises(ConfigError) as err:
        load_toml(NodeConfig, path)
    rendered = err.value.render()
    assert "quality.q_min = 1.5" in rendered
    assert 'zenoh.mode = "server"' in rendered


def test_bad_toml_and_missing_file(tmp_path):
    path = tmp_path / "broken.toml"
    path.write_text("id = = 3")
    with pytest.raises(ConfigError, match="not valid TOML"):
        load_toml(NodeConfig, path)
    with pytest.raises(ConfigError, match="no such file"):
        load_toml(NodeConfig, tmp_path / "absent.toml")


def test_cross_field_rules():
    with pytest.raises(ValueError, match="warmup_s"):
        ScenarioConfig(duration_s=10, warmup_s=20)
    with pytest.raises(ValueError, match="cell_size_m"):
        node_config(ScenarioConfig(grid=2), 0).model_copy(update={}).network_reach.__class__(
            transmission_range_m=10, cell_size_m=5
        )
    with pytest.raises(ValueError, match="endpoint"):
        NodeConfig.model_validate({**node_config(ScenarioConfig(grid=2), 0).model_dump(), "zenoh": {"connect": ["127.0.0.1"]}})


def test_a_node_may_name_every_drive_acn_actuator_serves():
    from acn_mw.config.node import ActuatorSection
    from acn_mw.layer0_sensing.actuator_protocol import DRIVERS

    for driver in DRIVERS:
        assert ActuatorSection(driver=driver).driver == driver
    with pytest.raises(ValueError, match="driver"):
        ActuatorSection(driver="visca")


def test_the_close_up_look_is_one_of_the_known_kinds(tmp_path):
    path = tmp_path / "cam.toml"
    text = to_toml(node_config(ScenarioConfig(grid=2), 0).model_dump(mode="json"))
    assert 'appearance = "stripes"' in text and "look =" not in text.split("[seen_before]")[1].split("\n[")[0]
    path.write_text(text.replace('appearance = "stripes"', 'appearance = "body"'))
    body = load_toml(NodeConfig, path).seen_before
    assert body.appearance == "body" and body.look is None and body.limit == 0.35  # the body look's own
    assert SeenBeforeSection(appearance="body").limit == 0.35 and SeenBeforeSection().limit == 0.45
    written = SeenBeforeSection(appearance="body", look=0.4)
    assert written.limit == 0.4 and SeenBeforeSection.model_validate(written.model_dump()).limit == 0.4
    path.write_text(text.replace('appearance = "stripes"', 'appearance = "colour"'))
    with pytest.raises(ConfigError) as err:
        load_toml(NodeConfig, path)
    assert 'seen_before.appearance = "colour"' in err.value.render()
