"""``acn up``'s live summary and ``--metrics``: the lines a user watching a run sees, and every
node's Prometheus page scraped over real HTTP while the network runs."""

import json
import os
import re
import select
import subprocess
import sys
import threading
import time
import urllib.request

import pytest
from prometheus_client.parser import text_string_to_metric_families

from acn_mw.commands.up import LiveSummary, summary_line

STATUS = {"t": 41.0, "duration_s": 90.0, "warmup_s": 20.0, "cameras": 9, "cameras_up": 9, "captures": 7,
          "failed_captures": 1, "targets_seen": 12, "targets_left": 4, "observed_left": 3, "tar": 0.75,
          "duplicate_captures": 0}


def test_summary_line_says_captures_targets_and_tar_so_far():
    assert summary_line(3.2, None) == "acn up: 3 s, starting"
    waiting = dict(STATUS, t=0.0, cameras_up=5)
    assert summary_line(8.0, waiting) == "acn up: 8 s, 5 of 9 cameras up"
    assert summary_line(50.0, STATUS) == ("acn up: 41/90 s · captures 7 (1 failed, 0 duplicate) · targets seen 12 · "
                                          "TAR so far 0.750 (3 of 4 that left)")
    early = dict(STATUS, t=12.0, targets_left=0, observed_left=0, tar=None)
    assert "12/90 s (warm-up)" in summary_line(20.0, early) and "TAR so far – (none has left yet)" in \
        summary_line(20.0, early)


def test_on_a_terminal_the_line_is_redrawn_in_place():
    master, slave = os.openpty()
    stream = os.fdopen(slave, "w", encoding="utf-8")
    try:
        live = LiveSummary(stream)
        assert live.tty
        live.update(1.0, None)
        live.update(1.2, None)  # unchanged: not redrawn
        live.say("acn up: node 0 metrics at http://127.0.0.1:1/metrics")
        live.update(30.0, STATUS)
        live.close()
        chunks = []
        while select.select([master], [], [], 0.5)[0]:  # a pty hands over what it holds in pieces
            chunks.append(os.read(master, 65536))
        out = b"".join(chunks).decode()
    finally:
        stream.close()
        os.close(master)
    assert out.count("acn up: 1 s, starting") == 2  # drawn once, redrawn below the line that was said
    assert "\r\x1b[Kacn up: node 0 metrics at http://127.0.0.1:1/metrics" in out
    assert out.endswith("TAR so far 0.750 (3 of 4 that left)\x1b[K\r\n")  # the pty turns \n into \r\n


def test_in_a_log_a_line_every_ten_seconds(tmp_path):
    with (tmp_path / "log").open("w") as stream:
        live = LiveSummary(stream)
        for k in range(26):
            live.update(k, STATUS)
        live.close()
    assert (tmp_path / "log").read_text().count("captures 7") == 2  # at 10 s and 20 s


@pytest.mark.slow
@pytest.mark.multiprocess
def test_up_with_metrics_prints_urls_and_a_live_summary(tmp_path):
    argv = [sys.executable, "-m", "acn_mw", "up", "--grid", "2x2", "--area", "40", "--rate", "1.5",
            "--duration", "24", "--warmup", "0", "--seed", "3", "--workdir", str(tmp_path / "run"),
            "--metrics", "--json", "--network", "tm"]
    up = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    lines: list[str] = []
    reader = threading.Thread(target=lambda: lines.extend(iter(up.stderr.readline, "")), daemon=True)
    reader.start()
    urls: dict[int, str] = {}
    scrapes: list[dict] = []
    deadline = time.monotonic() + 150
    while up.poll() is None and time.monotonic() < deadline:
        for line in list(lines):
            m = re.match(r"acn up: node (\d+) metrics at (http://127\.0\.0\.1:\d+/metrics)$", line.strip())
            if m:
                urls[int(m[1])] = m[2]
        if len(urls) == 4 and len(scrapes) < 2 and any("captures" in line for line in lines):
            scrapes.append(scrape(urls[0]))
            time.sleep(5.0)
        time.sleep(0.2)
    out, _ = up.communicate(timeout=60)
    reader.join(10)
    assert up.returncode == 0, "".join(lines)
    assert sorted(urls) == [0, 1, 2, 3]
    summaries = [line for line in lines if re.match(r"acn up: \d+/24 s · captures \d+ \(\d+ failed, \d+ duplicate\) "
                                                    r"· targets seen \d+ · TAR so far ", line)]
    assert summaries, "".join(lines)
    assert len(scrapes) == 2
    first, second = scrapes
    assert first[("acn_node_info", (("camera", "0"), ("driver", "sim"), ("kind", "mobile"), ("network", "tm")))] == 1
    for key in [("acn_messages_received_total", (("channel", "hb"),)), ("acn_scheduler_runs_total", ()),
                ("acn_drive_command_seconds_count", (("op", "query"),))]:
        assert second.get(key, 0) > first.get(key, 0), key
    assert second[("acn_neighbours", ())] == 3
    report = json.loads(out)
    assert report["duplicate_captures"] == 0 and report["scenario"]["duration_s"] == 24


def scrape(url: str) -> dict:
    with urllib.request.urlopen(url, timeout=10) as response:
        text = response.read().decode()
    return {(s.name, tuple(sorted(s.labels.items()))): s.value
            for family in text_string_to_metric_families(text) for s in family.samples}
