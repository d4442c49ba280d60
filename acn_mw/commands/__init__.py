"""``acn``: the command-line glue of every command (DESIGN.md §10), one module per command.

Each module defines ``add_arguments(parser)`` and ``run(args) -> exit code`` and imports its
heavy dependencies inside ``run``; the help line of every command is :data:`COMMANDS`, here.
Only the chosen command's module is imported, so ``acn --help`` starts fast.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys

# No command uses a pydantic plugin: skip pydantic's search of every installed package's entry
# points at the first model (0.6 MB of a node's RSS, measured; issue 17). It is read when a model
# class is built, so before the first config import; set it empty to let plugins load.
os.environ.setdefault("PYDANTIC_DISABLE_PLUGINS", "__all__")

# name → (module, help), or name → (help, {subcommand → (module, help)}).
COMMANDS: dict[str, tuple] = {
    "up": ("up", "start router, world and one acn-node per camera on this machine, wait, stop them, print the "
                 "report"),
    "world": ("world", "run the simulated plant: targets, perceivers, camera drives, capture judgement, the report"),
    "router": ("router", "run a Zenoh router (default: listen on tcp/127.0.0.1:7447, multicast scouting off)"),
    "certs": ("certs", "write a CA and one key + certificate per camera, perceiver, router and client, for "
                       "mutual TLS (and, with --network, the router's access control); --revoke NAME takes a "
                       "stolen device out"),
    "map": ("map", "serve a live map of the network in a browser: cameras, fields of view, targets and their tracks, "
                   "captures, over a websocket"),
    "sim": ("sim", "run one discrete-event simulation and print (or write) the report"),
    "bound": ("bound", "the bounds of a scenario's TAR: a clairvoyant planner's (achievable) and the reachability "
                       "bound (no camera could do more), optionally DRofACN between them"),
    "sweep": ("sweep", "run an experiment of the thesis's evaluation: CSV + PNG + markdown beside its figure"),
    "config": ("config", "validate a config file, or generate the configs of an n×n network"),
    "actuator": ("actuator", "serve a position drive (Axis VAPIX or ONVIF PTZ camera, an electronic PTZ over a real "
                             "video, or a simulated camera) over the actuator socket protocol"),
    "captures": ("captures", "list the close-ups in a capture store, and draw them labelled into one contact sheet"),
    "ptz": ("ptz", "command a position drive over the actuator socket protocol: goto, moveto, move, stop, query, "
                   "preset"),
    "perceiver": ("perceiver", "a perceiver from video: detect and track people, publish their ground positions as "
                               "30-byte TIMs on acn/<net>/tr/<P>; 'calibrate' fits its homography"),
    "beacon": ("beacon", "the optical beacon: a time stamp's channel bits, or a synthetic video of the beacon"),
    "sync": ("clock synchronisation tools on video files (ACFSync)", {
        "beacon-decode": ("sync_beacon_decode", "decode the time stamps of an optical beacon in a video: frame, "
                                                "time, clock offset"),
        "offset": ("sync_offset", "frame offset of two videos of one scene from their visual saliency (B relative "
                                  "to A, + when B lags)"),
    }),
}


def _attach(parser: argparse.ArgumentParser, module: str) -> None:
    loaded = importlib.import_module(f"{__name__}.{module}")
    loaded.add_arguments(parser)
    parser.set_defaults(run=loaded.run)


def build_parser(argv: list[str]) -> argparse.ArgumentParser:
    words = [a for a in argv if not a.startswith("-")]
    parser = argparse.ArgumentParser(
        prog="acn", description="acn_mw: Active Camera Networks over Eclipse Zenoh (DRofACN, ENRA, ACFSync).")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name, (first, second) in COMMANDS.items():
        if isinstance(second, dict):
            group = sub.add_parser(name, help=first, description=first)
            group_sub = group.add_subparsers(dest="subcommand", required=True, metavar="SUBCOMMAND")
            for member, (module, text) in second.items():
                member_parser = group_sub.add_parser(member, help=text, description=text)
                if words[:2] == [name, member]:
                    _attach(member_parser, module)
        else:
            command_parser = sub.add_parser(name, help=second, description=second)
            if words[:1] == [name]:
                _attach(command_parser, first)
    return parser


def main(argv: list[str] | None = None) -> int:
    # Not at the top: acn-node, a module of this package, sets up its hashes before pydantic loads.
    from acn_mw.config.base import ConfigError

    argv = sys.argv[1:] if argv is None else argv
    args = build_parser(argv).parse_args(argv)
    try:
        return int(args.run(args) or 0)
    except ConfigError as exc:
        print(exc.render(), file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"acn {args.command}: interrupted", file=sys.stderr)
        return 130
