"""``[frames]`` and ``[acfsync]`` of a node config: defaults, refusals by name, TOML round trip."""

import subprocess
import sys

import pytest

from acn_mw.config.base import ConfigError, to_toml, validate
from acn_mw.config.grid import node_config
from acn_mw.config.node import NodeConfig
from acn_mw.config.scenario import ScenarioConfig


def base():
    return node_config(ScenarioConfig(grid=2, area_m=50.0), 0).model_dump(mode="json")


def test_grid_configs_have_sync_on_and_no_frames():
    cfg = node_config(ScenarioConfig(grid=3, area_m=75.0), 4)
    assert cfg.acfsync.enabled and cfg.frames.source == "none"  # so the node never syncs
    assert cfg.acfsync.resync_period_s == pytest.approx(4000.0)
    assert cfg.acfsync.view_neighbours == [] and cfg.acfsync.beacon_in_view == "auto"
    assert cfg.acfsync.beacon.reference_window == 25


def test_sections_round_trip_through_toml(tmp_path):
    data = base()
    data["frames"] = {"source": "file", "uri": "view.mkv", "start_at": 36_000.5, "loop": False}
    data["acfsync"].update(view_neighbours=[1, 2], beacon_in_view=True, retry_s=30.0)
    data["acfsync"]["beacon"]["reception_delay_s"] = 0.14
    cfg = NodeConfig.model_validate(data)
    path = tmp_path / "cam0.toml"
    path.write_text(to_toml(cfg.model_dump(mode="json")))
    text = path.read_text()
    assert "[acfsync]" in text and "[acfsync.beacon]" in text
    result = subprocess.run([sys.executable, "-m", "acn_mw", "config", "check", str(path)],
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 0 and result.stdout.strip() == "ok", result.stderr


@pytest.mark.parametrize("edit, path, words", [
    (lambda d: d["acfsync"].update(horizon=50), "acfsync.horizon", "unknown key"),
    (lambda d: d["acfsync"]["beacon"].update(mask="round"), "acfsync.beacon.mask", ""),
    (lambda d: d["acfsync"].update(view_neighbours=[0]), "(top level)", "lists the camera itself"),
    (lambda d: d["acfsync"].update(view_neighbours=[-1]), "acfsync.view_neighbours", "not a camera id"),
    (lambda d: d["frames"].update(source="file"), "frames", "needs a uri"),
    (lambda d: d["frames"].update(start_at=90_000.0), "frames.start_at", ""),
    (lambda d: d["frames"].update(source="synthetic", fps=30.0), "(top level)", "acfsync.fps (25) must equal"),
])
def test_bad_values_are_named(edit, path, words):
    data = base()
    edit(data)
    with pytest.raises(ConfigError) as info:
        validate(NodeConfig, data, "cam0.toml")
    paths = [p for p, _, _ in info.value.problems]
    messages = " ".join(m for _, _, m in info.value.problems)
    assert path in paths, info.value.render()
    assert words in messages


def test_no_frames_no_fps_check():
    data = base()
    data["acfsync"]["fps"] = 30.0  # irrelevant: the node has no frames
    assert NodeConfig.model_validate(data).acfsync.fps == 30.0


def test_resynchronisation_period_is_delta_over_rho():
    from acn_mw.config.acfsync import SyncSection

    assert SyncSection().resync_period_s == pytest.approx(4000.0)
    assert SyncSection(max_deviation_s=0.02, max_drift_ppm=1.0).resync_period_s == pytest.approx(20_000.0)


def test_sync_section_is_strict():
    from pydantic import ValidationError

    from acn_mw.config.acfsync import SyncSection

    with pytest.raises(ValidationError, match="extra"):
        SyncSection(horizon=50)
    with pytest.raises(ValidationError, match="loss_threshold"):
        SyncSection(loss_threshold=1.5)
    with pytest.raises(ValidationError, match="send_delay_frames"):
        SyncSection(horizon_frames=20, send_delay_frames=25)
    assert SyncSection().history_frames == 148
