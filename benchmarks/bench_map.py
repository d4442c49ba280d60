"""The live map's update rate in a real browser while a live network runs (issue 15).

Starts ``acn up … --map`` (router, world, n×n nodes and ``acn map``), loads the page in
Debian's headless Chromium driven by Playwright, lets the network settle, then over a
measurement window reads the page's own counters (``window.acnMap.counters``) and the map
process's CPU time and memory from /proc. Prints:

- websocket messages per second reaching the browser, and their bytes;
- wire messages per second the map heard (heartbeats, TIMs, requests, COM, captures);
- frames drawn per second — all, and those with new data (the rest animate capture flashes) —
  and the mean time the page spent drawing one;
- targets and cameras on the page, the map process's CPU (% of one core) and RSS.

With ``--screenshot FILE`` it also saves the page at the end of the window (docs/map.png is
made this way from a 3×3 run).

    .venv/bin/python benchmarks/bench_map.py --grid 6 --area 150 --rate 3
    .venv/bin/python benchmarks/bench_map.py --grid 3 --area 75 --rate 1 --screenshot docs/map.png

Needs /usr/bin/chromium (``apt-get install -y chromium``) and playwright (the test extra).
"""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from acn_mw.layer1_comm.zenoh_io.session import free_tcp_port

CHROMIUM = "/usr/bin/chromium"
FLAGS = ["--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run", "--disable-background-networking",
         "--disable-component-update", "--disable-sync"]
CLOCK_TICKS = os.sysconf("SC_CLK_TCK")
PAGE = os.sysconf("SC_PAGE_SIZE")

READ = """() => ({c: window.acnMap.counters, t: performance.now(),
                targets: document.querySelectorAll('#map .target').length,
                cameras: document.querySelectorAll('#map .camera').length,
                nodes: document.querySelectorAll('#map *').length})"""


def map_pid(router: str) -> int | None:
    """The ``acn map`` process that ``acn up --map`` started for this router."""
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            argv = (entry / "cmdline").read_bytes().split(b"\0")
        except OSError:
            continue
        if b"map" in argv and b"--router" in argv and router.encode() in argv:
            return int(entry.name)
    return None


def cpu_and_rss(pid: int) -> tuple[float, float]:
    """(CPU seconds so far, resident MiB) of a process."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    cpu = (int(fields[11]) + int(fields[12])) / CLOCK_TICKS
    rss = int(Path(f"/proc/{pid}/statm").read_text().split()[1]) * PAGE / 2**20
    return cpu, rss


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--grid", type=int, default=6)
    parser.add_argument("--area", type=float, default=150.0)
    parser.add_argument("--rate", type=float, default=3.0)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--settle", type=float, default=60.0,
                        help="seconds from the first target on the page to measuring (default 60)")
    parser.add_argument("--measure", type=float, default=30.0, help="the measurement window, s")
    parser.add_argument("--screenshot", metavar="PNG", help="save the page at the end of the window")
    parser.add_argument("--size", default="1400x860", help="browser viewport WxH (default 1400x860)")
    args = parser.parse_args()
    if not Path(CHROMIUM).exists():
        print(f"bench_map: {CHROMIUM} is missing: apt-get install -y chromium", file=sys.stderr)
        return 1
    from playwright.sync_api import sync_playwright

    width, height = (int(v) for v in args.size.split("x"))
    router = f"tcp/127.0.0.1:{free_tcp_port()}"
    duration = 10.0 + args.settle + args.measure + 30.0  # warm-up, window, slack
    work = Path(tempfile.mkdtemp(prefix="bench-map-"))
    argv = [sys.executable, "-m", "acn_mw", "up", "--grid", f"{args.grid}x{args.grid}", "--area", str(args.area),
            "--rate", str(args.rate), "--duration", str(duration), "--warmup", "10", "--seed", str(args.seed),
            "--router", router, "--workdir", str(work / "run"), "--quiet", "--map"]
    print("$ " + " ".join(argv[1:]), flush=True)
    up = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        url = ""
        while "live map at" not in url:
            url = up.stderr.readline()
            if not url:
                print("bench_map: acn up ended before the map came up", file=sys.stderr)
                return 1
        url = url.split("live map at ", 1)[1].strip()
        pid = map_pid(router)
        with sync_playwright() as pw:
            browser = pw.chromium.launch_persistent_context(
                str(work / "chromium-profile"), executable_path=CHROMIUM, headless=True, args=FLAGS,
                viewport={"width": width, "height": height})
            page = browser.new_page()
            page.goto(url)
            while not page.evaluate("document.querySelectorAll('#map .target').length"):
                time.sleep(0.5)  # the world starts time once every camera is up
            time.sleep(args.settle)
            first, cpu0 = page.evaluate(READ), cpu_and_rss(pid) if pid else None
            time.sleep(args.measure)
            last, cpu1 = page.evaluate(READ), cpu_and_rss(pid) if pid else None
            if args.screenshot:
                page.screenshot(path=args.screenshot)
            browser.close()
    finally:
        up.send_signal(signal.SIGINT)
        try:
            up.wait(60)
        except subprocess.TimeoutExpired:
            up.kill()
    span = (last["t"] - first["t"]) / 1000.0
    a, b = first["c"], last["c"]

    def rate(key: str) -> float:
        return (b[key] - a[key]) / span

    frames = b["frames"] - a["frames"]
    print(f"{args.grid}x{args.grid} cameras on {args.area:g} m, {args.rate:g} ToIs/s; window {span:.1f} s, "
          f"{args.settle:g} s after the first target")
    print(f"  websocket messages to the browser {rate('wsMessages'):7.1f} /s  ({rate('wsBytes') / 1024:.1f} KiB/s)")
    print(f"  wire messages heard by the map    {rate('wireMessages'):7.1f} /s")
    print(f"  frames drawn                      {rate('frames'):7.1f} /s  (with new data {rate('dataFrames'):.1f} /s; "
          f"{(b['renderMs'] - a['renderMs']) / max(frames, 1):.2f} ms each)")
    print(f"  on the page: {last['cameras']} cameras, {first['targets']} → {last['targets']} targets, "
          f"{last['nodes']} SVG elements")
    if cpu0 and cpu1:
        print(f"  acn map process: CPU {100 * (cpu1[0] - cpu0[0]) / span:.1f} % of one core, RSS {cpu1[1]:.0f} MiB")
    if args.screenshot:
        print(f"  screenshot: {args.screenshot}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
