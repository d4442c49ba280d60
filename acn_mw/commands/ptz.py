"""``acn ptz --connect ADDR {goto,moveto,move,stop,query,preset}``: an operator client of the actuator protocol.

``goto`` sends an absolute pan/tilt/zoom, ``moveto`` a pose (x, y, z, α), ``move`` continuous
speeds, ``stop`` stops; ``--wait`` waits for the drive's ``arrived`` (or ``stopped``) event and
prints where it ended. ``query`` prints the drive's state, ``--json`` for programs.
``preset list`` / ``preset goto TOKEN`` / ``preset set NAME`` use the camera's presets (ONVIF).
"""

from __future__ import annotations

import argparse
import json
import sys

from acn_mw.layer0_sensing.actuator_client import ActuatorError, SyncActuatorClient
from acn_mw.layer0_sensing.actuator_protocol import parse_address
from acn_mw.layer0_sensing.drive import DriveState, Preset



def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--connect", required=True, metavar="ADDR",
                        help="the actuator server, HOST:PORT or a Unix socket path")
    parser.add_argument("--timeout", type=float, default=5.0, help="seconds to wait for a reply (default 5)")
    parser.add_argument("--token-file", metavar="FILE", help="the token of a TCP server started with one (first line)")
    sub = parser.add_subparsers(dest="ptz_command", required=True, metavar="{goto,moveto,move,stop,query,preset}")
    goto = sub.add_parser("goto", help="absolute pan (°), tilt (°) and zoom (device steps)")
    goto.add_argument("--pan", type=float, help="pan, °")
    goto.add_argument("--tilt", type=float, help="tilt, °")
    goto.add_argument("--zoom", type=int, help="zoom, device steps (Axis: 1 … 9999)")
    moveto = sub.add_parser("moveto", help="go to a pose: position (m) and world orientation α (°)")
    moveto.add_argument("--x", type=float, required=True, help="x, m")
    moveto.add_argument("--y", type=float, required=True, help="y, m")
    moveto.add_argument("--z", type=float, default=0.0, help="z, m (default 0)")
    moveto.add_argument("--orientation", type=float, required=True, help="α, ° counter-clockwise from +x")
    preset = sub.add_parser("preset", help="the camera's presets: list, goto, set")
    preset_sub = preset.add_subparsers(dest="preset_command", required=True, metavar="{list,goto,set}")
    listing = preset_sub.add_parser("list", help="print every preset: token, name, where it points")
    listing.add_argument("--json", action="store_true", help="print JSON")
    preset_goto = preset_sub.add_parser("goto", help="go to a preset")
    preset_goto.add_argument("token", help="the preset's token (as `preset list` prints it)")
    preset_set = preset_sub.add_parser("set", help="store the current position as a preset; prints its token")
    preset_set.add_argument("name", help="the preset's name (at most 64 characters)")
    preset_set.add_argument("--token", help="overwrite this existing preset instead of making a new one")
    for command in (goto, moveto, preset_goto):
        command.add_argument("--wait", action="store_true", help="wait until the drive reports arrival")
        command.add_argument("--json", action="store_true", help="with --wait: print the final state as JSON")
    move = sub.add_parser("move", help="continuous pan/tilt/zoom at speeds in percent, until stop")
    move.add_argument("--pan-speed", type=int, default=0, help="-100 … 100 (default 0)")
    move.add_argument("--tilt-speed", type=int, default=0, help="-100 … 100 (default 0)")
    move.add_argument("--zoom-speed", type=int, default=0, help="-100 … 100 (default 0)")
    sub.add_parser("stop", help="stop every motion")
    query = sub.add_parser("query", help="print the drive's pose, motion and limits")
    query.add_argument("--json", action="store_true", help="print JSON")


def state_json(state: DriveState) -> dict:
    lim = state.limits
    return {
        "driver": state.driver, "kind": state.kind, "x_m": state.x, "y_m": state.y, "z_m": state.z,
        "orientation_deg": state.orientation_deg, "pan_deg": state.pan_deg, "tilt_deg": state.tilt_deg,
        "zoom": state.zoom, "moving": state.moving, "arrived": state.arrived,
        "limits": {"pan_deg": [lim.pan_min, lim.pan_max], "tilt_deg": [lim.tilt_min, lim.tilt_max],
                   "zoom": [lim.zoom_min, lim.zoom_max]},
    }


def state_text(state: DriveState) -> str:
    lim = state.limits
    motion = "moving" if state.moving else ("arrived" if state.arrived else "at rest")
    return (f"{state.driver} {state.kind} drive, {motion}\n"
            f"  position     x {state.x:.3f} m  y {state.y:.3f} m  z {state.z:.3f} m\n"
            f"  orientation  {state.orientation_deg:.2f}°\n"
            f"  pan {state.pan_deg:.2f}°  tilt {state.tilt_deg:.2f}°  zoom {state.zoom}\n"
            f"  limits       pan {lim.pan_min:g} … {lim.pan_max:g}°, tilt {lim.tilt_min:g} … {lim.tilt_max:g}°, "
            f"zoom {lim.zoom_min} … {lim.zoom_max}")


def preset_json(preset: Preset) -> dict:
    return {"token": preset.token, "name": preset.name, "pan_deg": preset.pan_deg, "tilt_deg": preset.tilt_deg,
            "zoom": preset.zoom}


def preset_text(preset: Preset) -> str:
    where = "  ".join(f"{label} {value}" for label, value in (
        ("pan", None if preset.pan_deg is None else f"{preset.pan_deg:.2f}°"),
        ("tilt", None if preset.tilt_deg is None else f"{preset.tilt_deg:.2f}°"),
        ("zoom", preset.zoom)) if value is not None)
    return f"{preset.token}\t{preset.name}" + (f"\t{where}" if where else "")


def _preset(client: SyncActuatorClient, args: argparse.Namespace) -> int:
    if args.preset_command == "list":
        presets = client.presets()
        if args.json:
            print(json.dumps([preset_json(p) for p in presets]))
        else:
            print("\n".join(preset_text(p) for p in presets) if presets else "no presets")
        return 0
    if args.preset_command == "goto":
        return _finish(client, client.goto_preset(args.token), args)
    print(client.set_preset(args.name, args.token))
    return 0


def _print_state(state: DriveState, as_json: bool) -> None:
    print(json.dumps(state_json(state)) if as_json else state_text(state))


def _finish(client: SyncActuatorClient, eta: float | None, args: argparse.Namespace) -> int:
    if not args.wait:
        print("ok" + (f" (expected to arrive in {eta:.2f} s)" if eta else ""))
        return 0
    limit = (eta or 0.0) + 30.0
    while True:
        event = client.next_event(limit)
        if event.event in ("arrived", "stopped"):
            break
    if not args.json:
        print(event.event)
    _print_state(event.state, args.json)
    return 0 if event.event == "arrived" else 1


def run(args: argparse.Namespace) -> int:
    try:
        parse_address(args.connect)
    except ValueError as exc:
        print(f"acn ptz: --connect: {exc}", file=sys.stderr)
        return 2
    if args.timeout <= 0:
        print(f"acn ptz: --timeout {args.timeout}: must be > 0", file=sys.stderr)
        return 2
    if args.ptz_command == "goto" and args.pan is None and args.tilt is None and args.zoom is None:
        print("acn ptz goto: give at least one of --pan, --tilt, --zoom", file=sys.stderr)
        return 2
    token = None
    if args.token_file is not None:
        from acn_mw.config.node import read_token

        try:
            token = read_token(args.token_file)
        except ValueError as exc:
            print(f"acn ptz: --token-file: {exc}", file=sys.stderr)
            return 2
    try:
        with SyncActuatorClient(args.connect, request_timeout=args.timeout, token=token) as client:
            client.drain_events()
            if args.ptz_command == "goto":
                return _finish(client, client.absolute(args.pan, args.tilt, args.zoom), args)
            if args.ptz_command == "moveto":
                return _finish(client, client.move_to(args.x, args.y, args.z, args.orientation), args)
            if args.ptz_command == "move":
                client.continuous(args.pan_speed, args.tilt_speed, args.zoom_speed)
                print("ok")
                return 0
            if args.ptz_command == "stop":
                client.stop()
                print("ok")
                return 0
            if args.ptz_command == "preset":
                return _preset(client, args)
            _print_state(client.query(), args.json)
            return 0
    except ActuatorError as exc:
        command = args.ptz_command + (f" {args.preset_command}" if args.ptz_command == "preset" else "")
        print(f"acn ptz {command}: {exc.code}: {exc.message}", file=sys.stderr)
        return 1
