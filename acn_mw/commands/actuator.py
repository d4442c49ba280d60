"""``acn actuator --driver {axis,sim} --listen ADDR …``: the standalone Actuators process (§4.2.2).

``--driver axis`` bridges the actuator socket protocol to an Axis camera's VAPIX PTZ API;
``--driver sim`` serves one simulated camera (the same drive ``acn world`` runs per camera),
handy for trying ``acn ptz``. The process checks the device first (an Axis camera's
credentials and limits), prints one ``serving …`` line when it accepts clients, and runs until
SIGINT / SIGTERM, then closes its clients and the socket and exits 0.
"""

from __future__ import annotations

import argparse
import asyncio
import logging
import signal
import ssl
import sys
import time

from acn_mw.layer0_sensing.actuator_protocol import parse_address
from acn_mw.layer0_sensing.actuator_server import ActuatorServer
from acn_mw.layer0_sensing.drive import Drive, DriveError, DriveLimits


log = logging.getLogger("acn.actuator")


def _floats(text: str, n_min: int, n_max: int, name: str) -> tuple[float, ...]:
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{name} {text!r}: expected numbers separated by commas") from None
    if not n_min <= len(values) <= n_max:
        raise argparse.ArgumentTypeError(f"{name} {text!r}: expected {n_min} to {n_max} numbers")
    return values


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--driver", choices=("axis", "sim"), required=True, help="which drive to serve")
    parser.add_argument("--listen", required=True, metavar="ADDR",
                        help="HOST:PORT (TCP) or a Unix socket path to serve the protocol on")
    parser.add_argument("--position", default="0,0,0", metavar="X,Y[,Z]",
                        help="the camera's position in the world, m (default 0,0,0)")
    parser.add_argument("--log-level", default="INFO", choices=("DEBUG", "INFO", "WARNING", "ERROR"))
    axis = parser.add_argument_group("--driver axis")
    axis.add_argument("--url", help="the camera, http://HOST[:PORT] or https://HOST[:PORT]")
    axis.add_argument("--user", help="a camera user allowed to control PTZ")
    axis.add_argument("--password-file", metavar="FILE", help="file holding the user's password (first line)")
    axis.add_argument("--camera", type=int, help="video channel of a multi-channel device (VAPIX camera=)")
    axis.add_argument("--timeout", type=float, default=3.0, help="seconds to wait for the camera (default 3)")
    axis.add_argument("--retries", type=int, default=2, help="retries of a failed request (default 2)")
    axis.add_argument("--poll-interval", type=float, default=0.2,
                      help="seconds between position polls while moving (default 0.2)")
    axis.add_argument("--pan-zero-heading", type=float, default=0.0, metavar="DEG",
                      help="world heading α (° counter-clockwise from +x) the camera looks along at pan 0")
    axis.add_argument("--pan-sign", type=int, choices=(-1, 1), default=-1,
                      help="-1: upright mount (pan grows clockwise seen from above), +1: ceiling mount")
    axis.add_argument("--ca-file", help="CA bundle to verify an https camera's certificate")
    axis.add_argument("--insecure", action="store_true",
                      help="do not verify an https camera's certificate (self-signed)")
    sim = parser.add_argument_group("--driver sim")
    sim.add_argument("--kind", choices=("mobile", "ptz"), default="ptz",
                     help="mobile: drives in the plane; ptz: fixed, pans only (default ptz)")
    sim.add_argument("--orientation", type=float, default=0.0, metavar="DEG", help="initial orientation α, °")
    sim.add_argument("--v-max", type=float, default=5.0, help="maximum speed, m/s (default 5)")
    sim.add_argument("--acceleration", type=float, default=2.5, help="acceleration, m/s² (default 2.5)")
    sim.add_argument("--pan-rate", type=float, default=90.0, help="pan rate of the head, °/s (default 90)")


class UsageError(Exception):
    pass


def _read_password(path: str) -> str:
    try:
        with open(path, encoding="utf-8") as f:
            password = f.readline().rstrip("\r\n")
    except OSError as exc:
        raise UsageError(f"--password-file {path}: cannot read it ({exc.strerror})") from None
    except UnicodeDecodeError:
        raise UsageError(f"--password-file {path}: not UTF-8 text") from None
    if not password:
        raise UsageError(f"--password-file {path}: the first line is empty")
    return password


def build_drive(args: argparse.Namespace) -> Drive:
    """The drive the arguments ask for; UsageError naming the bad value."""
    try:
        position = _floats(args.position, 2, 3, "--position")
    except argparse.ArgumentTypeError as exc:
        raise UsageError(str(exc)) from None
    x, y, z = (*position, 0.0)[:3]
    if args.driver == "sim":
        from acn_mw.layer0_sensing.sim_drive import SimulatedDrive
        start = time.monotonic()
        try:
            return SimulatedDrive(lambda: time.monotonic() - start, kind=args.kind, x=x, y=y, z=z,
                                  orientation_deg=args.orientation, v_max=args.v_max, accel=args.acceleration,
                                  pan_rate=args.pan_rate, limits=DriveLimits())
        except ValueError as exc:
            raise UsageError(str(exc)) from None
    from acn_mw.layer0_sensing.axis import AxisDrive, MountCalibration
    from acn_mw.layer0_sensing.vapix import VapixClient
    missing = [flag for flag, value in (("--url", args.url), ("--user", args.user),
                                        ("--password-file", args.password_file)) if not value]
    if missing:
        raise UsageError(f"--driver axis needs {', '.join(missing)}")
    context = None
    if args.url.startswith("https:"):
        context = ssl.create_default_context(cafile=args.ca_file)
        if args.insecure:
            context.check_hostname = False
            context.verify_mode = ssl.CERT_NONE
    try:
        client = VapixClient(args.url, args.user, _read_password(args.password_file), timeout=args.timeout,
                             retries=args.retries, camera=args.camera, ssl_context=context)
        if args.poll_interval <= 0:
            raise ValueError(f"--poll-interval {args.poll_interval}: must be > 0")
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    mount = MountCalibration(x=x, y=y, z=z, pan_zero_heading_deg=args.pan_zero_heading, pan_sign=args.pan_sign)
    return AxisDrive(client, mount, poll_interval=args.poll_interval)


async def serve(drive: Drive, listen: str) -> int:
    try:
        await drive.open()
    except DriveError as exc:
        print(f"acn actuator: {exc.message}", file=sys.stderr)
        await drive.close()
        return 1
    server = ActuatorServer(drive, listen)
    try:
        await server.start()
    except OSError as exc:
        print(f"acn actuator: cannot listen on {listen}: {exc.strerror or exc}", file=sys.stderr)
        await drive.close()
        return 1
    loop = asyncio.get_running_loop()
    stopping = asyncio.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        loop.add_signal_handler(sig, stopping.set)
    where = getattr(drive.client, "url", "simulated") if drive.driver == "axis" else f"simulated {drive.kind}"
    print(f"acn actuator: serving the {drive.driver} drive ({where}) on {server.address}", flush=True)
    await stopping.wait()
    log.info("stopping: %s", server.stats)
    await server.close()
    return 0


def run(args: argparse.Namespace) -> int:
    logging.basicConfig(level=args.log_level, format="%(asctime)s %(levelname)s %(name)s: %(message)s",
                        stream=sys.stdout)
    try:
        parse_address(args.listen)
    except ValueError as exc:
        print(f"acn actuator: --listen: {exc}", file=sys.stderr)
        return 2
    try:
        drive = build_drive(args)
    except UsageError as exc:
        print(f"acn actuator: {exc}", file=sys.stderr)
        return 2
    return asyncio.run(serve(drive, args.listen))
