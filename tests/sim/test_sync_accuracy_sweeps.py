"""``acn sweep sync-accuracy`` and ``sync-events`` in --quick mode: they run, write CSV + PNG +
markdown, and meet issue 16's goals on the cases they render."""

import csv

import pytest

from acn_mw.commands.sweep import experiments
from acn_mw.sim.experiments.sync_accuracy import EXPERIMENTS, event_duration
from acn_mw.sim.sample_video import SampleUnavailable, sample_path


def rows(path):
    with path.open() as f:
        return list(csv.DictReader(f))


def test_registered():
    assert {"sync-accuracy", "sync-events"} <= set(experiments())


def test_event_duration_bridges_short_gaps():
    values = [0, 0, 5, 5, 0, 5, 0, 0, 0, 5, 0]
    assert event_duration(values, 2, 1.0) == 4  # frames 2–5: the one-frame gap is bridged
    assert event_duration(values, 9, 1.0) == 1
    assert event_duration(values, 3, 1.0, bridge=0) == 2


@pytest.mark.slow
def test_quick_accuracy(tmp_path):
    paths = EXPERIMENTS["sync-accuracy"].run(tmp_path, True, 1)
    assert {p.suffix for p in paths} == {".csv", ".png", ".md"} and all(p.stat().st_size for p in paths)
    for row in rows(tmp_path / "sync_accuracy_beacon.csv"):  # a 3.8 % fast camera; a 30 fps one, exposure ¼
        assert int(row["fixes"]) >= 3 and int(row["wrong"]) == 0 and float(row["rmse_ms"]) <= 5.0, row
    mode2 = {r["pair"]: r for r in rows(tmp_path / "sync_accuracy_mode2.csv")}
    # B 7.4 frames behind: within half a frame, also when both cameras sway and shake on their own …
    assert all(float(r["similarity_rmse_frames"]) <= 0.5 for r in mode2.values()), mode2
    # … which the raw flow (the thesis's) does not survive.
    assert float(mode2["0° vs 20°, both cameras moving"]["none_rmse_frames"]) > 1.0
    assert "RMSE" in (tmp_path / "sync_accuracy.md").read_text()


@pytest.mark.slow
def test_quick_events(tmp_path):
    try:
        sample_path("vtest.avi")
    except SampleUnavailable as exc:
        pytest.skip(f"vtest.avi cannot be had here: {exc}")
    paths = EXPERIMENTS["sync-events"].run(tmp_path, True, 1)
    assert {p.suffix for p in paths} == {".csv", ".png", ".md"}
    events = rows(tmp_path / "sync_events.csv")
    assert events and all(int(e["duration_frames"]) >= 1 for e in events)
    assert "2.5 ± 2.12" in (tmp_path / "sync_events.md").read_text()
