"""``acn up --scene vtest``: the whole loop on real footage, on this machine (issue 13; DESIGN.md §12).

One video stands in for the world: OpenCV's ``vtest.avi`` (pedestrians on a campus, 768×576,
10 fps, 79.5 s; :func:`acn_mw.sim.sample_video.vtest_path`). The launcher starts, as separate
OS processes,

- ``acn router``;
- ``acn actuator --driver eptz`` × ``cameras``: electronic PTZ heads over that video, all at
  the overview camera's centre of projection (the only place a window into one video can look
  from), publishing their views on the frame bus;
- one ``acn-node`` per head (``kind = "ptz"``: they pan to plan; their vision tilts and zooms
  onto the target, takes the view from the frame bus, runs the HOG people detector and
  confirms a capture only with a person where the target is predicted);
- ``acn perceiver`` on the same video (MOG2 people, the ground homography of the overview's
  model, TIMs at 1 Hz);

all playing the video as live from one shared instant, and with ``--map`` the live map with
the capture store's thumbnails. It listens to the requests and capture reports itself, stops
everything after ``--duration`` (at most the video's length), and reports: ``people_tracked``
(perceiver tracks that became salient: the targets requested), ``captures_confirmed``,
``duplicate_captures`` (target ids captured more than once), ``detection_time_mean_s`` (from a
target's first request to the end of the image processing of its first confirmed capture),
what the detector cost, why captures failed, and the capture store's path.

**The overview camera's model** (:func:`overview`), fitted to the video, not surveyed: the
building's vertical edges stay vertical across the frame, so the image plane is vertical
(tilt 0) and the horizon — where people's heights go to zero — lies above the image; a
least-squares fit of 2,851 upright MOG2 boxes to 1.7 m people (frames 100–795, robust loss)
puts it 39.4 px above row 0 with the camera 6.75 m up (median height error 3.8 px). Heights
do not fix the focal length; 800 px (a 51° lens across the frame) is assumed, so distances
along the view scale with it. People then walk 9–32 m from the camera, 10 m either side.

**Imaging quality** (``--scene-quality``). ``scene`` (the default): the quality fitted to this
scene, Q = 0.75 at 45 m. ``zoom``: the heads plan with their zoom
(:mod:`acn_mw.layer2_positioning.quality`): Eq. 4.1 for the e-PTZ's wide view (768 px over
51°, l_res = 1 cm: a 20 px face up to 8.0 m) and its 8× zoom range, so the reach at q_min is
64 m and the planned zoom holds a target at 4.0 m (Q = 0.93) from 4 m to 32 m — all of
vtest's walkways. It stays the option: its live runs under load (README) are not better than
the fitted quality's, and do not settle which is. Both keep the view angle weighing little (Q = 0.75 at 200°): a
full-body close-up, not a face — the heads cannot move, and a 15° limit would leave only the
people walking straight at the overview. The e-PTZ's zoom is digital: beyond the overview's
own pixels it magnifies, it adds no detail, so the zoom model's 20 px faces at 32 m are 5 px
of the overview blown up (the confirmation is the HOG person detector, which needs the body,
not the face). The observation ends when the vision's verdict comes (``[timers]
observation_ends_at_verdict``), :data:`OBSERVATION_S` (3 s, ``--scene-observation``) only its
bound, rather than the thesis's fixed 1 s: the head tilts and zooms onto the target before the
image, and the image is judged on the node's own CPU, which the whole scene shares (see the
constant); a camera waiting out the whole time after its verdict was a camera lost to the others.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import re
import statistics
import sys
import tempfile
import threading
import time
from collections import Counter
from pathlib import Path

from acn_mw.config.base import to_toml
from acn_mw.config.node import (
    LN_075,
    ActuationSection,
    ActuatorSection,
    NetworkSection,
    NodeConfig,
    PerceiverRef,
    QualitySection,
    TimersSection,
    ZenohSection,
)
from acn_mw.config.perceiver import PerceiverConfig
from acn_mw.config.vision import CapturesSection, SeenBeforeSection, VisionSection
from acn_mw.layer0_sensing.pinhole import PinholeCamera

SCENES = ("vtest",)
PERCEIVER_ID = 1
CAMERAS = 3
VIDEO_S = 79.5
"""vtest.avi: 795 frames at 10 fps."""
LEAD_S = 12.0
"""Frame 0 is exposed this long after the launch, so that the processes are up by then (a
process that comes up later joins the video where it is, as a live camera would: the report's
``processes_up_after_s`` says when the last one was there)."""
EPTZ_ZOOM_MAX = 8.0
"""The e-PTZ heads' zoom range (``acn actuator --driver eptz``'s default zoom_max 800 steps)."""
FACE_RESOLUTION_M = 0.01
"""Eq. 4.1's l_res: 1 cm of face per pixel, a 20 × 20 cm face on 20 × 20 px (thesis §4.2.4)."""
OBSERVATION_S = 3.0
"""The cameras' ``[timers] observation_s`` (Alg. 6: capture plus image processing). A verdict
that comes after it is late: the capture fails and the person may be taken again. At 1.5 s,
live on this machine at load 6-12, 8 of 40 observations were late (0.9-2.4 s after the image);
in the 12 recordings of stops 23-24, 58 of 142 confirmed close-ups came after their
observation had ended, 46 of them by less than 1.5 s (README "Seen before")."""
SALIENT_REGION = [(-20.0, 5.0), (20.0, 5.0), (20.0, 30.0), (-20.0, 30.0)]
"""The walkways (ground m): not the building's doors and the parked cars at the top edge."""


def overview() -> PinholeCamera:
    """The overview camera of vtest.avi (see the module's docstring)."""
    return PinholeCamera(768, 576, 800.0, (0.0, 0.0, 6.75), 90.0, 0.0, cx=383.5, cy=-39.4)


def perceiver_config(video: str, zenoh: ZenohSection, network: str, start_at: float) -> PerceiverConfig:
    h = overview().ground_homography()
    return PerceiverConfig(
        id=PERCEIVER_ID, network=network, zenoh=zenoh,
        source={"kind": "file", "uri": video, "as_live": True, "start_at": start_at, "loop": False},
        homography={"matrix": h.tolist()}, detector={"kind": "motion", "min_height_px": 20.0},
        salience={"region": SALIENT_REGION})


def scene_quality(kind: str) -> QualitySection:
    """The heads' imaging quality: ``zoom`` (Eq. 4.1 at the wide view, × the zoom range) or ``scene``."""
    o = overview()
    if kind == "scene":
        return QualitySection(c1=LN_075 / 45.0**2, c2=LN_075 / 200.0**2)
    reach = o.width * FACE_RESOLUTION_M / (2 * math.tan(math.radians(o.hfov_deg) / 2))  # Eq. 4.1
    return QualitySection(c1=LN_075 / reach**2, c2=LN_075 / 200.0**2, zoom_max=EPTZ_ZOOM_MAX)


def node_config(camera_id: int, zenoh: ZenohSection, network: str, actuator: str, captures: str | None,
                quality: str = "scene", aim_zoom: str = "fill", seen_before: bool = True,
                observation_s: float = OBSERVATION_S, ends_at_verdict: bool = True) -> NodeConfig:
    o = overview()
    return NodeConfig(
        id=camera_id, network=network, zenoh=zenoh,
        actuation=ActuationSection(kind="ptz", center=(o.position[0], o.position[1]), actuation_radius_m=45.0,
                                   pan_rate_deg_s=90.0),
        quality=scene_quality(quality),
        timers=TimersSection(observation_s=observation_s, observation_ends_at_verdict=ends_at_verdict),
        network_reach=NetworkSection(transmission_range_m=10.0, cell_size_m=10.0),
        actuator=ActuatorSection(driver="eptz", address=actuator),
        vision=VisionSection(hfov_deg=o.hfov_deg, aim_zoom=aim_zoom),
        captures=CapturesSection(dir=captures),
        seen_before=SeenBeforeSection(enabled=seen_before),
        perceivers=[PerceiverRef(id=PERCEIVER_ID, position=(0.0, 20.0), sensing_radius_m=40.0)],
    )


def eptz_argv(camera_id: int, video: str, listen: str, router: str, network: str, start_at: float) -> list[str]:
    o = overview()
    x, y, z = o.position
    return ["actuator", "--driver", "eptz", "--listen", listen, "--video", video, "--camera-id", str(camera_id),
            "--router", router, "--network", network, "--position", f"{x},{y},{z}", "--pan-zero-heading",
            f"{o.heading_deg}", "--hfov", f"{o.hfov_deg:.6f}", "--principal", f"{o.cx},{o.cy}",
            "--overview-tilt", f"{o.tilt_deg}", "--start-at", f"{start_at:.3f}", "--pan-rate", "90"]


# --- listening to the network -------------------------------------------------------------------


class Listener:
    """The launcher's own Zenoh client: first request per target, every capture report."""

    def __init__(self, router: str, network: str):
        import zenoh

        from acn_mw.layer1_comm.zenoh_io.session import zenoh_config

        self.first_request: dict[int, int] = {}  # target → t_occ (ms since midnight) of its first request
        self.reports: list[tuple[float, object]] = []
        self.bad = 0
        self._lock = threading.Lock()
        self.session = zenoh.open(zenoh_config("client", connect=[router]))
        self._subs = [self.session.declare_subscriber(f"acn/{network}/tr/*", self._request),
                      self.session.declare_subscriber(f"acn/{network}/capture/*", self._report)]

    def _request(self, sample) -> None:
        from acn_mw.layer1_comm.wire import TIM, DecodeError

        try:
            tim = TIM.decode(sample.payload.to_bytes())
        except DecodeError:
            self.bad += 1
            return
        with self._lock:
            self.first_request.setdefault(tim.target_id, tim.t_occ_ms)

    def _report(self, sample) -> None:
        from acn_mw.layer1_comm.messages import CaptureReport
        from acn_mw.layer1_comm.wire import DecodeError

        try:
            report = CaptureReport.decode(sample.payload.to_bytes())
        except DecodeError:
            self.bad += 1
            return
        with self._lock:
            self.reports.append((time.monotonic(), report))

    def close(self) -> None:
        for sub in self._subs:
            sub.undeclare()
        self.session.close()


def scene_report(listener: Listener, perceiver_stats: dict, node_stats: list[dict], store: str,
                 duration_s: float, cameras: int, video: str, wall_s: float, quality: str = "scene") -> dict:
    from acn_mw.capture_store import list_captures
    from acn_mw.layer1_comm.wire import MS_PER_DAY

    confirmed = [r for _, r in listener.reports if r.success and r.seen_before is None]
    suppressed = [r for _, r in listener.reports if r.success and r.seen_before is not None]
    per_target = Counter(r.target_id for r in confirmed)
    detection = []
    seen_first: set[int] = set()
    for r in sorted(confirmed, key=lambda r: r.timestamp_ms):
        if r.target_id in seen_first or r.target_id not in listener.first_request:
            continue
        seen_first.add(r.target_id)
        gap = (r.timestamp_ms - listener.first_request[r.target_id]) % MS_PER_DAY
        detection.append(gap / 1000.0)
    reasons: Counter[str] = Counter()
    detect_ms, observing = [], []
    for stats in node_stats:
        vision = stats.get("vision") or {}
        for key, value in vision.items():
            if isinstance(value, int) and key not in ("frames_received",):
                reasons[key] += value
        if vision.get("detect_ms_mean") is not None:
            detect_ms.append((vision["detect_ms_mean"], vision.get("detections_run", 0)))
        if vision.get("observing_ms_mean") is not None:
            observing.append((vision["observing_ms_mean"], vision["observations_ended"]))
    try:
        stored = list_captures(store)
    except OSError:
        stored = []
    runs = sum(n for _, n in detect_ms)
    people = perceiver_stats.get("tracks_salient", len(listener.first_request))
    return {
        "scene": "vtest", "video": video, "cameras": cameras, "duration_s": duration_s, "quality": quality,
        "people_tracked": people,
        "targets_requested": len(listener.first_request),
        "captures_attempted": len(listener.reports),
        "captures_confirmed": len(confirmed),
        "targets_captured": len(per_target),
        "duplicate_captures": sum(1 for n in per_target.values() if n > 1),
        "duplicate_target_ids": sorted(t for t, n in per_target.items() if n > 1),
        "suppressed_seen_before": len(suppressed),
        "seen_before_pairs": sorted([r.target_id, r.seen_before] for r in suppressed),
        "captured_share": round(len(per_target) / people, 3) if people else 0.0,
        "detection_time_mean_s": round(statistics.fmean(detection), 3) if detection else None,
        "detection_time_std_s": round(statistics.pstdev(detection), 3) if len(detection) > 1 else None,
        "detector_ms_per_confirmation": round(sum(m * n for m, n in detect_ms) / runs, 2) if runs else None,
        "observation": dict(sorted(reasons.items())),
        "observing_s_mean": round(sum(m * n for m, n in observing) / 1000 / ended, 3)
        if (ended := sum(n for _, n in observing)) else None,
        "capture_store": str(store),
        "close_ups_stored": len(stored),
        "perceiver": perceiver_stats,
        "bad_messages": listener.bad,
        "wall_seconds": round(wall_s, 1),
    }


def summary(report: dict) -> str:
    dt = report["detection_time_mean_s"]
    return (
        f"vtest scene: {report['cameras']} e-PTZ cameras over {report['video']}, {report['duration_s']:g} s, "
        f"quality {report['quality']}\n"
        f"  people tracked {report['people_tracked']}, captured {report['targets_captured']} "
        f"({100 * report['captured_share']:.0f} %), captures confirmed {report['captures_confirmed']} of "
        f"{report['captures_attempted']}, duplicates {report['duplicate_captures']}, seen before (not stored) "
        f"{report['suppressed_seen_before']}\n"
        f"  detection time {'-' if dt is None else f'{dt:.2f} s'}, detector "
        f"{report['detector_ms_per_confirmation'] or '-'} ms per confirmation\n"
        f"  {report['close_ups_stored']} close-ups in {report['capture_store']} "
        f"(acn captures {report['capture_store']} --contact-sheet sheet.png)"
    )


# --- the launcher --------------------------------------------------------------------------------


def run_scene(args: argparse.Namespace, cameras: int = CAMERAS) -> int:
    """``acn up --scene NAME``: start, wait, stop, report (exit 0 only on a clean run)."""
    from acn_mw.commands.up import UNIX_PATH_MAX, Child, _fail, _stop
    from acn_mw.config.node import NAME_PATTERN
    from acn_mw.layer0_sensing.live import HostClock
    from acn_mw.layer1_comm.zenoh_io.session import free_tcp_port, wait_for_tcp
    from acn_mw.sim.sample_video import SampleUnavailable, vtest_path

    if args.scene not in SCENES:
        print(f"acn up: --scene {args.scene!r}: the scenes are {', '.join(SCENES)}", file=sys.stderr)
        return 2
    if not re.match(NAME_PATTERN, args.network):
        print(f"acn up: --network {args.network!r}: use letters, digits, '_' or '-'", file=sys.stderr)
        return 2
    duration = args.scn_duration_s if args.scn_duration_s is not None else VIDEO_S - 1.0
    if not 5.0 <= duration <= VIDEO_S:
        print(f"acn up: --duration {duration:g}: the vtest scene runs 5 … {VIDEO_S:g} s (the video's length)",
              file=sys.stderr)
        return 2
    observation_s = OBSERVATION_S if args.scene_observation is None else args.scene_observation
    if not 0.5 <= observation_s <= 10.0:
        print(f"acn up: --scene-observation {observation_s:g}: from 0.5 to 10 s", file=sys.stderr)
        return 2
    try:
        video = str(vtest_path())
    except SampleUnavailable as exc:
        print(f"acn up: --scene vtest: {exc}", file=sys.stderr)
        return 1
    router = args.router or f"tcp/127.0.0.1:{free_tcp_port()}"
    try:
        zenoh = ZenohSection(connect=[router])
    except ValueError as exc:
        print(f"acn up: --router: {exc}", file=sys.stderr)
        return 2
    temporary = args.workdir is None
    workdir = Path(args.workdir or tempfile.mkdtemp(prefix="acn-scene-"))
    workdir.mkdir(parents=True, exist_ok=True)
    store = Path(args.captures) if args.captures else workdir / "captures"
    try:
        store.mkdir(parents=True, exist_ok=True)
        probe = store / f".probe.{os.getpid()}"
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as exc:
        print(f"acn up: --captures {store}: cannot write there ({exc.strerror or exc})", file=sys.stderr)
        return 2
    start_at = HostClock().now() + LEAD_S  # host seconds since midnight (past 86,400 after midnight)
    sockets = [str(workdir / f"eptz{k}.sock") for k in range(cameras)]
    if any(len(p) > UNIX_PATH_MAX for p in sockets):
        sockets = [f"127.0.0.1:{free_tcp_port()}" for _ in range(cameras)]
    for k in range(cameras):
        cfg = node_config(k, zenoh, args.network, sockets[k], str(store), args.scene_quality,
                          args.scene_zoom, args.scene_seen_before == "on", observation_s)
        (workdir / f"cam{k}.toml").write_text(to_toml(cfg.model_dump(mode="json"), f"vtest scene: camera {k}"),
                                              encoding="utf-8")
    pcfg = perceiver_config(video, zenoh, args.network, start_at % 86400.0)
    (workdir / "perceiver.toml").write_text(to_toml(pcfg.model_dump(mode="json"), "vtest scene: the perceiver"),
                                            encoding="utf-8")
    python = sys.executable
    print(f"acn up: vtest scene, {cameras} e-PTZ cameras and a perceiver on {video}, {duration:g} s, router {router}, "
          f"logs in {workdir}, close-ups in {store}", file=sys.stderr)
    children: list[Child] = []
    listener: Listener | None = None
    started = time.monotonic()
    try:
        router_proc = Child("router", [python, "-m", "acn_mw", "router", "--listen", router], workdir / "router.log")
        children.append(router_proc)
        if not wait_for_tcp(router, 15.0) or not router_proc.alive():
            return _fail(children, router_proc, "the router did not come up")
        listener = Listener(router, args.network)
        heads = [Child(f"e-PTZ {k}", [python, "-m", "acn_mw", *eptz_argv(k, video, sockets[k], router, args.network,
                                                                           start_at % 86400.0)], workdir / f"eptz{k}.log")
                 for k in range(cameras)]
        children.extend(heads)
        maps: list[Child] = []
        if args.map:
            listen = f"127.0.0.1:{free_tcp_port()}"
            maps.append(Child("map", [python, "-m", "acn_mw", "map", "--router", router, "--network", args.network,
                                      "--listen", listen, "--captures", str(store)], workdir / "map.log"))
            children.extend(maps)
            if not wait_for_tcp(f"tcp/{listen}", 15.0) or not maps[0].alive():
                return _fail(children, maps[0], "did not come up")
            print(f"acn up: live map at http://{listen}/", file=sys.stderr, flush=True)
        nodes = [Child(f"node {k}", [python, "-m", "acn_mw.commands.node", "--id", str(k), "--config",
                                     str(workdir / f"cam{k}.toml"), "--stats", str(workdir / f"cam{k}.stats.json")],
                       workdir / f"cam{k}.log") for k in range(cameras)]
        children.extend(nodes)
        perceiver = Child("perceiver", [python, "-m", "acn_mw", "perceiver", "--id", str(PERCEIVER_ID), "--config",
                                        str(workdir / "perceiver.toml"), "--stats",
                                        str(workdir / "perceiver.stats.json")], workdir / "perceiver.log")
        children.append(perceiver)
        ready = {child: marker for child, marker in [*((h, "serving the eptz drive") for h in heads),
                                                     *((n, "acn.node: started") for n in nodes),
                                                     (perceiver, "publishing on")]}
        host = HostClock()
        last_shown = -1
        while host.now() < start_at + duration:
            for child in [router_proc, *heads, *nodes, perceiver]:
                if not child.alive():
                    return _fail(children, child, f"exited early with code {child.proc.returncode}")
            for child, marker in list(ready.items()):
                if marker in child.tail(40):
                    del ready[child]
                    if not ready:
                        late = host.now() - start_at
                        print(f"acn up: every process is up, {late:+.1f} s from the video's start", file=sys.stderr)
            elapsed = int(host.now() - start_at)
            if not args.quiet and elapsed >= 0 and elapsed != last_shown and elapsed % 10 == 0:
                confirmed = sum(1 for _, r in list(listener.reports) if r.success)
                print(f"acn up: {elapsed} s of video, {len(listener.first_request)} people requested, {confirmed} "
                      f"captures confirmed", file=sys.stderr)
                last_shown = elapsed
            time.sleep(0.2)
        up_after_s = None if ready else round(late, 1)
        codes = _stop([perceiver])
        time.sleep(observation_s + 0.5)  # the observations under way finish and are reported
        codes.update(_stop(nodes))
        codes.update(_stop(maps))
        codes.update(_stop(heads))
        listener.close()
        heard, listener = listener, None
        codes.update(_stop([router_proc]))
    except KeyboardInterrupt:
        _stop(list(reversed(children)))
        print(f"acn up: interrupted; every process stopped; logs in {workdir}", file=sys.stderr)
        return 130
    finally:
        if listener is not None:  # a failed start: _fail stopped the children
            listener.close()
    perceiver_stats = _read_json(workdir / "perceiver.stats.json")
    node_stats = [_read_json(workdir / f"cam{k}.stats.json") for k in range(cameras)]
    report = scene_report(heard, perceiver_stats, node_stats, str(store), duration, cameras, video,
                          time.monotonic() - started, args.scene_quality)
    report["processes_up_after_s"] = up_after_s
    report["aim_zoom"] = args.scene_zoom
    report["seen_before_gate"] = args.scene_seen_before
    report["observation_s"] = observation_s
    text = json.dumps(report, indent=2)
    if args.report:
        Path(args.report).write_text(text + "\n", encoding="utf-8")
    print(text if args.json else summary(report))
    unclean = {name: code for name, code in codes.items() if code != 0}
    if unclean:
        print(f"acn up: these did not exit cleanly: {unclean}; logs in {workdir}", file=sys.stderr)
        return 1
    if temporary and args.captures:
        import shutil

        shutil.rmtree(workdir, ignore_errors=True)
    elif temporary:
        print(f"acn up: kept {workdir} (it holds the close-ups)", file=sys.stderr)
    return 0


def _read_json(path: Path) -> dict:
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return {}
    return data if isinstance(data, dict) else {}
