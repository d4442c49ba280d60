"""One person, one target id? The perceiver's re-identification, counted against ground truth (issue 13).

    python benchmarks/bench_reid.py [--seconds 60] [--people 16] [--seeds 1 2 3] [--fps 10] [--carts N]
                                    [--tracker KEY=VALUE …] [--vtest [--every K …]] [--gate [--look stripes|body|box] [--delay S] [--looks H …] [--windows S …] [--set KEY=VALUE …]]

A track that breaks (a person hidden behind a panel or another person for longer than the
tracker's ``max_coast_s``) comes back as a new track. Unless the perceiver hands the lost
track's target id to it, the cameras see a new target and capture the same person again
(Theorem 2 is exactly-once per target id, not per person).

**Rendered crowd** (:func:`acn_mw.sim.people_video.crowd_scene`, CIF at ``--fps``, the real
motion detector and :class:`~acn_mw.perceiver.core.PerceiverCore`): every request (TIM) is
matched to the nearest walker at its t_occ (within 1.5 m), and each target id to the walker
most of its requests are about. Printed per re-identification mode — ``off``
(``reassociate_s = 0``), ``previous`` (position and time within 3 s and 1.5 m, no colours:
close to the gate before the colours came, which had no uncertainty gate), ``position`` (the
default gates of time and position, no colours: ``reassociate_look = 1``), ``appearance``
(position, time and the colour histogram: the default):

- ``people``: walkers requested at least once; ``ids``: target ids requested;
- ``people_multi_id``: walkers requested under more than one target id — each one a person
  the network would capture more than once (``extra_ids``: how many ids beyond the first);
- ``ids_mixed``: ids whose requests are about more than one walker (≥ 20 % of them about
  another one) — a hand-over to the wrong person, who then goes uncaptured;
- ``handovers``: ids handed over by the perceiver (``PerceiverCore.reassociated``);
- ``merged``: tracks merged into another of the same person (``PerceiverCore.merged``; the
  ``merge`` mode is the default, the others have ``merge_m = 0``);
- the wrong hand-overs per mechanism (:func:`handed_over`; each track's detections matched to
  the nearest walker): ``swapped`` — a track on one walker for 5 detections in a row and more,
  then on another (the tracker's own association: a coasting track picking up someone else,
  two walkers crossing); ``wrong_reassociation`` and ``wrong_merge`` — a track that took over a
  target id on another walker than the track it took it from. ``tracked_by_position`` is the
  default with the tracker's look gate off (``associate_look = 1``).

``--tracker KEY=VALUE …``: ``[tracker]`` settings for every mode (e.g. ``one_person_m=0.95``).

``--carts N``: N of each crowd's walkers push a trolley (a second blob beside the person).

``--gate``: the cameras' "seen before" gate (:mod:`acn_mw.layer2_positioning.seen_before`)
behind the perceiver (``--mode``: one of the modes above, default ``merge``, the default
perceiver; ``off`` is a perceiver that never re-identifies, as a loaded live one that skips
frames more often fails to), against ground truth. Every target id the perceiver requests is
captured once, ``--delay`` s after its first request (its last request if it ends sooner):
the walker it is about then (nearest to the request, within 1.5 m) is cut out of the rendered
frame (his box through the overview camera), his colour histogram taken as a camera's vision
takes it (``--look stripes``: :func:`~acn_mw.layer0_sensing.people.stripes_look`, the default, the
upper and the lower body apart; ``body``: :func:`~acn_mw.layer0_sensing.people.body_look`;
``box``: :func:`~acn_mw.layer0_sensing.people.box_look`, the box's colours), and his position is the request's
extrapolated to that instant (the perceiver's localisation error included). In time order,
each capture goes through the gate. Printed, for no gate and for each ``--looks`` ×
``--windows`` setting: ``stored`` close-ups, ``people_twice`` (walkers stored more than once —
the goal is 0), ``suppressed``, ``wrong`` (suppressed as someone they are not: the lookalikes
the gate must not eat) and ``lost`` (walkers captured but never stored, all their captures
eaten by wrong matches).

``--vtest``: the same modes on OpenCV's vtest.avi (the scene's perceiver config; no ground
truth: ids requested and hand-overs only — compare with the contact sheet by eye).
"""

from __future__ import annotations

import argparse
import math
import time
from collections import Counter, defaultdict
from dataclasses import replace

import cv2
import numpy as np

from acn_mw.config.perceiver import PerceiverConfig
from acn_mw.layer0_sensing.people import MotionDetector
from acn_mw.layer2_positioning.homography import GroundHomography
from acn_mw.perceiver.core import PerceiverCore
from acn_mw.sim.people_video import crowd_scene, identities

FPS = 10.0
T0 = 1000.0
MODES = {"off": {"reassociate_s": 0.0, "merge_m": 0.0},
         "previous": {"reassociate_s": 3.0, "reassociate_m": 1.5, "reassociate_look": 1.0, "merge_m": 0.0},
         "position": {"reassociate_look": 1.0, "merge_m": 0.0}, "appearance": {"merge_m": 0.0},
         "tracked_by_position": {"associate_look": 1.0}, "merge": {}}


def detect_crowd(seconds: float, people: int, seed: int, fps: float = FPS, carts: int = 0) -> tuple[list[list], object]:
    """The motion detector's detections in each frame of a rendered crowd, and the crowd."""
    scene = crowd_scene(seconds, people, seed=seed, carts=carts)
    rng = np.random.default_rng(seed + 100)
    detector = MotionDetector(fps=fps)
    return [detector.detect(scene.render(k / fps, rng)) for k in range(int(seconds * fps))], scene


class Watched(PerceiverCore):
    """The perceiver's core, noting which track took over which target id and how, and where
    each track's detections were (``watch``: a scene whose walkers they are matched to)."""

    def __init__(self, *args, scene=None, **kwargs):
        super().__init__(*args, **kwargs)
        self.scene = scene
        self.how: dict[int, str] = {}  # track → how it came to carry another's target id
        self.carriers: dict[int, list[int]] = defaultdict(list)  # target id → the tracks that carried it, in turn
        self.walkers: dict[int, list[int]] = defaultdict(list)  # track → the walker of each of its detections

    def _absorb(self, younger, older) -> None:
        self.how.setdefault(younger.id, "merge")
        super()._absorb(younger, older)

    def _reassociate(self, t, track) -> None:
        before = self.reassociated
        super()._reassociate(t, track)
        if self.reassociated > before:
            self.how[track.id] = "reassociation"

    def watch(self, t: float) -> None:
        truth = self.scene.truth(t)
        for track in self.tracker.tracks:
            carriers = self.carriers[self.target_id(track)]
            if not carriers or carriers[-1] != track.id:
                carriers.append(track.id)
            if track.detection is None or not truth:
                continue
            x, y = track.filter.x[:2]
            k, d = min(((k, math.hypot(x - px, y - py)) for k, (px, py) in truth.items()), key=lambda a: a[1])
            self.walkers[track.id].append(k if d <= 1.5 else -1)


def run(found: list[list], cfg: PerceiverConfig, fps: float = FPS, scene=None) -> tuple[PerceiverCore, list]:
    """The perceiver's core over the detections of each frame; its requests with their video
    times. With ``scene``, the core is :class:`Watched` against its walkers."""
    core = Watched(cfg, GroundHomography(cfg.homography.matrix), scene=scene)
    sent = []
    for k, detections in enumerate(found):
        core.on_frame(T0 + k / fps, detections)
        sent.extend((k / fps, tim) for tim in core.requests())
        if scene is not None:
            core.watch(k / fps)
    return core, sent


RUN = 5
"""Detections in a row of one walker that count as the track being on him."""


def handed_over(core: Watched, sent: list) -> Counter:
    """Wrong hand-overs of the requested target ids, per mechanism, against the walkers:
    ``swapped`` — a track itself on one walker for :data:`RUN` detections and more, then on
    another (the tracker's own association, two walkers crossing or a coasting track picking up
    someone else); ``wrong_reassociation``, ``wrong_merge`` — a track that took over a target id
    (re-identification, merging) on another walker than the track it took it from."""
    requested = {tim.target_id for _, tim in sent}
    out: Counter = Counter()

    def runs(track: int) -> list[int]:
        out: list[list[int]] = []
        for w in core.walkers[track]:
            if w < 0:
                continue
            if out and out[-1][0] == w:
                out[-1][1] += 1
            else:
                out.append([w, 1])
        return [w for w, n in out if n >= RUN]

    tracks: set[int] = set()
    for target in requested:
        carriers = core.carriers[target]
        tracks.update(carriers)
        for giver, taker in zip(carriers, carriers[1:]):
            before, after = runs(giver), runs(taker)
            if before and after and before[-1] != after[0]:
                out[f"wrong_{core.how.get(taker, 'merge')}"] += 1
    for track in tracks:
        walkers = runs(track)
        out["swapped"] += sum(1 for a, b in zip(walkers, walkers[1:]) if a != b)
    return out


def crowd(args: argparse.Namespace) -> None:
    totals: dict[str, Counter] = {mode: Counter() for mode in MODES}
    for seed in args.seeds:
        found, scene = detect_crowd(args.seconds, args.people, seed, args.fps, args.carts)
        for mode, change in MODES.items():
            cfg = PerceiverConfig.model_validate({"id": 1, "f_p_hz": 1.0, "source": {"uri": "crowd.avi"},
                                                  "homography": {"matrix": scene.camera.homography.tolist()},
                                                  "tracker": {**args.tracker, **change}})
            start = time.perf_counter()
            core, sent = run(found, cfg, args.fps, scene)
            s = identities(sent, scene)
            s["handovers"] = core.reassociated
            s["merged"] = core.merged
            s |= {k: handed_over(core, sent)[k] for k in WRONG_KEYS}
            totals[mode].update(s)
            print(f"seed {seed} {mode:>10}: " + ", ".join(f"{k} {v}" for k, v in s.items())
                  + f" ({time.perf_counter() - start:.1f} s)", flush=True)
    print(f"crowd: {len(args.seeds)} seeds × {args.people} walkers ({args.carts} pushing a trolley) × "
          f"{args.seconds:g} s at {args.fps:g} fps, totals:")
    for mode, c in totals.items():
        print(f"  {mode:>10}: " + ", ".join(f"{k} {c[k]}" for k in ("people", "ids", "people_multi_id", "extra_ids",
                                                                      "ids_mixed", "ids_not_a_person", "handovers",
                                                                      "merged") + WRONG_KEYS))


WRONG_KEYS = ("swapped", "wrong_reassociation", "wrong_merge")


def captures(sent: list, scene, fps: float, delay: float, seed: int,
             look_of=None) -> list[tuple[float, int, int, tuple, tuple]]:
    """One capture per target id, ``delay`` s after its first request: (time s, id, walker,
    (x, y) the request extrapolated, look: ``look_of(image, box)``, default stripes_look)."""
    from acn_mw.layer0_sensing.people import stripes_look
    from acn_mw.sim.people_video import PERSON_HEIGHT_M, PERSON_WIDTH_M

    by_id: dict[int, list] = {}
    for t, tim in sent:
        by_id.setdefault(tim.target_id, []).append((t, tim))
    rng = np.random.default_rng(seed + 200)
    out = []
    for tid, requests in sorted(by_id.items()):
        t = min(requests[0][0] + delay, requests[-1][0])
        t = round(t * fps) / fps
        t0, tim = max((r for r in requests if r[0] <= t + 1e-9), key=lambda r: r[0])
        x = tim.x_mm / 1000 + tim.vx_mm_s / 1000 * (t - t0)
        y = tim.y_mm / 1000 + tim.vy_mm_s / 1000 * (t - t0)
        truth = scene.truth(t)
        if not truth:
            continue
        k, d = min(((k, math.hypot(x - px, y - py)) for k, (px, py) in truth.items()), key=lambda a: a[1])
        if d > 1.5:
            continue  # not a person: no camera would confirm it
        px, py = truth[k]
        (foot, head, chest), _ = scene.camera.project(np.array([[px, py, 0.0], [px, py, PERSON_HEIGHT_M],
                                                                [px, py, 0.65 * PERSON_HEIGHT_M]]))
        h = foot[1] - head[1]
        w = h * PERSON_WIDTH_M / PERSON_HEIGHT_M
        # a detector's box stands upright around the body, centred on the chest (the view's
        # perspective leans the drawn walker: his head is not above his feet)
        look = (look_of or stripes_look)(scene.render(t, rng), (chest[0] - w / 2, head[1], w, h))
        out.append((t, tid, k, (x, y), look))
    return sorted(out)


def gated(caught: list, sent: list, settings) -> Counter:
    """The captures through one gate (``settings`` None: no gate), which hears the requests
    too, counted against the walkers."""
    from acn_mw.layer2_positioning.seen_before import SeenBefore, Sighting
    from acn_mw.layer1_comm.wire import timestamp_ms

    gate = SeenBefore(settings) if settings is not None else None
    walker_of: dict[int, int] = {}  # person (first target id) → walker
    stored: Counter = Counter()
    captured: set[int] = set()
    c: Counter = Counter()
    heard = iter(sent)
    pending = next(heard, None)
    for t, tid, walker, (x, y), look in caught:
        while pending is not None and pending[0] <= t + 1e-9:
            if gate is not None:
                gate.requested(pending[0], replace(pending[1], t_occ_ms=timestamp_ms(pending[0])))
            pending = next(heard, None)
        captured.add(walker)
        match = gate.match(t, tid, x, y, t, look) if gate is not None and look else None
        if match is None:
            stored[walker] += 1
            walker_of[tid] = walker
            if gate is not None and look:
                gate.heard(t, Sighting(tid, 0, x, y, t, np.asarray(look)))
            continue
        c["suppressed"] += 1
        c["wrong"] += walker_of[match.person] != walker
        gate.heard(t, Sighting(tid, 0, x, y, t, np.asarray(look)), match.person)
    c["stored"] = sum(stored.values())
    c["people_twice"] = sum(1 for n in stored.values() if n > 1)
    c["lost"] = len(captured - set(stored))
    c["people"] = len(captured)
    return c


def gate(args: argparse.Namespace) -> None:
    from acn_mw.config.vision import SeenBeforeSection

    changes = dict(item.split("=", 1) for item in args.set)
    settings = {"none": None} | {f"look {h:g} window {w:g} s": SeenBeforeSection.model_validate(
        {"appearance": args.look, **changes, "look": h, "window_s": w}) for w in args.windows for h in args.looks}
    totals = {name: Counter() for name in settings}
    for seed in args.seeds:
        found, scene = detect_crowd(args.seconds, args.people, seed, args.fps, args.carts)
        cfg = PerceiverConfig.model_validate({"id": 1, "f_p_hz": 1.0, "source": {"uri": "crowd.avi"},
                                              "homography": {"matrix": scene.camera.homography.tolist()},
                                              "tracker": {**args.tracker, **MODES[args.mode]}})
        _, sent = run(found, cfg, args.fps)
        from acn_mw.layer0_sensing import people
        caught = captures(sent, scene, args.fps, args.delay, seed, people.LOOKS[args.look])
        for name, setting in settings.items():
            c = gated(caught, sent, setting)
            totals[name].update(c)
            print(f"seed {seed} gate {name:>22}: " + ", ".join(f"{k} {c[k]}" for k in GATE_KEYS), flush=True)
    print(f"seen-before gate: {len(args.seeds)} crowds × {args.people} walkers ({args.carts} pushing a trolley) × "
          f"{args.seconds:g} s at {args.fps:g} fps, perceiver {args.mode}, {args.look} colours, one capture per id "
          f"{args.delay:g} s after its first request, {changes or 'other settings the defaults'}; totals:")
    for name, c in totals.items():
        print(f"  {name:>22}: " + ", ".join(f"{k} {c[k]}" for k in GATE_KEYS))


GATE_KEYS = ("people", "stored", "people_twice", "suppressed", "wrong", "lost")


def vtest(every: list[int], tracker: dict) -> None:
    from acn_mw.commands.scene import perceiver_config
    from acn_mw.config.node import ZenohSection
    from acn_mw.layer0_sensing.people import open_detector
    from acn_mw.layer0_sensing.video import VideoReader
    from acn_mw.sim.sample_video import vtest_path

    base = perceiver_config(str(vtest_path()), ZenohSection(connect=["tcp/127.0.0.1:7447"]), "acn", 0.0)
    detector = open_detector("motion", fps=FPS, **base.detector.model_dump(exclude={"kind"}))
    with VideoReader(str(vtest_path())) as video:
        found = [detector.detect(image) for image in video]
    for step, mode in ((step, mode) for step in every for mode in MODES):
        data = base.model_dump(mode="json")
        data["tracker"].update({**tracker, **MODES[mode]})
        cfg = PerceiverConfig.model_validate(data)
        core, sent = run(found[::step], cfg, FPS / step)
        print(f"vtest every {step}. frame {mode:>10}: ids requested {len({tim.target_id for _, tim in sent})}, handovers "
              f"{core.reassociated}, merged {core.merged}, tracks started {core.tracker.started}", flush=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=60.0, help="length of each rendered crowd (s)")
    parser.add_argument("--people", type=int, default=16, help="walkers per crowd")
    parser.add_argument("--seeds", type=int, nargs="*", default=[1, 2, 3], help="crowds to render (none: no crowd)")
    parser.add_argument("--fps", type=float, default=FPS, help="frame rate of the rendered crowds (default 10)")
    parser.add_argument("--carts", type=int, default=0, help="walkers per crowd pushing a trolley (default 0)")
    parser.add_argument("--vtest", action="store_true", help="also run the modes on vtest.avi")
    parser.add_argument("--gate", action="store_true", help="the crowds through the seen-before gate instead")
    parser.add_argument("--mode", choices=list(MODES), default="merge",
                        help="--gate: the perceiver's re-identification mode (default merge: the default)")
    parser.add_argument("--look", choices=["stripes", "body", "box"], default="stripes",
                        help="--gate: the close-ups' look: the upper and lower body apart (stripes), the person "
                             "told from the ground (body) or the box's")
    parser.add_argument("--delay", type=float, default=2.0, help="--gate: capture this long after the first request")
    parser.add_argument("--looks", type=float, nargs="+", default=[0.2, 0.3, 0.4], metavar="H",
                        help="--gate: Hellinger thresholds to try")
    parser.add_argument("--windows", type=float, nargs="+", default=[20.0, 60.0], metavar="S",
                        help="--gate: window_s values to try")
    parser.add_argument("--set", nargs="*", default=[], metavar="KEY=VALUE",
                        help="--gate: other [seen_before] settings (e.g. edge_m=0: no came-into-the-view rule)")
    parser.add_argument("--tracker", nargs="*", default=[], metavar="KEY=VALUE",
                        help="[tracker] settings of every mode's perceiver (e.g. one_person_m=0.95)")
    parser.add_argument("--every", type=int, nargs="+", default=[1], metavar="K",
                        help="--vtest: track every K-th frame only, as a perceiver under load (default 1)")
    args = parser.parse_args()
    if any("=" not in item for item in args.set):
        parser.error(f"--set takes KEY=VALUE, not {next(i for i in args.set if '=' not in i)!r}")
    from pydantic import ValidationError

    from acn_mw.config.vision import SeenBeforeSection
    try:
        SeenBeforeSection.model_validate(dict(item.split("=", 1) for item in args.set))
    except ValidationError as e:
        error = e.errors()[0]
        parser.error(f"--set {'.'.join(map(str, error['loc']))}: {error['msg']}")
    from acn_mw.config.perceiver import TrackerSection
    if any("=" not in item for item in args.tracker):
        parser.error(f"--tracker takes KEY=VALUE, not {next(i for i in args.tracker if '=' not in i)!r}")
    args.tracker = dict(item.split("=", 1) for item in args.tracker)
    try:
        TrackerSection.model_validate(args.tracker)
    except ValidationError as e:
        error = e.errors()[0]
        parser.error(f"--tracker {'.'.join(map(str, error['loc']))}: {error['msg']}")
    cv2.setNumThreads(1)
    if args.seeds and args.gate:
        gate(args)
    elif args.seeds:
        crowd(args)
    if args.vtest:
        vtest(args.every, args.tracker)


if __name__ == "__main__":
    main()
