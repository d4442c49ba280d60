"""``acn actuator --driver {axis,onvif,eptz,sim} --listen ADDR …``: the standalone Actuators process (§4.2.2).

``--driver axis`` bridges the actuator socket protocol to an Axis camera's VAPIX PTZ API;
``--driver onvif`` to an ONVIF camera's PTZ service; ``--driver eptz`` serves an electronic
PTZ head over a real video (:mod:`acn_mw.layer0_sensing.eptz`) and publishes its view on the
frame bus as camera ``--camera-id`` (``acn/<net>/cam/<id>/frame``), where that camera's node
takes its capture images from; ``--driver sim`` serves one simulated
camera (the same drive ``acn world`` runs per camera), handy for trying ``acn ptz``. The
process checks the device first (a camera's credentials, PTZ node and limits), prints one
``serving …`` line when it accepts clients, and runs until SIGINT / SIGTERM, then closes its
clients and the socket and exits 0.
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
    parser.add_argument("--driver", choices=("axis", "onvif", "eptz", "sim"), required=True, help="which drive to serve")
    parser.add_argument("--listen", required=True, metavar="ADDR",
                        help="HOST:PORT (TCP) or a Unix socket path to serve the protocol on")
    parser.add_argument("--position", default="0,0,0", metavar="X,Y[,Z]",
                        help="the camera's position in the world, m (default 0,0,0)")
    parser.add_argument("--token-file", metavar="FILE",
                        help="TCP only: serve a client only after it sent the token on this file's first line "
                             "(16-256 characters; a node gives it as [actuator] token_file)")
    parser.add_argument("--log-level", default="INFO", choices=("DEBUG", "INFO", "WARNING", "ERROR"))
    camera = parser.add_argument_group("--driver axis and --driver onvif")
    camera.add_argument("--url", help="the camera, http://HOST[:PORT] or https://HOST[:PORT]")
    camera.add_argument("--user", help="a camera user allowed to control PTZ")
    camera.add_argument("--password-file", metavar="FILE", help="file holding the user's password (first line)")
    camera.add_argument("--timeout", type=float, default=3.0, help="seconds to wait for the camera (default 3)")
    camera.add_argument("--poll-interval", type=float, default=0.2,
                        help="seconds between position polls while moving (default 0.2)")
    camera.add_argument("--pan-zero-heading", type=float, default=0.0, metavar="DEG",
                        help="world heading α (° counter-clockwise from +x) the camera looks along at pan 0 "
                             "(--driver eptz: the overview camera's heading)")
    camera.add_argument("--pan-sign", type=int, choices=(-1, 1), default=-1,
                        help="-1: upright mount (pan grows clockwise seen from above), +1: ceiling mount")
    camera.add_argument("--insecure", action="store_true",
                        help="do not verify an https camera's certificate (self-signed); --driver onvif: "
                             "required for https, as onvif-zeep-async never verifies")
    axis = parser.add_argument_group("--driver axis")
    axis.add_argument("--camera", type=int, help="video channel of a multi-channel device (VAPIX camera=)")
    axis.add_argument("--retries", type=int, default=2, help="retries of a failed request (default 2)")
    axis.add_argument("--ca-file", help="CA bundle to verify an https camera's certificate")
    onvif = parser.add_argument_group("--driver onvif")
    onvif.add_argument("--profile", metavar="TOKEN",
                       help="media profile to drive (default: the first one with a PTZ configuration)")
    onvif.add_argument("--pan-range", default="-180,180", metavar="MIN,MAX",
                       help="degrees the generic pan space −1 … 1 spans (default -180,180; unused where the "
                            "camera offers spherical degrees)")
    onvif.add_argument("--tilt-range", default="-90,90", metavar="MIN,MAX",
                       help="degrees the generic tilt space −1 … 1 spans (default -90,90)")
    onvif.add_argument("--zoom-steps", default="1,9999", metavar="MIN,MAX",
                       help="zoom steps the generic zoom space 0 … 1 spans (default 1,9999, as Axis)")
    onvif.add_argument("--adjust-time", action="store_true",
                       help="sign requests with the camera's clock (read by GetSystemDateAndTime) when it is "
                            "far from this host's")
    sim = parser.add_argument_group("--driver sim")
    sim.add_argument("--kind", choices=("mobile", "ptz"), default="ptz",
                     help="mobile: drives in the plane; ptz: fixed, pans only (default ptz)")
    sim.add_argument("--orientation", type=float, default=0.0, metavar="DEG", help="initial orientation α, °")
    sim.add_argument("--v-max", type=float, default=5.0, help="maximum speed, m/s (default 5)")
    sim.add_argument("--acceleration", type=float, default=2.5, help="acceleration, m/s² (default 2.5)")
    sim.add_argument("--pan-rate", type=float, default=90.0, help="pan rate of the head, °/s (default 90; sim and "
                                                                   "eptz)")
    eptz = parser.add_argument_group("--driver eptz (the overview camera is at --position, looking along "
                                     "--pan-zero-heading)")
    eptz.add_argument("--video", metavar="FILE", help="the overview camera's video, played as live")
    eptz.add_argument("--camera-id", type=int, help="the camera id whose frame bus key carries the view")
    eptz.add_argument("--router", default="tcp/127.0.0.1:7447", metavar="ENDPOINT",
                      help="Zenoh router to publish the view through (default tcp/127.0.0.1:7447)")
    eptz.add_argument("--network", default="acn", help="network name, the <net> of the keys (default acn)")
    eptz.add_argument("--hfov", type=float, default=50.0, metavar="DEG",
                      help="the overview camera's horizontal field of view, ° (default 50)")
    eptz.add_argument("--principal", metavar="CX,CY", help="its principal point, px (default: the image centre)")
    eptz.add_argument("--overview-tilt", type=float, default=0.0, metavar="DEG",
                      help="its optical axis's elevation, ° (negative looks down; default 0)")
    eptz.add_argument("--view-size", metavar="WxH", help="size of the rendered view (default: the video's)")
    eptz.add_argument("--fps", type=float, help="frame rate to play the video at (default: the file's)")
    eptz.add_argument("--start-at", type=float, metavar="S",
                      help="host-clock seconds since midnight UTC at which frame 0 is exposed (share it with the "
                           "perceiver on the same video; default: now)")
    eptz.add_argument("--loop", action="store_true", help="play the video again at its end")
    eptz.add_argument("--tilt", type=float, help="the head's initial tilt, ° (default: the overview's image centre)")
    eptz.add_argument("--zoom", type=int, default=100, help="initial zoom, 1/100 magnification (default 100 = 1×)")
    eptz.add_argument("--zoom-max", type=int, default=800, help="largest zoom (default 800 = 8×)")
    eptz.add_argument("--tilt-rate", type=float, default=60.0, help="tilt rate, °/s (default 60)")
    eptz.add_argument("--zoom-rate", type=float, default=400.0, help="zoom rate, steps/s (default 400 = 4×/s)")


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
    if args.driver == "eptz":
        return _eptz_drive(args, (x, y, z))
    if args.driver == "sim":
        from acn_mw.layer0_sensing.sim_drive import SimulatedDrive
        start = time.monotonic()
        try:
            return SimulatedDrive(lambda: time.monotonic() - start, kind=args.kind, x=x, y=y, z=z,
                                  orientation_deg=args.orientation, v_max=args.v_max, accel=args.acceleration,
                                  pan_rate=args.pan_rate, limits=DriveLimits())
        except ValueError as exc:
            raise UsageError(str(exc)) from None
    missing = [flag for flag, value in (("--url", args.url), ("--user", args.user),
                                        ("--password-file", args.password_file)) if not value]
    if missing:
        raise UsageError(f"--driver {args.driver} needs {', '.join(missing)}")
    if args.poll_interval <= 0:
        raise UsageError(f"--poll-interval {args.poll_interval}: must be > 0")
    if args.timeout <= 0:
        raise UsageError(f"--timeout {args.timeout}: must be > 0")
    from acn_mw.layer0_sensing.drive import MountCalibration
    mount = MountCalibration(x=x, y=y, z=z, pan_zero_heading_deg=args.pan_zero_heading, pan_sign=args.pan_sign)
    password = _read_password(args.password_file)
    if args.driver == "onvif":
        return _onvif_drive(args, password, mount)
    from acn_mw.layer0_sensing.axis import AxisDrive
    from acn_mw.layer0_sensing.vapix import VapixClient
    context = None
    if args.url.startswith("https:"):
        context = ssl.create_default_context(cafile=args.ca_file)
        if args.insecure:
            context.check_hostname = False
            context.verify_mode = ssl.CERT_NONE
    try:
        client = VapixClient(args.url, args.user, password, timeout=args.timeout, retries=args.retries,
                             camera=args.camera, ssl_context=context)
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    return AxisDrive(client, mount, poll_interval=args.poll_interval)


def _onvif_drive(args: argparse.Namespace, password: str, mount) -> Drive:
    for flag, value in (("--camera", args.camera), ("--ca-file", args.ca_file)):
        if value is not None:
            raise UsageError(f"{flag} is for --driver axis" + (
                "; onvif-zeep-async does not verify certificates, so --driver onvif takes --insecure instead"
                if flag == "--ca-file" else ""))
    if args.url.startswith("https:") and not args.insecure:
        raise UsageError(f"--url {args.url}: onvif-zeep-async does not verify an https camera's certificate; "
                         "pass --insecure to go on without that check (the password is sent as a digest)")
    try:
        ranges = {flag: _floats(text, 2, 2, flag) for flag, text in (
            ("--pan-range", args.pan_range), ("--tilt-range", args.tilt_range), ("--zoom-steps", args.zoom_steps))}
    except argparse.ArgumentTypeError as exc:
        raise UsageError(str(exc)) from None
    zoom = tuple(int(v) for v in ranges["--zoom-steps"])
    for flag, (lo, hi) in ranges.items():
        if not hi > lo:
            raise UsageError(f"{flag} {lo:g},{hi:g}: the maximum must be above the minimum")
    if not 0 <= zoom[0] < zoom[1] <= 99_999:
        raise UsageError(f"--zoom-steps {args.zoom_steps}: expected 0 ≤ MIN < MAX ≤ 99999")
    from acn_mw.layer0_sensing.onvif import OnvifDrive
    try:
        return OnvifDrive(args.url, args.user, password, mount, profile=args.profile, timeout=args.timeout,
                          poll_interval=args.poll_interval, pan_range=ranges["--pan-range"],
                          tilt_range=ranges["--tilt-range"], zoom_steps=zoom, adjust_time=args.adjust_time)
    except ValueError as exc:
        raise UsageError(str(exc)) from None


def _eptz_drive(args: argparse.Namespace, position: tuple[float, float, float]) -> Drive:
    from acn_mw.layer0_sensing.eptz import EptzDrive
    from acn_mw.layer0_sensing.pinhole import PinholeCamera
    from acn_mw.layer0_sensing.video import VideoError, VideoReader

    if not args.video:
        raise UsageError("--driver eptz needs --video FILE")
    if args.camera_id is None or not 0 <= args.camera_id <= 0xFFFFFFFE:
        raise UsageError("--driver eptz needs --camera-id N (0 … 4294967294): the camera whose frames it serves")
    try:
        with VideoReader(args.video) as probe:
            first = probe.read()
            fps = args.fps or probe.fps
    except VideoError as exc:
        raise UsageError(f"--video {args.video}: {exc}") from None
    if first is None:
        raise UsageError(f"--video {args.video}: it holds no frame")
    if not fps or fps <= 0:
        raise UsageError(f"--video {args.video}: its frame rate is unknown; give --fps")
    height, width = first.shape[:2]
    try:
        cx, cy = _floats(args.principal, 2, 2, "--principal") if args.principal else (None, None)
        view = None
        if args.view_size:
            w, sep, h = args.view_size.partition("x")
            if not (sep and w.isdigit() and h.isdigit()):
                raise argparse.ArgumentTypeError(f"--view-size {args.view_size!r}: expected WxH, e.g. 768x576")
            view = (int(w), int(h))
    except argparse.ArgumentTypeError as exc:
        raise UsageError(str(exc)) from None
    try:
        base = PinholeCamera.from_fov(width, height, args.hfov, position, args.pan_zero_heading, args.overview_tilt)
        overview = PinholeCamera(width, height, base.focal_px, position, args.pan_zero_heading, args.overview_tilt,
                                 cx=cx, cy=cy)
        drive = EptzDrive(overview, view_size=view, pan_rate=args.pan_rate, tilt_rate=args.tilt_rate,
                          zoom_rate=args.zoom_rate, zoom_max=args.zoom_max, tilt=args.tilt, zoom=args.zoom)
    except DriveError as exc:
        raise UsageError(f"--tilt/--zoom: {exc.message}") from None
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    args.fps = fps  # as resolved from the file
    return drive


class _EptzViews:
    """The e-PTZ's view thread and its frame bus publisher, for the life of the server."""

    def __init__(self, drive, args: argparse.Namespace):
        self.drive, self.args = drive, args
        self.session = self.publisher = self.views = None
        self.stop_event = None

    def start(self) -> None:
        import threading

        import zenoh

        from acn_mw.config.node import ZenohSection
        from acn_mw.cross_layer.frame_bus import FramePublisher
        from acn_mw.layer0_sensing.eptz import ViewPublisher
        from acn_mw.layer0_sensing.live import LivePlayback, start_instant
        from acn_mw.layer1_comm.zenoh_io.session import open_session

        try:
            section = ZenohSection(connect=[self.args.router])
        except ValueError as exc:
            raise UsageError(f"--router {self.args.router!r}: {exc.errors()[0]['msg']}") from None
        try:
            self.session = open_session(section)
        except zenoh.ZError as exc:
            raise UsageError(f"cannot open the Zenoh session (connect {self.args.router}): {exc}") from None
        self.publisher = FramePublisher(self.session, self.args.network, self.args.camera_id)
        self.stop_event = threading.Event()
        host = self.drive.clock
        start = start_instant(host.now(), self.args.start_at, 0.0)
        source = LivePlayback(self.args.video, host, start, self.args.fps, host, loop=self.args.loop,
                              wait=self.stop_event.wait)
        self.views = ViewPublisher(self.drive, source, self.publisher.publish, lambda: self.publisher.has_subscribers)
        self.views.start()

    def where(self) -> str:
        return f"{self.args.video} at {self.args.fps:g} fps, view on {self.publisher.key}"

    def stop(self) -> None:
        if self.views is not None:
            self.views.stop(self.stop_event.set)
            self.views.source.close()
            log.info("views: %s", vars(self.views.stats))
        if self.publisher is not None:
            self.publisher.close()
        if self.session is not None:
            self.session.close()


async def serve(drive: Drive, listen: str, views: _EptzViews | None = None, token: str | None = None) -> int:
    try:
        await drive.open()
    except DriveError as exc:
        print(f"acn actuator: {exc.message}", file=sys.stderr)
        await drive.close()
        return 1
    server = ActuatorServer(drive, listen, token=token)
    try:
        await server.start()
    except OSError as exc:
        print(f"acn actuator: cannot listen on {listen}: {exc.strerror or exc}", file=sys.stderr)
        await drive.close()
        return 1
    if views is not None:
        try:
            views.start()
        except UsageError as exc:
            print(f"acn actuator: {exc}", file=sys.stderr)
            views.stop()
            await server.close()
            return 1
    loop = asyncio.get_running_loop()
    stopping = asyncio.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        loop.add_signal_handler(sig, stopping.set)
    where = {"axis": lambda: drive.client.url, "onvif": lambda: f"{drive.url}, profile {drive.profile_token}",
             "eptz": lambda: views.where()}.get(drive.driver, lambda: f"simulated {drive.kind}")()
    print(f"acn actuator: serving the {drive.driver} drive ({where}) on {server.address}", flush=True)
    await stopping.wait()
    log.info("stopping: %s", server.stats)
    await server.close()
    if views is not None:
        views.stop()
    return 0


def run(args: argparse.Namespace) -> int:
    logging.basicConfig(level=args.log_level, format="%(asctime)s %(levelname)s %(name)s: %(message)s",
                        stream=sys.stdout)
    try:
        address = parse_address(args.listen)
    except ValueError as exc:
        print(f"acn actuator: --listen: {exc}", file=sys.stderr)
        return 2
    token = None
    if args.token_file is not None:
        from acn_mw.config.node import read_token

        if address.kind != "tcp":
            print(f"acn actuator: --token-file is for a TCP --listen; {args.listen!r} is a Unix socket, whose "
                  "file permissions (0600) decide who may connect", file=sys.stderr)
            return 2
        try:
            token = read_token(args.token_file)
        except ValueError as exc:
            print(f"acn actuator: --token-file: {exc}", file=sys.stderr)
            return 2
    try:
        drive = build_drive(args)
    except UsageError as exc:
        print(f"acn actuator: {exc}", file=sys.stderr)
        return 2
    return asyncio.run(serve(drive, args.listen, _EptzViews(drive, args) if args.driver == "eptz" else None, token))
