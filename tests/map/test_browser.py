"""The live map in a real headless browser while a real 2×2 network runs.

``acn up`` starts router, world and four nodes; ``acn map`` listens to them; Debian's
Chromium, driven by Playwright (never a browser Playwright downloads), loads the page and the
test reads the DOM: four cameras drawn, and targets that move between two reads.
"""

import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from acn_mw.layer1_comm.zenoh_io.session import free_tcp_port, wait_for_tcp

CHROMIUM = Path("/usr/bin/chromium")
CHROMIUM_FLAGS = ["--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                  "--disable-background-networking", "--disable-component-update", "--disable-sync"]

pytestmark = [
    pytest.mark.multiprocess,
    pytest.mark.skipif(not CHROMIUM.exists(), reason="no /usr/bin/chromium: install Debian's (apt-get install -y chromium)"),
]

TARGETS = """Object.fromEntries([...document.querySelectorAll('#map .target')]
                               .map(e => [e.dataset.id, [Number(e.dataset.x), Number(e.dataset.y)]]))"""


def wait_until(page, expression: str, timeout_s: float = 30.0) -> None:
    """Poll ``expression`` in the page (Playwright's wait_for_function evaluates strings, which
    the page's Content-Security-Policy rightly refuses)."""
    deadline = time.monotonic() + timeout_s
    while not page.evaluate(expression):
        assert time.monotonic() < deadline, f"never true: {expression}"
        time.sleep(0.2)


def test_the_page_shows_four_cameras_and_moving_targets(tmp_path):
    sync_api = pytest.importorskip("playwright.sync_api", reason="playwright (the test extra) is not installed")
    router = f"tcp/127.0.0.1:{free_tcp_port()}"
    up = subprocess.Popen(
        [sys.executable, "-m", "acn_mw", "up", "--grid", "2x2", "--area", "40", "--rate", "1.5", "--duration", "40",
         "--warmup", "5", "--seed", "1", "--router", router, "--workdir", str(tmp_path / "run"), "--quiet"],
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    shown = None
    try:
        # Chromium and Playwright's driver start (~7 s here) while the network comes up.
        with sync_api.sync_playwright() as pw:
            browser = pw.chromium.launch_persistent_context(
                str(tmp_path / "chromium-profile"), executable_path=str(CHROMIUM), headless=True,
                args=CHROMIUM_FLAGS, viewport={"width": 1280, "height": 800})
            try:
                assert wait_for_tcp(router, 30), "the router never came up"
                shown = subprocess.Popen(
                    [sys.executable, "-m", "acn_mw", "map", "--router", router, "--listen", "127.0.0.1:0"],
                    stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
                url = shown.stdout.readline().strip()
                assert url.startswith("http://127.0.0.1:"), shown.stderr.read()
                page = browser.new_page()
                errors: list[str] = []
                page.on("pageerror", lambda exc: errors.append(str(exc)))
                page.goto(url)
                wait_until(page, "document.querySelectorAll('#map .camera[visibility=visible]').length === 4")
                wait_until(page, f"Object.keys({TARGETS}).length >= 2")
                first = page.evaluate(TARGETS)
                time.sleep(3.0)  # perceivers report at 1 Hz
                second = page.evaluate(TARGETS)
                cameras = page.locator("#map .camera").count()
                counted = page.text_content("#n-cameras")
                states = page.evaluate("[...document.querySelectorAll('#map .camera')].map(e => e.dataset.state)")
                counters = page.evaluate("window.acnMap.counters")
            finally:
                browser.close()
        assert errors == []
        assert cameras == 4 and counted == "4"
        assert set(states) <= {"IDLE", "MOVING", "OBSERVATION"}, states
        moved = [tid for tid in set(first) & set(second) if first[tid] != second[tid]]
        assert moved, (first, second)
        assert counters["connected"] and counters["snapshots"] == 1 and counters["wsMessages"] >= 3
        assert counters["frames"] >= 2
        shown.send_signal(signal.SIGTERM)
        assert shown.wait(15) == 0
    finally:
        if shown is not None:
            shown.kill()
            shown.wait()
        up.send_signal(signal.SIGINT)  # acn up stops router, world and nodes
        try:
            up.wait(30)
        finally:
            up.kill()
    assert up.returncode == 130, up.stderr.read()
    time.sleep(0.5)
    leftovers = subprocess.run(["pgrep", "-f", str(tmp_path / "run")], capture_output=True, text=True).stdout.split()
    assert leftovers == []
