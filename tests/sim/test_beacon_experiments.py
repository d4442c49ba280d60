"""Every beacon experiment in quick mode writes its CSV, PNG and markdown with measured values."""

import csv

import pytest

from acn_mw.sim.experiments.beacon import EXPERIMENTS, link_arrivals
from acn_mw.commands.sweep import experiments


def test_registered_with_sweep():
    assert {"beacon-area", "beacon-intensity", "beacon-duration", "beacon-accuracy", "beacon-rate"} <= set(experiments())


# beacon-duration's quick run alone costs as much as the other four: left to `pytest -m slow`.
@pytest.mark.parametrize("name", [pytest.param(n, marks=pytest.mark.slow) if n == "beacon-duration" else n
                                  for n in sorted(EXPERIMENTS)])
def test_quick_run_writes_results(tmp_path, name):
    written = EXPERIMENTS[name].run(tmp_path, True, 3)
    assert sorted(p.suffix for p in written) == [".csv", ".md", ".png"]
    rows = list(csv.DictReader(open(next(p for p in written if p.suffix == ".csv"))))
    assert rows
    md = next(p for p in written if p.suffix == ".md").read_text()
    assert f"**Thesis:** Fig. {'5.10' if name == 'beacon-rate' else '6.2'}" in md and "| " in md
    # The receiver may miss a beacon frame but never reads a wrong time.
    assert all(int(row[key]) == 0 for row in rows for key in row if key.endswith("_wrong") or key == "wrong")
    if name == "beacon-area":  # a large LED with the fixed mask decodes everything
        assert float(rows[-1]["fixed_error_rate"]) == 0.0
    elif name == "beacon-intensity":  # a bright beacon, normally exposed: every frame
        assert float(rows[-1]["normal_error_rate"]) == 0.0
    elif name == "beacon-duration":  # a bright beacon is received in about one frame period (2 s) plus the marker
        assert 2.0 <= float(rows[-1]["normal_mean_s"]) <= 5.0 and int(rows[-1]["normal_timeouts"]) == 0
    elif name == "beacon-accuracy":  # once calibrated, fixes fall within ±20 ms (half a frame)
        errors = sorted(abs(float(row["error_ms"])) for row in rows if row["estimator"] == "ours")
        assert errors and errors[len(errors) // 2] < 20.0
    elif name == "beacon-rate":  # 3.8 % off the beacon's rate, and 30 fps, exposure whole and ¼: none lost or wrong
        assert all(int(r["decoded"]) == int(r["frames_sent"]) > 0 for r in rows), rows


def test_link_keeps_order():
    import numpy as np

    capture = np.arange(2000) * 0.04
    arrival = link_arrivals(capture, np.random.default_rng(0))
    assert np.all(np.diff(arrival) > 0)
    assert np.median(arrival - capture) == pytest.approx(0.14, abs=0.01)
