"""``acn sweep`` for the DRofACN experiments, in quick mode, as a user runs it."""

import csv
import subprocess
import sys

import pytest


@pytest.mark.parametrize("name", ["packet-loss"])
def test_quick_sweep_writes_csv_png_and_markdown(tmp_path, name):
    result = subprocess.run([sys.executable, "-m", "acn_mw", "sweep", name, "--out", str(tmp_path), "--quick"],
                            capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    rows = list(csv.DictReader((tmp_path / f"{name}.csv").open()))
    assert len(rows) == 4 and {r["loss_c2c"] for r in rows} == {"0.0", "1.0"}
    by = {(r["grid"], r["loss_c2c"]): r for r in rows}
    # Total loss costs captures twice: the sweep measures the effect it is about.
    assert float(by[("4", "1.0")]["captures_per_target"]) > float(by[("4", "0.0")]["captures_per_target"]) == 1.0
    assert (tmp_path / f"{name}-tar.png").stat().st_size > 1000
    text = (tmp_path / f"{name}.md").read_text()
    assert "Fig. 6.9" in text and "| grid |" in text


def test_sweep_lists_its_experiments():
    result = subprocess.run([sys.executable, "-m", "acn_mw", "sweep", "--help"], capture_output=True, text=True)
    for name in ("scalability", "packet-loss", "perceiver-loss", "localization", "target-speed", "enra",
                 "beacon-area"):
        assert name in result.stdout
