"""The scenario flags of DESIGN.md §8, shared by ``acn sim``, ``acn up`` and ``acn config grid``.

Flags override a base :class:`ScenarioConfig` (each command has its own defaults); the result
is validated as a whole, and a bad value is reported under the flag's own name.
"""

from __future__ import annotations

import argparse
import json
from typing import Any

from pydantic import ValidationError

from acn_mw.config.base import ConfigError, problems_of
from acn_mw.config.scenario import ScenarioConfig, parse_grid

def _grid(text: str) -> int:
    """``NxN`` for argparse: its own message (not argparse's "invalid value") on a bad one."""
    try:
        return parse_grid(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


# flag → (scenario field, argparse type, metavar, help)
SCENARIO_FLAGS: dict[str, tuple[str, Any, str, str]] = {
    "--grid": ("grid", _grid, "NxN", "camera grid, e.g. 10x10"),
    "--area": ("area_m", float, "M", "side of the square surveillance area, m"),
    "--rate": ("rate", float, "R", "ToI arrival rate, ToIs/s"),
    "--duration": ("duration_s", float, "S", "whole simulated span, warm-up included, s"),
    "--warmup": ("warmup_s", float, "S", "initial span not counted in the report, s"),
    "--seed": ("seed", int, "N", "seed of every random draw"),
    "--policy": ("policy", str, "{drofacn,ptz,nocoord,oracle}", "coordination policy (oracle: acn sim only)"),
    "--target-speed": ("target_speed_m_s", float, "V", "ToI speed, m/s"),
    "--camera-speed": ("camera_speed_m_s", float, "V", "camera maximum speed, m/s"),
    "--trajectory": ("trajectory", str, "{straight,parabolic}", "shape of the ToIs' paths"),
    "--spread": ("spread_m", float, "M", "width of the entry band on each side, m"),
    "--sensing-factor": ("sensing_factor", float, "K", "perceiver sensing radius in units of a_r"),
    "--loc-error": ("loc_error_m", float, "H", "perceiver localization error radius, m"),
    "--loss-c2c": ("loss_c2c", float, "P", "camera-to-camera loss probability"),
    "--loss-perceiver": ("loss_perceiver", float, "P", "perceiver-to-camera loss probability"),
}
FIELD_TO_FLAG = {field: flag for flag, (field, *_rest) in SCENARIO_FLAGS.items()}
FIELD_TO_FLAG["enra.enabled"] = "--enra"


def add_scenario_arguments(parser: argparse.ArgumentParser, defaults: ScenarioConfig) -> None:
    group = parser.add_argument_group("scenario (DESIGN.md §8)")
    for flag, (field, kind, metavar, text) in SCENARIO_FLAGS.items():
        default = getattr(defaults, field)
        shown = f"{default}x{default}" if field == "grid" else default
        group.add_argument(flag, dest=f"scn_{field}", type=kind, metavar=metavar, default=None,
                           help=f"{text} (default: {shown})")
    group.add_argument("--enra", dest="scn_enra", action="store_true", default=None,
                       help="run ENRA, the center-of-movement reconfiguration")
    group.add_argument("--set", dest="scn_set", action="append", default=[], metavar="KEY=VALUE",
                       help="any other scenario key, e.g. --set timers.scheduler_s=0.25 (JSON value)")


def apply_set(data: dict, item: str, *, create: bool = False) -> None:
    """One ``--set KEY=VALUE`` (a dotted key; the value JSON, else a string) applied to a
    scenario's data; a missing section is made when ``create``, else it is an error. Raises
    ConfigError."""
    key, sep, raw = item.partition("=")
    if not sep:
        raise ConfigError("--set", [(item, raw, "expected KEY=VALUE")])
    try:
        value = json.loads(raw)
    except json.JSONDecodeError:
        value = raw
    target = data
    *parents, leaf = key.split(".")
    for part in parents:
        if create:
            target.setdefault(part, {})
        if not isinstance(target.get(part), dict):
            raise ConfigError("--set", [(key, value, f"{part!r} is not a section of the scenario")])
        target = target[part]
    target[leaf] = value


def scenario_from_args(args: argparse.Namespace, base: ScenarioConfig) -> ScenarioConfig:
    """``base`` with the flags given on the command line applied; raises ConfigError."""
    data = base.model_dump()
    for flag, (field, *_rest) in SCENARIO_FLAGS.items():
        value = getattr(args, f"scn_{field}", None)
        if value is not None:
            data[field] = value
    if getattr(args, "scn_enra", None):
        data["enra"]["enabled"] = True
    for item in getattr(args, "scn_set", []):
        apply_set(data, item)
    try:
        return ScenarioConfig.model_validate(data)
    except ValidationError as exc:
        problems = [(FIELD_TO_FLAG.get(path, path), value, message) for path, value, message in problems_of(exc)]
        raise ConfigError("scenario", problems) from None
