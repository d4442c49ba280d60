"""``acn router``: a Zenoh router (the Python binding in ``mode: "router"``, DESIGN.md §2).

One per site; nodes and the world connect to it as clients. Several sites: give each router
``--connect`` endpoints of the others. Runs until SIGINT or SIGTERM, then closes and exits 0.

Secure (DESIGN.md §12): ``--certs DIR [--name router-<site>]`` (or ``--tls-ca/--tls-cert/
--tls-key``) makes every link Zenoh's TLS with mutual authentication — only devices with a
certificate of the CA get in — and ``--acl FILE`` (an ``access_control`` object as ``acn certs
--network`` writes) limits each device to its keys by its certificate's common name.
``--print-config`` prints the router's Zenoh configuration as JSON (for ``zenohd -c``) and exits.
"""

from __future__ import annotations

import argparse
import json
import logging
import signal
import sys
import threading
from pathlib import Path

from acn_mw.config.node import ENDPOINT

log = logging.getLogger("acn.router")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--listen", action="append", metavar="ENDPOINT",
                        help="endpoint to listen on (repeatable; default tcp/127.0.0.1:7447, with TLS "
                             "tls/127.0.0.1:7447)")
    parser.add_argument("--connect", action="append", default=[], metavar="ENDPOINT",
                        help="another site's router to connect to (repeatable)")
    parser.add_argument("--multicast-scouting", action="store_true", help="answer UDP multicast scouting")
    tls = parser.add_argument_group("mutual TLS and access control")
    tls.add_argument("--certs", metavar="DIR",
                     help="certificates from `acn certs`: DIR/ca.pem, DIR/NAME.pem, DIR/NAME.key")
    tls.add_argument("--name", metavar="NAME",
                     help="this router's certificate name in DIR (default: the only router-*.pem there)")
    tls.add_argument("--tls-ca", metavar="FILE", help="PEM certificate of the CA the clients' certificates come from")
    tls.add_argument("--tls-cert", metavar="FILE", help="PEM certificate of this router")
    tls.add_argument("--tls-key", metavar="FILE", help="PEM private key of this router (mode 0600)")
    tls.add_argument("--acl", metavar="FILE",
                     help="Zenoh access_control object as JSON, e.g. the acl.json of `acn certs --network`")
    parser.add_argument("--print-config", action="store_true",
                        help="print the Zenoh configuration as JSON and exit (usable as `zenohd -c FILE`)")


def _tls_files(args: argparse.Namespace) -> tuple[str, str, str] | str | None:
    """(ca, certificate, key) from the flags, None without TLS, or the error message."""
    singles = (args.tls_ca, args.tls_cert, args.tls_key)
    if args.certs is None:
        if args.name is not None:
            return "--name goes with --certs DIR"
        if any(singles) and not all(singles):
            return "--tls-ca, --tls-cert and --tls-key go together"
        return singles if all(singles) else None
    if any(singles):
        return "give --certs DIR or --tls-ca/--tls-cert/--tls-key, not both"
    folder = Path(args.certs)
    if not folder.is_dir():
        return f"--certs {args.certs!r}: no such directory"
    name = args.name
    if name is None:
        routers = sorted(p.stem for p in folder.glob("router-*.pem"))
        if len(routers) != 1:
            found = ", ".join(routers) or "none"
            return f"--certs {args.certs!r}: say which router certificate with --name (router-*.pem found: {found})"
        name = routers[0]
    return str(folder / "ca.pem"), str(folder / f"{name}.pem"), str(folder / f"{name}.key")


def run(args: argparse.Namespace) -> int:
    from pydantic import ValidationError

    from acn_mw.config.tls import TlsSection, tls_endpoint_problem

    files = _tls_files(args)
    if isinstance(files, str):
        print(f"acn router: {files}", file=sys.stderr)
        return 2
    tls = None
    if files is not None:
        try:
            tls = TlsSection(ca=files[0], certificate=files[1], key=files[2])
        except ValidationError as exc:
            print(f"acn router: {exc.errors()[0]['msg'].removeprefix('Value error, ')}", file=sys.stderr)
            return 2
    listen = args.listen or [f"{'tls' if tls else 'tcp'}/127.0.0.1:7447"]
    for endpoint in listen + args.connect:
        if not ENDPOINT.match(endpoint):
            print(f"acn router: {endpoint!r} is not a Zenoh endpoint like tcp/127.0.0.1:7447", file=sys.stderr)
            return 2
    problem = tls_endpoint_problem(listen + args.connect, tls is not None)
    if problem:
        print(f"acn router: {problem}{'' if tls else ': give --certs DIR'}", file=sys.stderr)
        return 2
    access_control = None
    if args.acl is not None:
        try:
            access_control = _load_acl(args.acl)
        except ValueError as exc:
            print(f"acn router: --acl {args.acl!r}: {exc}", file=sys.stderr)
            return 2
        if tls is None:
            print("acn router: warning: --acl without TLS: clients show no certificate name, so rules on "
                  "cert_common_names match no one", file=sys.stderr)

    import zenoh

    from acn_mw.layer1_comm.zenoh_io.session import zenoh_config_dict

    conf = zenoh_config_dict("router", listen, args.connect, args.multicast_scouting, tls=tls,
                             access_control=access_control)
    if args.print_config:
        print(json.dumps(conf, indent=1))
        return 0
    try:
        config = zenoh.Config.from_json5(json.dumps(conf))
    except zenoh.ZError as exc:
        print(f"acn router: Zenoh refuses the configuration: {exc}", file=sys.stderr)
        return 2

    logging.basicConfig(level=logging.INFO, stream=sys.stdout, format="%(asctime)s router %(levelname)s %(message)s")
    stop = threading.Event()
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, lambda *_: stop.set())
    try:
        session = zenoh.open(config)
    except zenoh.ZError as exc:
        print(f"acn router: cannot open a router on {', '.join(listen)}: {exc}", file=sys.stderr)
        return 1
    log.info("listening on %s (zid %s)%s%s", ", ".join(listen), session.info.zid(),
             ", mutual TLS" if tls else "", f", access control from {args.acl}" if access_control else "")
    from acn_mw.service.sd_notify import Notifier

    notifier = Notifier()  # systemd (Type=notify): the router is ready once it listens
    notifier.ready(f"listening on {', '.join(listen)}")
    while not stop.wait(0.5):
        pass
    notifier.stopping()
    session.close()
    log.info("closed")
    return 0


def _load_acl(path: str) -> dict:
    """An ACL file: a JSON ``access_control`` object that is enabled (Zenoh checks the rest)."""
    try:
        data = json.loads(Path(path).read_text(encoding="utf-8"))
    except OSError as exc:
        raise ValueError(exc.strerror or str(exc)) from None
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise ValueError(f"not JSON: {exc}") from None
    if not isinstance(data, dict) or "rules" not in data:
        raise ValueError("expected a Zenoh access_control object with rules, subjects and policies")
    if data.get("enabled") is not True:
        raise ValueError('"enabled" is not true: Zenoh would ignore these rules')
    return data
