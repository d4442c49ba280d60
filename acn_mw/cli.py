"""``acn``: the project's command line (DESIGN.md §10).

Each subcommand lives beside the code it drives, in a module with ``HELP``,
``add_arguments(parser)`` and ``run(args) -> exit code``. Only the chosen subcommand's module
is imported, so ``acn --help`` and light commands start fast.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from acn_mw.config.base import ConfigError

# name → (module, one-line help)
COMMANDS: dict[str, tuple[str, str]] = {
    "config": ("acn_mw.config.cli", "validate a config file, or generate the configs of an n×n network"),
}


def build_parser(chosen: str | None) -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="acn",
        description="acn_mw: Active Camera Networks over Eclipse Zenoh (DRofACN, ENRA, ACFSync).",
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name, (module_name, text) in COMMANDS.items():
        sub_parser = sub.add_parser(name, help=text, description=text)
        if name == chosen:
            module = importlib.import_module(module_name)
            module.add_arguments(sub_parser)
            sub_parser.set_defaults(run=module.run)
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    chosen = next((a for a in argv if not a.startswith("-")), None)
    args = build_parser(chosen if chosen in COMMANDS else None).parse_args(argv)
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
