"""``acn certs``: a CA and one key + certificate per device, for Zenoh's mutual TLS (DESIGN.md §12).

``acn certs --out DIR --cameras 0-8 --perceivers 0-8 --routers site-a --clients world,map``
writes ``DIR/ca.pem`` + ``DIR/ca.key`` and ``DIR/<CN>.pem`` + ``DIR/<CN>.key`` for the CNs
``cam-<id>``, ``perceiver-<id>``, ``router-<site>`` and each named client (keys mode 0600).
With ``--network NET`` it also writes ``DIR/acl.json``, the router's access control for that
network: a client named ``world`` is the simulated plant (it plays the perceivers), every
other client reads only. An existing CA is kept: ``--reuse-ca`` issues the new certificates
from it, ``--force`` replaces it. The CA key signs certificates only: keep it off the devices.

``acn certs --revoke NAME --out DIR`` (or ``--workdir W``: the certificates of ``acn up
--secure --workdir W``, in ``W/certs``) revokes a device whose key was stolen: it is listed in
``DIR/revoked.json`` and taken out of ``DIR/acl.json``, and its key and certificate are deleted,
so the router refuses it everything at its next start (Zenoh's TLS checks no revocation list:
the holder of the stolen key still completes the handshake, and then may do nothing). The
name stays revoked — a new certificate with the same CN is refused too — until the CA is
replaced (``--force``) and every device given a new certificate.
"""

from __future__ import annotations

import argparse
import json
import re
import sys

WORLD = "world"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", metavar="DIR", help="directory to write the CA and certificates in (required "
                                                     "unless --workdir)")
    parser.add_argument("--workdir", metavar="DIR", help="with --revoke: the --workdir of acn up --secure (its "
                                                         "certificates are in DIR/certs)")
    parser.add_argument("--revoke", action="append", default=[], metavar="NAME",
                        help="revoke the device with this certificate name, e.g. cam-3 (repeatable): the router "
                             "refuses it at its next start")
    parser.add_argument("--cameras", default="", metavar="IDS", help="camera ids, e.g. 0-8,12 (CN cam-<id>)")
    parser.add_argument("--perceivers", default="", metavar="IDS", help="perceiver ids (CN perceiver-<id>)")
    parser.add_argument("--routers", default="", metavar="SITES", help="router sites, e.g. site-a,site-b "
                                                                        "(CN router-<site>)")
    parser.add_argument("--clients", default="", metavar="NAMES",
                        help="other clients by name, e.g. world,map: 'world' is the simulated plant, the others "
                             "read only")
    parser.add_argument("--router-host", action="append", default=[], metavar="HOST",
                        help="host name or IP address the routers are dialled at, beyond localhost/127.0.0.1/::1 "
                             "(repeatable)")
    parser.add_argument("--network", metavar="NET", help="also write DIR/acl.json, the router's access control "
                                                         "for network NET (the <net> of the keys)")
    parser.add_argument("--days", type=int, default=825, metavar="N", help="validity of the device certificates "
                                                                            "(default 825 days)")
    parser.add_argument("--ca-days", type=int, default=3650, metavar="N", help="validity of a new CA (default 3650)")
    reuse = parser.add_mutually_exclusive_group()
    reuse.add_argument("--reuse-ca", action="store_true", help="issue the certificates from the CA already in DIR")
    reuse.add_argument("--force", action="store_true",
                       help="replace a CA already in DIR (the certificates it signed stop working)")
    parser.add_argument("--json", action="store_true", help="print the files written as JSON")


def run(args: argparse.Namespace) -> int:
    from acn_mw.config.node import NAME_PATTERN
    from acn_mw.layer1_comm.zenoh_io import certs
    from acn_mw.layer1_comm.zenoh_io.acl import network_acl, write_acl

    def fail(message: str, code: int = 2) -> int:
        print(f"acn certs: {message}", file=sys.stderr)
        return code

    if args.revoke:
        return _revoke(args, fail)
    if args.workdir is not None or args.out is None:
        return fail("--out DIR is required (--workdir goes with --revoke)")
    parsed = {}
    for flag, value, parse in (("--cameras", args.cameras, certs.parse_ids), ("--perceivers", args.perceivers,
                               certs.parse_ids), ("--routers", args.routers, certs.parse_names),
                               ("--clients", args.clients, certs.parse_names)):
        try:
            parsed[flag] = parse(value) if value else []
        except ValueError as exc:
            return fail(f"{flag} {value!r}: {exc}")
    for host in args.router_host:
        if not host or any(c.isspace() for c in host) or "/" in host:
            return fail(f"--router-host {host!r} is not a host name or IP address")
    for flag, days in (("--days", args.days), ("--ca-days", args.ca_days)):
        if not 1 <= days <= 36500:
            return fail(f"{flag} {days}: expected 1 … 36500")
    if args.network is not None and not re.match(NAME_PATTERN, args.network):
        return fail(f"--network {args.network!r} is not a network name (letters, digits, '-', '_')")
    try:
        devices = certs.network_devices(parsed["--cameras"], parsed["--perceivers"], parsed["--routers"],
                                        parsed["--clients"], tuple(args.router_host))
        written = certs.write_network(args.out, devices, force=args.force, reuse_ca=args.reuse_ca,
                                      ca_days=args.ca_days, days=args.days)
        if args.network is not None:
            clients = parsed["--clients"]
            acl = network_acl(args.network, parsed["--cameras"], parsed["--perceivers"],
                              world=WORLD if WORLD in clients else None,
                              readers=[c for c in clients if c != WORLD], sites=parsed["--routers"])
            written.append(write_acl(f"{args.out}/acl.json", acl))
    except FileExistsError as exc:
        return fail(str(exc), 1)
    except OSError as exc:
        return fail(f"cannot write in {args.out}: {exc.strerror or exc}", 1)
    except ValueError as exc:
        return fail(str(exc), 1)
    if args.json:
        print(json.dumps({"out": args.out, "files": [str(p) for p in written]}))
    else:
        names = [p.name for p in written]
        print(f"wrote {len(names)} files in {args.out}: {', '.join(names[:6])}{' …' if len(names) > 6 else ''}")
    return 0


def _revoke(args: argparse.Namespace, fail) -> int:
    from pathlib import Path

    from acn_mw.layer1_comm.zenoh_io.secure import revoke

    if (args.out is None) == (args.workdir is None):
        return fail("--revoke takes one of --out DIR (the certificates folder) or --workdir DIR (acn up's)")
    folder = Path(args.out) if args.out is not None else Path(args.workdir) / "certs"
    others = [flag for flag, given in (("--cameras", args.cameras), ("--perceivers", args.perceivers),
                                        ("--routers", args.routers), ("--clients", args.clients),
                                        ("--network", args.network)) if given]
    if others:
        return fail(f"--revoke does not go with {others[0]}")
    if not (folder / "ca.pem").exists():
        return fail(f"{folder}: no ca.pem there, not a certificates folder", 1)
    try:
        written = revoke(folder, args.revoke)
    except ValueError as exc:
        return fail(str(exc), 1)
    except OSError as exc:
        return fail(f"cannot write in {folder}: {exc.strerror or exc}", 1)
    if args.json:
        print(json.dumps({"out": str(folder), "revoked": args.revoke, "files": [str(p) for p in written]}))
    else:
        print(f"revoked {', '.join(args.revoke)} in {folder}: {', '.join(p.name for p in written)} written; "
              "restart the router for it to take effect")
    return 0
