"""The wire observer of ``acn up --faults``: a Zenoh client that writes down every camera TIM and
heartbeat with the host's monotonic time of arrival, for the report of what the faults did
(:mod:`acn_mw.commands.launcher.faults_report`).

A process of its own (``python -m acn_mw.commands.launcher.observer``), so the launcher itself
holds no Zenoh session (whose threads would make forking its other children unsafe). It reads
as a stranger to the code does — keys and bytes — and under ``--secure`` with the ``observer``
certificate, a reader in the ACL. Output: JSON lines ``[t, channel, sender, hex payload]``
(heartbeats without payload), flushed every half second; SIGTERM ends it cleanly.
"""

from __future__ import annotations

import argparse
import json
import signal
import sys
import threading
import time


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m acn_mw.commands.launcher.observer",
                                     description="write down the camera TIMs and heartbeats of a network")
    parser.add_argument("--router", required=True, metavar="ENDPOINT")
    parser.add_argument("--network", default="acn")
    parser.add_argument("--out", required=True, metavar="FILE")
    parser.add_argument("--tls-ca")
    parser.add_argument("--tls-cert")
    parser.add_argument("--tls-key")
    args = parser.parse_args(argv)

    import zenoh

    from acn_mw.config.tls import TlsSection
    from acn_mw.layer1_comm import keys
    from acn_mw.layer1_comm.zenoh_io.session import zenoh_config

    tls = TlsSection(ca=args.tls_ca, certificate=args.tls_cert, key=args.tls_key) if args.tls_ca else None
    stop = threading.Event()
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, lambda *_: stop.set())
    lock = threading.Lock()
    lines: list[str] = []

    def on(channel: str, keep_payload: bool):
        def record(sample) -> None:
            t = time.monotonic()
            sender = keys.parse_sender(str(sample.key_expr))
            payload = sample.payload.to_bytes().hex() if keep_payload else ""
            with lock:
                lines.append(json.dumps([round(t, 6), channel, sender, payload]))
        return record

    try:
        session = zenoh.open(zenoh_config("client", connect=[args.router], tls=tls))
    except zenoh.ZError as exc:
        print(f"observer: cannot connect to {args.router}: {exc}", file=sys.stderr)
        return 1
    subs = [session.declare_subscriber(f"acn/{args.network}/tim/**", on("tim", True)),
            session.declare_subscriber(f"acn/{args.network}/hb/**", on("hb", False))]
    with open(args.out, "a", encoding="utf-8") as out:
        while not stop.wait(0.5):
            flush(out, lines, lock)
        for sub in subs:
            sub.undeclare()
        session.close()
        flush(out, lines, lock)
    return 0


def flush(out, lines: list[str], lock: threading.Lock) -> None:
    with lock:
        batch = lines[:]
        lines.clear()
    if batch:
        out.write("\n".join(batch) + "\n")
        out.flush()


def read(path) -> list[tuple[float, str, int | None, bytes]]:
    """The observer's records: (host monotonic s, channel, sender, payload); a torn last line is
    skipped."""
    out = []
    try:
        text = open(path, encoding="utf-8").read()
    except OSError:
        return out
    for line in text.splitlines():
        try:
            t, channel, sender, payload = json.loads(line)
            out.append((float(t), channel, sender, bytes.fromhex(payload)))
        except (ValueError, TypeError):
            continue
    return out


if __name__ == "__main__":
    sys.exit(main())
