"""``acn``: the project's command line (DESIGN.md §10).

Each subcommand lives beside the code it drives, in a module with ``HELP``,
``add_arguments(parser)`` and ``run(args) -> exit code``. A group (``acn sync …``) maps its
subcommands to modules the same way. Only the chosen subcommand's module is imported, so
``acn --help`` and light commands start fast; a command whose module is not installed is not
offered.
"""

from __future__ import annotations

import argparse
import importlib
import importlib.util
import sys

from acn_mw.config.base import ConfigError

# name → module, or name → {subcommand → module}. Each module defines HELP, add_arguments, run.
COMMANDS: dict[str, str | dict[str, str]] = {
    "up": "acn_mw.launch",
    "world": "acn_mw.sim.world_process",
    "router": "acn_mw.layer1_comm.router",
    "sim": "acn_mw.sim.cli",
    "sweep": "acn_mw.sim.sweep",
    "config": "acn_mw.config.cli",
    "actuator": "acn_mw.layer0_sensing.cli_actuator",
    "ptz": "acn_mw.layer0_sensing.cli_ptz",
    "beacon": "acn_mw.layer3_coordination.acfsync.cli_beacon",
    "sync": {
        "beacon-decode": "acn_mw.layer3_coordination.acfsync.cli_beacon_decode",
        "offset": "acn_mw.layer3_coordination.acfsync.cli_offset",
    },
}

GROUP_HELP = {"sync": "clock synchronisation tools on video files (ACFSync)"}


def _available(module_name: str) -> bool:
    try:
        return importlib.util.find_spec(module_name) is not None
    except ModuleNotFoundError:
        return False


def _help_of(module_name: str) -> str:
    """A module's HELP without importing its heavy dependencies: read from its source."""
    spec = importlib.util.find_spec(module_name)
    try:
        with open(spec.origin, encoding="utf-8") as source:
            for line in source:
                if line.startswith("HELP = "):
                    return line.split("=", 1)[1].strip().strip("\"'")
    except (OSError, TypeError):
        pass
    return ""


def _attach(parser: argparse.ArgumentParser, module_name: str) -> None:
    module = importlib.import_module(module_name)
    module.add_arguments(parser)
    parser.set_defaults(run=module.run)


def build_parser(argv: list[str]) -> argparse.ArgumentParser:
    words = [a for a in argv if not a.startswith("-")]
    parser = argparse.ArgumentParser(
        prog="acn",
        description="acn_mw: Active Camera Networks over Eclipse Zenoh (DRofACN, ENRA, ACFSync).",
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name, target in COMMANDS.items():
        if isinstance(target, dict):
            members = {k: m for k, m in target.items() if _available(m)}
            if not members:
                continue
            text = GROUP_HELP.get(name, "")
            group = sub.add_parser(name, help=text, description=text)
            group_sub = group.add_subparsers(dest="subcommand", required=True, metavar="SUBCOMMAND")
            for member, module_name in members.items():
                text = _help_of(module_name)
                member_parser = group_sub.add_parser(member, help=text, description=text)
                if words[:2] == [name, member]:
                    _attach(member_parser, module_name)
        elif _available(target):
            text = _help_of(target)
            command_parser = sub.add_parser(name, help=text, description=text)
            if words[:1] == [name]:
                _attach(command_parser, target)
    return parser


def main(argv: list[str] | None = None) -> int:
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


if __name__ == "__main__":
    sys.exit(main())
