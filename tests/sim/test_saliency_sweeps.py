"""The three ACFSync mode-2 sweeps in --quick mode: they run, write CSV + PNG + markdown, and
find the injected offset where the thesis says the method works."""

import pytest
import csv

from acn_mw.sim.experiments.saliency import EXPERIMENTS
from acn_mw.commands.sweep import experiments


def rows(path):
    with path.open() as f:
        return list(csv.DictReader(f))


def test_sweeps_registered():
    assert {"sync-noise", "sync-perspective", "sync-crowd"} <= set(experiments())


@pytest.mark.slow
def test_quick_sweeps_write_their_files(tmp_path):
    written = {}
    for name, experiment in EXPERIMENTS.items():
        paths = experiment.run(tmp_path / name, True, 1)
        assert paths and all(p.exists() and p.stat().st_size > 0 for p in paths), name
        assert {p.suffix for p in paths} == {".csv", ".png", ".md"}, name
        written[name] = paths
    noise = rows(tmp_path / "sync-noise" / "sync_noise.csv")
    # σ = 20: the thesis's limit of a right offset (Fig. 6.29).
    assert [r["noise_sigma"] for r in noise] == ["20.0"]
    assert abs(int(noise[0]["error_frames"])) <= 1
    perspective = {(r["setting"], float(r["angle_deg"])): r for r in rows(tmp_path / "sync-perspective" / "sync_perspective.csv")}
    assert abs(int(perspective[("circle", 30.0)]["error_frames"])) <= 1  # < 45°: right (Fig. 6.31)
    crowd = rows(tmp_path / "sync-crowd" / "sync_crowd.csv")
    assert [(r["people"], r["angle_deg"]) for r in crowd] == [("7", "180.0")]
    page = (tmp_path / "sync-perspective" / "sync_perspective.md").read_text()
    assert "Fig. 6.31" in page and "sync_perspective_circle_error.png" in page
