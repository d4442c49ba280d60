"""The router's access control for one network: who may put, subscribe and query on which keys.

DESIGN.md §12 (security). Zenoh's own ACL (the ``access_control`` section of a router's
config, Zenoh ≥ 1.0), with subjects matched by the common name of the certificate a device
presented over mutual TLS (:mod:`.certs`). Default deny: a message passes only where a rule
allows it, for the flow it takes through the router — *ingress* from the device to the router
(its puts, declarations, queries), *egress* from the router to the device (the samples,
tokens and queries delivered to it). A rule's key expression must *include* the key of the
message (for a subscription: the subscribed expression), so a camera may subscribe to
``acn/<net>/hb/1_1/*`` (included by ``acn/<net>/hb/*/*``) but not to ``acn/<net>/**``.

Roles (keys of DESIGN.md §5):

- camera ``cam-<id>`` puts only on keys that carry its own id — ``hb|tim|com/*/<id>``,
  ``sync/<id>``, ``capture/<id>``, ``capture/<id>/seen``, ``cam/<id>/frame`` — and holds only
  the liveliness token ``node/<id>/alive``; it hears every camera channel, the perceivers, the
  sync keys, the capture reports and sightings (the seen-before gate), its own frames, the liveliness of the others and the plant's scenario clock (``world/time``, which
  times a fault schedule's link faults), and may ask the plant's judgement on
  ``capture/<id>`` (a query, and its reply);
- perceiver ``perceiver-<id>`` puts on ``tr/<id>`` and nothing else;
- the simulated plant (``world``) puts on the perceiver keys it plays and on its scenario
  clock ``world/time``, serves the capture queryable, hears the capture reports and the
  cameras' liveliness;
- a reader such as ``map`` may subscribe to anything of the network and put nothing;
- a router ``router-<site>`` (another site linked to this one) passes everything of the
  network, both ways: each router enforces the rules of the devices connected to it.

A device that puts is also told who listens: the router sends it the subscriber
declarations that match its publishers (egress ``declare_subscriber``), without which a Zenoh
publisher sends nothing. The router passes on the subscriber's own expression
(``acn/<net>/hb/1_1/*``, a reader's ``acn/<net>/**``), not the publisher's key, so this is
allowed on all of ``acn/<net>/**``: it tells which expressions are listened to, never what
is said on them. Queries need no such grant (a ``get`` is sent whether or not a queryable
was declared).
"""

from __future__ import annotations

import json
import os
import tempfile
from collections.abc import Iterable
from pathlib import Path

from acn_mw.layer1_comm.zenoh_io.certs import camera_name, perceiver_name, router_name

ALL_MESSAGES = ("put", "delete", "declare_subscriber", "query", "reply", "declare_queryable",
                "liveliness_token", "liveliness_query", "declare_liveliness_subscriber")

Grant = tuple[str, str, tuple[str, ...], tuple[str, ...]]
"""(label, flow, messages, key expressions relative to ``acn/<net>/``, ``{id}`` the device's id)."""

_LIVELINESS_WATCH: tuple[Grant, ...] = (
    ("alive-watch", "ingress", ("declare_liveliness_subscriber", "liveliness_query"), ("node/*/alive",)),
    ("alive-hear", "egress", ("liveliness_token",), ("node/*/alive",)),
)

CAMERA_OWN: tuple[Grant, ...] = (
    ("put", "ingress", ("put",),
     ("hb/*/{id}", "tim/*/{id}", "com/*/{id}", "sync/{id}", "capture/{id}", "capture/{id}/seen",
      "cam/{id}/frame")),
    ("alive", "ingress", ("liveliness_token",), ("node/{id}/alive",)),
    ("judge-ask", "ingress", ("query",), ("capture/{id}",)),
    ("judge-answer", "egress", ("reply",), ("capture/{id}",)),
    ("frames-sub", "ingress", ("declare_subscriber",), ("cam/{id}/frame",)),
    ("frames-hear", "egress", ("put",), ("cam/{id}/frame",)),
)
_LISTENERS: tuple[Grant, ...] = (("listeners", "egress", ("declare_subscriber",), ("**",)),)

CAMERA_SHARED: tuple[Grant, ...] = (
    ("sub", "ingress", ("declare_subscriber",), ("hb/*/*", "tim/*/*", "com/*/*", "tr/*", "sync/*", "world/time",
                                                  "capture/*", "capture/*/seen")),
    ("hear", "egress", ("put",), ("hb/*/*", "tim/*/*", "com/*/*", "tr/*", "sync/*", "world/time", "capture/*",
                                  "capture/*/seen")),
) + _LIVELINESS_WATCH + _LISTENERS
PERCEIVER_OWN: tuple[Grant, ...] = (("put", "ingress", ("put",), ("tr/{id}",)),)
WORLD: tuple[Grant, ...] = (
    ("capture-serve", "ingress", ("declare_queryable", "reply"), ("capture/*",)),
    ("capture-asked", "egress", ("query",), ("capture/*",)),
    ("capture-sub", "ingress", ("declare_subscriber",), ("capture/*",)),
    ("capture-hear", "egress", ("put",), ("capture/*",)),
    ("clock", "ingress", ("put",), ("world/time",)),
    # The perceivers it plays relay the cameras' observed state (drofacn.observed_by_perceivers):
    # it hears their TIMs and heartbeats (where their centers are now).
    ("relay-sub", "ingress", ("declare_subscriber",), ("tim/*/*", "hb/*/*")),
    ("relay-hear", "egress", ("put",), ("tim/*/*", "hb/*/*")),
) + _LIVELINESS_WATCH + _LISTENERS
READER: tuple[Grant, ...] = (
    ("sub", "ingress", ("declare_subscriber",), ("**",)),
    ("hear", "egress", ("put",), ("**",)),
) + _LIVELINESS_WATCH


def network_acl(net: str, cameras: Iterable[int] = (), perceivers: Iterable[int] = (), *,
                world: str | None = None, world_perceivers: Iterable[int] | None = None,
                readers: Iterable[str] = (), sites: Iterable[str] = ()) -> dict:
    """Zenoh's ``access_control`` object for network ``net``: ``enabled``, default deny, rules,
    subjects (by certificate CN) and policies.

    ``world``: the CN of the simulated plant, which plays the perceivers ``world_perceivers``
    (default: ``perceivers``); ``readers``: CNs of read-only clients; ``sites``: the routers
    whose links pass everything."""
    cameras, perceivers = sorted(set(cameras)), sorted(set(perceivers))
    acl = _Builder(net)
    if cameras:
        acl.grant("camera", [camera_name(k) for k in cameras], CAMERA_SHARED)
    for k in cameras:
        acl.grant(camera_name(k), [camera_name(k)], CAMERA_OWN, k)
    if perceivers:
        acl.grant("perceiver", [perceiver_name(p) for p in perceivers], _LISTENERS)
    for p in perceivers:
        acl.grant(perceiver_name(p), [perceiver_name(p)], PERCEIVER_OWN, p)
    if world is not None:
        played = perceivers if world_perceivers is None else sorted(set(world_perceivers))
        grants = WORLD
        if played:
            grants += (("perceive", "ingress", ("put",), tuple(f"tr/{p}" for p in played)),)
        acl.grant(world, [world], grants)
    readers = list(dict.fromkeys(readers))
    if readers:
        acl.grant("reader", readers, READER)
    sites = list(dict.fromkeys(sites))
    if sites:
        acl.grant("router", [router_name(s) for s in sites],
                  (("all", "ingress", ALL_MESSAGES, ("**",)), ("all-out", "egress", ALL_MESSAGES, ("**",))))
    return {"enabled": True, "default_permission": "deny", "rules": acl.rules, "subjects": acl.subjects,
            "policies": acl.policies}


def without(acl: dict, names: Iterable[str]) -> dict:
    """``acl`` with the devices ``names`` (certificate CNs) revoked: no subject matches them any
    more, so default deny refuses them everything — a stolen device key then connects (Zenoh's
    TLS checks no revocation list) but may neither put, nor subscribe, nor hold a token.
    Subjects, policies and rules left without a device go too."""
    names = set(names)
    subjects = []
    for subject in acl["subjects"]:
        kept = [n for n in subject["cert_common_names"] if n not in names]
        if kept:
            subjects.append({**subject, "cert_common_names": kept})
    alive = {s["id"] for s in subjects}
    policies = []
    for policy in acl["policies"]:
        kept = [s for s in policy["subjects"] if s in alive]
        if kept:
            policies.append({**policy, "subjects": kept})
    used = {r for p in policies for r in p["rules"]}
    return {**acl, "subjects": subjects, "policies": policies, "rules": [r for r in acl["rules"] if r["id"] in used]}


def write_acl(path: str | Path, acl: dict) -> Path:
    """Write an ``access_control`` object as JSON (valid JSON5, what Zenoh's config reads), atomically."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            json.dump(acl, f, indent=1)
            f.write("\n")
            os.fchmod(f.fileno(), 0o644)
        os.replace(tmp, path)
    except BaseException:
        os.unlink(tmp)
        raise
    return path


class _Builder:
    """Collects rules, one subject per CN, and one policy per group of grants."""

    def __init__(self, net: str):
        self.net = net
        self.rules: list[dict] = []
        self.subjects: list[dict] = []
        self.policies: list[dict] = []
        self._subject_ids: dict[str, str] = {}

    def grant(self, group: str, names: list[str], grants: Iterable[Grant], device_id: int | None = None) -> None:
        if any(p["id"] == group for p in self.policies):
            raise ValueError(f"{group!r} names both a device and a group of devices")
        rule_ids = []
        for label, flow, messages, exprs in grants:
            rule_id = f"{group}-{label}"
            keys = [f"acn/{self.net}/" + e.format(id=device_id) for e in exprs]
            self.rules.append({"id": rule_id, "messages": list(messages), "flows": [flow],
                               "permission": "allow", "key_exprs": keys})
            rule_ids.append(rule_id)
        self.policies.append({"id": group, "rules": rule_ids, "subjects": [self._subject(n) for n in names]})

    def _subject(self, name: str) -> str:
        if name not in self._subject_ids:
            self._subject_ids[name] = f"cn-{name}"
            self.subjects.append({"id": f"cn-{name}", "cert_common_names": [name]})
        return self._subject_ids[name]
