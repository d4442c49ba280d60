"""The seen-before gate replayed on a recorded live scene, against persons judged by eye (issue 13).

    python benchmarks/bench_gate_live.py record ENDPOINT OUT.jsonl [--seconds 115]
    python benchmarks/bench_gate_live.py replay OUT.jsonl STORE LABELS.json [--look live|stripes|body|box] [--set KEY=VALUE …]

``record``: beside ``acn up --scene vtest --router ENDPOINT --captures STORE`` (started at the
same time), keeps every perceiver request (``acn/<net>/tr/*``) and every sighting and capture
report (``acn/<net>/capture/**``) with the host time it came, one JSON line each.

``replay``: feeds the requests and sightings, in the order they came, through a fresh
:class:`~acn_mw.layer2_positioning.seen_before.SeenBefore` with the default ``[seen_before]``
settings changed by ``--set`` (e.g. ``--set window_s=20``), and counts against ``LABELS.json``
(``{"<target id>": "<person>", …}``, judged by eye on ``acn captures STORE --contact-sheet``
and on ``STORE/seen_before``; ids left out — a crop showing two people, or no one can tell —
are skipped): the close-ups stored, ``twice`` (a person stored more than once, with why the
gate passed over his earlier capture), ``wrong`` (suppressed as someone he is not) and ``never
stored`` (every close-up of a person suppressed: two cameras that each yielded to the other). The
colours: ``live`` those the cameras sent; ``stripes`` / ``body`` / ``box`` recomputed from the
stored crops (:func:`~acn_mw.layer0_sensing.people.stripes_look`,
:func:`~acn_mw.layer0_sensing.people.body_look`, :func:`~acn_mw.layer0_sensing.people.box_look`).
As live, every sighting is heard when it came, not yet judged (a close-up exposed later
yields to it), and each close-up is judged when its camera's capture report came (the live
gate judges at the end of the observation, just before the report goes out), which marks it
judged; a sighting whose capture report never came (the core gave the target up) stays
unjudged, unless its camera withdrew it (a failed capture on ``/seen``). One gate hears every
camera: vtest's cameras all follow each other.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from collections import Counter
from pathlib import Path

import numpy as np
from pydantic import ValidationError

from acn_mw.capture_store import list_captures
from acn_mw.config.vision import SeenBeforeSection
from acn_mw.layer1_comm import keys
from acn_mw.layer1_comm.messages import CaptureReport, unpack_look
from acn_mw.layer1_comm.wire import TIM, seconds_from_timestamp
from acn_mw.layer2_positioning.seen_before import SeenBefore, Sighting

MARGIN = 0.3
"""``[vision] margin`` of the scene's nodes: the crop around the detection box."""


def record(endpoint: str, out: Path, seconds: float) -> None:
    import zenoh

    from acn_mw.layer0_sensing.live import HostClock
    from acn_mw.layer1_comm.zenoh_io.session import zenoh_config

    clock, deadline = HostClock(), time.monotonic() + seconds
    while True:  # the router comes up with the scene
        try:
            session = zenoh.open(zenoh_config("client", connect=[endpoint]))
            break
        except zenoh.ZError:
            if time.monotonic() > deadline:
                sys.exit(f"no router at {endpoint}")
            time.sleep(0.5)
    with out.open("w") as f:
        def keep(sample) -> None:
            f.write(json.dumps({"t": clock.now(), "key": str(sample.key_expr),
                                "hex": sample.payload.to_bytes().hex()}) + "\n")

        subs = [session.declare_subscriber(key, keep) for key in ("acn/*/tr/*", "acn/*/capture/**")]
        while time.monotonic() < deadline:
            time.sleep(0.5)
        for sub in subs:
            sub.undeclare()
    session.close()


def crop_looks(store: Path, kind: str) -> dict[int, np.ndarray]:
    import cv2

    from acn_mw.layer0_sensing import people

    look_of = people.LOOKS[kind]
    out = {}
    for where in (store, store / "seen_before"):
        for capture in list_captures(where):
            x, y, w, h = capture.sidecar["box"]
            x0, y0 = max(0, math.floor(x - MARGIN * h)), max(0, math.floor(y - MARGIN * h))
            out[capture.target_id] = np.asarray(look_of(cv2.imread(str(capture.image)), (x - x0, y - y0, w, h)))
    return out


def replay(recording: Path, labels: dict[int, str], settings: SeenBeforeSection,
           looks: dict[int, np.ndarray] | None = None) -> tuple[Counter, list, list, Counter]:
    gate = SeenBefore(settings)
    stored: Counter = Counter()
    ids_of: dict[str, set[int]] = {}
    twice, wrong = [], []
    said: dict[tuple[int, int], Sighting] = {}  # (camera, target) → its sighting, until its report
    judged: set[int] = set()
    failed: dict[tuple[int, int], float] = {}  # (camera, target) → when its capture last failed
    counts: Counter = Counter()
    for line in recording.open():
        heard = json.loads(line)
        now, data = heard["t"], bytes.fromhex(heard["hex"])
        if "/tr/" in heard["key"]:
            gate.requested(now, TIM.decode(data), keys.parse_sender(heard["key"]))
            continue
        message = CaptureReport.decode(data)
        key = message.camera_id, message.target_id
        if heard["key"].endswith("/seen"):
            if not message.success:  # withdrawn: the core gave the target up after it was said
                if said.pop(key, None) is not None:
                    gate.withdrawn(message.target_id, message.camera_id)
                continue
            t = seconds_from_timestamp(message.timestamp_ms, now)
            if t <= failed.get(key, -math.inf):
                continue  # judged after its capture had failed (the live vision now says no such sighting)
            if labels.get(message.target_id) is None or message.look is None or key in said \
                    or message.target_id in judged:
                continue  # not labelled, or said again (a second confirmation the core did not count)
            look = looks[message.target_id] if looks is not None else np.asarray(unpack_look(message.look))
            said[key] = sighting = Sighting(message.target_id, message.camera_id, message.target_x_mm / 1000,
                                            message.target_y_mm / 1000, t, look)
            gate.heard(now, sighting)  # the other cameras' gates hear it, not yet judged
            counts["sightings"] += 1
            continue
        if not message.success:
            failed[key] = seconds_from_timestamp(message.timestamp_ms, now)
            continue
        sighting = said.pop(key, None)
        if sighting is None or message.target_id in judged:
            continue  # not said (unlabelled, no colours), or reported again
        judged.add(sighting.target_id)
        person = labels[sighting.target_id]
        match = gate.match(now, sighting.target_id, sighting.x, sighting.y, sighting.t, sighting.look,
                           sighting.camera_id)
        counts["came_later"] += sum(p.endswith(": came later") for p in gate.passed)
        if match is None:
            stored[person] += 1
            if stored[person] > 1:
                earlier = ids_of.get(person, set())
                twice.append((sighting.target_id, person,
                              [p for p in gate.passed if int(p.split(":")[0]) in earlier]))
        elif labels.get(match.person) != person:
            wrong.append((sighting.target_id, person, labels.get(match.person), round(match.look_distance, 2)))
        ids_of.setdefault(person, set()).add(sighting.target_id)
        gate.heard(now, sighting, None if match is None else match.person, judged=True)  # its capture report
    counts["never_reported"] = len(said)
    counts["never_stored"] = len(ids_of.keys() - stored.keys())  # every close-up of him suppressed
    return stored, twice, wrong, counts


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="what", required=True)
    rec = sub.add_parser("record", help="keep a live scene's requests and sightings")
    rec.add_argument("endpoint")
    rec.add_argument("out", type=Path)
    rec.add_argument("--seconds", type=float, default=115.0)
    rep = sub.add_parser("replay", help="a recorded scene through the gate, against persons judged by eye")
    rep.add_argument("recording", type=Path)
    rep.add_argument("store", type=Path)
    rep.add_argument("labels", type=Path)
    rep.add_argument("--look", choices=["live", "stripes", "body", "box"], default="live")
    rep.add_argument("--set", nargs="*", default=[], metavar="KEY=VALUE", help="[seen_before] settings")
    args = parser.parse_args()
    if args.what == "record":
        record(args.endpoint, args.out, args.seconds)
        return
    for path in (args.recording, args.labels, args.store):
        if not path.exists():
            parser.error(f"no {path}")
    labels = {int(k): v for k, v in json.loads(args.labels.read_text()).items()}
    if any("=" not in item for item in args.set):
        parser.error(f"--set takes KEY=VALUE, not {next(i for i in args.set if '=' not in i)!r}")
    changes = dict(item.split("=", 1) for item in args.set)
    if args.look != "live":  # the recomputed look's own limit, unless --set says another
        changes = {"appearance": args.look, **changes}
    try:
        settings = SeenBeforeSection.model_validate(changes)
    except ValidationError as e:
        error = e.errors()[0]
        parser.error(f"--set {'.'.join(map(str, error['loc']))}: {error['msg']}")
    looks = None if args.look == "live" else crop_looks(args.store, args.look)
    stored, twice, wrong, counts = replay(args.recording, labels, settings, looks)
    print(f"{args.recording.name}, {args.look} colours, {changes or 'defaults'}: close-ups stored "
          f"{sum(stored.values())} of {len(stored)} persons, twice {len(twice)}, wrong {len(wrong)}, "
          f"never stored {counts['never_stored']} "
          f"({counts['sightings']} sightings, {counts['never_reported']} never reported; "
          f"{counts['came_later']} passed over as came later)")
    for item in twice:
        print("  twice", *item)
    for item in wrong:
        print("  wrong", *item)


if __name__ == "__main__":
    main()
