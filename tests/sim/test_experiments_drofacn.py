"""``acn sweep`` for the DRofACN experiments, in quick mode, as a user runs it."""

import csv
import subprocess
import sys

import pytest

from tests.in_process import acn_in_process


def test_quick_sweep_writes_csv_png_and_markdown(tmp_path):
    """One profile at a time (``--profile``): the second run keeps the first one's rows. The
    target-speed sweep is the cheapest with both profiles (the loss effects are asserted in
    tests/sim/test_simulation.py)."""
    name = "target-speed"
    sweep = [sys.executable, "-m", "acn_mw", "sweep", name, "--out", str(tmp_path), "--quick", "--profile"]
    result = subprocess.run([*sweep, "thesis"], capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    first = list(csv.DictReader((tmp_path / f"{name}.csv").open()))
    assert len(first) == 4 and {r["profile"] for r in first} == {"thesis"}
    result = subprocess.run([*sweep, "robust"], capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    rows = list(csv.DictReader((tmp_path / f"{name}.csv").open()))
    assert [r for r in rows if r["profile"] == "thesis"] == first
    assert not list(tmp_path.glob(".*.runs.jsonl"))  # the journal goes once the files are written
    assert len(rows) == 8 and {r["target_speed_m_s"] for r in rows} == {"1.5", "15.0"}
    assert {r["profile"] for r in rows} == {"robust", "thesis"}  # the thesis's profile beside the default
    by = {(r["grid"], r["target_speed_m_s"], r["profile"]): r for r in rows}
    # Fig. 6.13: a target too fast for the drives is not captured; a walker is, once.
    for profile in ("robust", "thesis"):
        for grid in ("2", "4"):
            slow, fast = by[(grid, "1.5", profile)], by[(grid, "15.0", profile)]
            assert float(slow["tar"]) > 0.5 > float(fast["tar"])
            assert slow["duplicate_captures"] == "0" and float(slow["captures_per_target"]) == 1.0
    assert (tmp_path / f"{name}-tar.png").stat().st_size > 1000
    text = (tmp_path / f"{name}.md").read_text()
    assert "Fig. 6.13" in text and "| grid |" in text and "thesis profile's rows are kept" in text


def test_profile_is_refused_where_there_are_no_profiles(tmp_path):
    result = subprocess.run([sys.executable, "-m", "acn_mw", "sweep", "beacon-area", "--out", str(tmp_path),
                             "--profile", "robust"], capture_output=True, text=True, timeout=120)
    assert result.returncode == 2 and "beacon-area has no DRofACN profiles" in result.stderr
    assert "Traceback" not in result.stderr and not any(tmp_path.iterdir())


def test_sweep_lists_its_experiments():
    result = subprocess.run([sys.executable, "-m", "acn_mw", "sweep", "--help"], capture_output=True, text=True)
    for name in ("scalability", "packet-loss", "perceiver-loss", "localization", "target-speed", "enra",
                 "unobserved", "beacon-area"):
        assert name in result.stdout


def test_unobserved_counts_every_counted_target_once():
    """Figs. 6.7 / 6.8: each counted target has its distance to the exit, captured or not, and
    reachable or not; a target no camera could reach is never captured."""
    import numpy as np

    from acn_mw.config.scenario import ScenarioConfig
    from acn_mw.sim.experiments.drofacn import _unobserved_run

    scenario = ScenarioConfig(grid=2, area_m=50.0, rate=0.6, duration_s=90.0, warmup_s=20.0, seed=3)
    r = _unobserved_run(scenario.model_dump_json())
    d, observed, reachable = (np.asarray(r[k]) for k in ("distance_m", "observed", "reachable"))
    assert d.size == observed.size == reachable.size > 10
    assert observed.mean() == pytest.approx(r["tar"])
    assert not (observed & ~reachable).any()
    # A straight path from a uniformly drawn salient point: distances spread over the area's width.
    assert 0 <= d.min() < 10 and 30 < d.max() <= 50 * 1.001


def test_from_csv_redraws_an_older_sweep_as_the_thesis_profile(tmp_path):
    """``acn sweep NAME --from-csv``: the plots and the page from the CSV alone, nothing run; rows
    of the sweeps made before the profile column are the thesis's profile."""
    (tmp_path / "scalability.csv").write_text(
        "grid,cameras,rate,targets,observed,tar,detection_time_mean_s,captures_per_target,load,"
        "imaging_quality_mean,duplicate_captures,wall_seconds\n"
        "2,4,0.5,273,133,0.487,40.0,1.0,0.970,0.974,0,2.8\n4,16,0.5,273,241,0.883,13.5,1.0,0.259,0.954,0,4.4\n")
    result = acn_in_process("sweep", "scalability", "--out", str(tmp_path), "--from-csv")  # the real process below
    assert result.returncode == 0, result.stderr
    for metric in ("tar", "detection_time_mean_s", "load", "imaging_quality_mean"):  # Figs. 6.3-6.6
        assert (tmp_path / f"scalability-{metric}.png").stat().st_size > 1000
    text = (tmp_path / "scalability.md").read_text()
    assert "| 4 | 16 | 0.500 | 273 | 241 | 0.883 |" in text and "| thesis |" in text
    missing = subprocess.run([sys.executable, "-m", "acn_mw", "sweep", "enra", "--out", str(tmp_path), "--from-csv"],
                             capture_output=True, text=True, timeout=120)
    assert missing.returncode == 1 and "no " in missing.stderr and "Traceback" not in missing.stderr


def test_an_unwritable_out_is_refused_before_any_run(tmp_path):
    """The runs may take hours: a --out the files cannot go to is named at once, not after them."""
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    real = subprocess.run([sys.executable, "-m", "acn_mw", "sweep", "scalability", "--out", str(blocker)],
                          capture_output=True, text=True, timeout=60)
    here = acn_in_process("sweep", "scalability", "--out", str(blocker / "sub"))  # the same command in this process
    for out, result in ((blocker, real), (blocker / "sub", here)):
        assert result.returncode == 2 and f"cannot write to --out {out}" in result.stderr
        assert "Traceback" not in result.stderr and "runs" not in result.stderr


def _shout(task: str) -> str:
    return task.upper()


def test_an_interrupted_sweep_goes_on_from_its_journal(tmp_path):
    """``run_pool(..., journal=)``: results already in the journal are not run again; a line cut
    short by a kill, or a task of another sweep, is passed over; new results are appended."""
    import json

    from acn_mw.progress import Progress
    from acn_mw.sim.experiments.common import run_pool

    journal = tmp_path / ".x.runs.jsonl"
    journal.write_text(json.dumps({"task": "b", "result": "from the journal"}) + "\n"
                       + json.dumps({"task": "z", "result": "another sweep's"}) + "\n" + '{"task": "c", "res')
    results = run_pool(_shout, ["a", "b", "c"], Progress(3, "x", enabled=False), journal=journal)
    assert results == ["A", "from the journal", "C"]
    entries = [json.loads(line) for line in journal.read_text().splitlines()[3:]]
    assert sorted((e["task"], e["result"]) for e in entries) == [("a", "A"), ("c", "C")]
    assert run_pool(_shout, ["a", "b", "c"], Progress(3, "x", enabled=False), journal=journal) == results


def test_rows_kept_from_an_older_csv_may_lack_a_column(tmp_path):
    """``--profile`` merges new rows with an older CSV's: the file has every column, a row's
    missing cell is empty (the header came from the first row, and a later row's extra column
    raised after the whole sweep had run)."""
    from acn_mw.sim.experiments.common import read_csv, write_csv

    path = write_csv(tmp_path / "x.csv", [{"grid": 2, "profile": "robust", "tar": 0.5},
                                          {"grid": 2, "profile": "thesis", "tar": 0.4, "new": 1.5}])
    assert read_csv(path) == [{"grid": 2, "profile": "robust", "tar": 0.5, "new": ""},
                              {"grid": 2, "profile": "thesis", "tar": 0.4, "new": 1.5}]
