"""An HTTP server that behaves as the ONVIF specifications say a PTZ camera does.

It stands in for the one thing that cannot exist here — a camera — as fake_axis.py does for
VAPIX. Its SOAP is built and read with zeep from the WSDLs onvif-zeep-async ships (the
client's own contract): ``devicemgmt.wsdl`` (GetSystemDateAndTime, GetCapabilities,
GetServices at ``/onvif/device_service``), ``media.wsdl`` (GetProfiles at
``/onvif/media_service``) and ``ptz.wsdl`` (GetNodes, GetConfigurations, GetStatus,
AbsoluteMove, RelativeMove, ContinuousMove, Stop, GetPresets, GotoPreset, SetPreset at
``/onvif/ptz_service``). What it follows:

- ONVIF Core: WS-Security UsernameToken with PasswordDigest = Base64(SHA-1(nonce + created +
  password)) on every operation except the pre-authentication ones (GetSystemDateAndTime,
  GetCapabilities, GetServices); a missing or wrong token, a replayed nonce or a ``Created``
  more than ``created_window`` s from the device's clock is answered HTTP 400 with the fault
  ONVIF documents: ``env:Sender`` / ``ter:NotAuthorized``, "Sender not Authorized";
- ONVIF PTZ: generic spaces — pan/tilt position −1 … 1, zoom 0 … 1, translations as
  differences of positions, velocities −1 … 1 of the top speed — and, with ``spherical``,
  the spherical position and translation spaces in degrees (pan −180 … 180, tilt −90 … 90);
  an omitted pan/tilt or zoom in ContinuousMove leaves that group as it is, zero stops it;
  SetPreset fails while moving (``ter:MovingPTZ``), an unknown preset token is
  ``ter:InvalidArgVal`` / ``ter:NoToken``, an operation the node has no space for is
  ``ter:ActionNotSupported``;
- behaviours seen on real cameras, as options: ``continuous_only`` (the node lists only
  velocity spaces), ``continuous_zoom`` (only the zoom is continuous-only), ``frozen_move_status`` (MoveStatus says IDLE even while moving),
  ``no_ptz`` (no PTZ service), ``delay`` (seconds before every answer), ``clock_offset``
  (seconds the device's clock is ahead), ``preset_positions=False`` (GetPresets does not say
  where a preset points, which the schema allows).

The head moves at ``speed`` generic units per second (pan and tilt; ``zoom_speed`` for zoom).
Every request is recorded in ``requests`` (service, operation, whether it authenticated, the
HTTP status, the parameters as zeep read them).

Run it by hand to try ``acn actuator --driver onvif``::

    python tests/layer0_sensing/fake_onvif.py --port 8000 --user admin --password-file pw.txt
"""

from __future__ import annotations

import argparse
import base64
import datetime as dt
import hashlib
import http.server
import pathlib
import threading
import time
import traceback

import onvif
import zeep
import zeep.helpers
from lxml import etree
from zeep.transports import Transport

WSDL = pathlib.Path(onvif.__file__).parent / "wsdl"
SOAP_ENV = "http://www.w3.org/2003/05/soap-envelope"
WSSE = "http://docs.oasis-open.org/wss/2004/01/oasis-200401-wss-wssecurity-secext-1.0.xsd"
WSU = "http://docs.oasis-open.org/wss/2004/01/oasis-200401-wss-wssecurity-utility-1.0.xsd"
PASSWORD_DIGEST = ("http://docs.oasis-open.org/wss/2004/01/oasis-200401-wss-username-token-profile-1.0"
                   "#PasswordDigest")
SPACES = "http://www.onvif.org/ver10/tptz/"
PT_POSITION = SPACES + "PanTiltSpaces/PositionGenericSpace"
PT_DEGREES = SPACES + "PanTiltSpaces/SphericalPositionSpaceDegrees"
PT_TRANSLATION = SPACES + "PanTiltSpaces/TranslationGenericSpace"
PT_TRANSLATION_DEGREES = SPACES + "PanTiltSpaces/SphericalTranslationSpaceDegrees"
PT_VELOCITY = SPACES + "PanTiltSpaces/VelocityGenericSpace"
PT_SPEED = SPACES + "PanTiltSpaces/GenericSpeedSpace"
ZOOM_POSITION = SPACES + "ZoomSpaces/PositionGenericSpace"
ZOOM_TRANSLATION = SPACES + "ZoomSpaces/TranslationGenericSpace"
ZOOM_VELOCITY = SPACES + "ZoomSpaces/VelocityGenericSpace"
ZOOM_SPEED = SPACES + "ZoomSpaces/ZoomGenericSpeedSpace"
PRE_AUTH = {"GetSystemDateAndTime", "GetCapabilities", "GetServices", "GetServiceCapabilities"}
SERVICES = {  # path: (WSDL, binding, namespace)
    "/onvif/device_service": ("devicemgmt.wsdl", "{http://www.onvif.org/ver10/device/wsdl}DeviceBinding",
                              "http://www.onvif.org/ver10/device/wsdl"),
    "/onvif/media_service": ("media.wsdl", "{http://www.onvif.org/ver10/media/wsdl}MediaBinding",
                             "http://www.onvif.org/ver10/media/wsdl"),
    "/onvif/ptz_service": ("ptz.wsdl", "{http://www.onvif.org/ver20/ptz/wsdl}PTZBinding",
                           "http://www.onvif.org/ver20/ptz/wsdl"),
}


class _LocalFiles(Transport):
    """Load the WSDLs and schemas from the package's folder, nothing from the network."""

    def load(self, url):
        return pathlib.Path(url).read_bytes()


_bindings: dict[str, tuple] = {}
_bindings_lock = threading.Lock()


def bindings() -> dict[str, tuple]:
    """path → (binding, schema, {request element: operation}); loaded once per process."""
    with _bindings_lock:
        if not _bindings:
            for path, (wsdl, name, _) in SERVICES.items():
                client = zeep.Client(str(WSDL / wsdl), transport=_LocalFiles())
                binding = client.wsdl.bindings[name]
                ops = {op.input.body.qname: op for op in binding._operations.values()}
                _bindings[path] = (binding, client.wsdl.types, ops)
    return _bindings


class Fault(Exception):
    """A SOAP 1.2 fault: ``code`` Sender (HTTP 400) or Receiver (500), ONVIF ``ter:`` subcodes."""

    def __init__(self, code: str, subcodes: list[str], reason: str):
        super().__init__(reason)
        self.code, self.subcodes, self.reason = code, subcodes, reason

    def envelope(self) -> bytes:
        nsmap = {"env": SOAP_ENV, "ter": "http://www.onvif.org/ver10/error"}
        root = etree.Element(f"{{{SOAP_ENV}}}Envelope", nsmap=nsmap)
        fault = etree.SubElement(etree.SubElement(root, f"{{{SOAP_ENV}}}Body"), f"{{{SOAP_ENV}}}Fault")
        parent = etree.SubElement(fault, f"{{{SOAP_ENV}}}Code")
        etree.SubElement(parent, f"{{{SOAP_ENV}}}Value").text = f"env:{self.code}"
        for sub in self.subcodes:
            parent = etree.SubElement(parent, f"{{{SOAP_ENV}}}Subcode")
            etree.SubElement(parent, f"{{{SOAP_ENV}}}Value").text = sub
        text = etree.SubElement(etree.SubElement(fault, f"{{{SOAP_ENV}}}Reason"), f"{{{SOAP_ENV}}}Text")
        text.set("{http://www.w3.org/XML/1998/namespace}lang", "en")
        text.text = self.reason
        return etree.tostring(root, xml_declaration=True, encoding="utf-8")


class Head:
    """Pan, tilt (generic −1 … 1) and zoom (0 … 1) moving toward goals or at velocities."""

    LOW, HIGH = (-1.0, -1.0, 0.0), (1.0, 1.0, 1.0)

    def __init__(self, speed: float, zoom_speed: float):
        self.top = (speed, speed, zoom_speed)
        self.t0 = time.monotonic()
        self.start = [0.0, 0.0, 0.0]
        self.goal: list[float | None] = [None, None, None]
        self.rate = [0.0, 0.0, 0.0]  # toward the goal (units/s, > 0), or a signed velocity without one

    def _at(self, axis: int, t: float) -> float:
        lo, hi, dt_ = self.LOW[axis], self.HIGH[axis], t - self.t0
        goal = self.goal[axis]
        if goal is None:
            return min(max(self.start[axis] + self.rate[axis] * dt_, lo), hi)
        step, delta = self.rate[axis] * dt_, goal - self.start[axis]
        return goal if abs(delta) <= step else self.start[axis] + step * (1 if delta > 0 else -1)

    def position(self) -> list[float]:
        t = time.monotonic()
        return [self._at(i, t) for i in range(3)]

    def moving(self) -> list[bool]:
        t = time.monotonic()
        return [abs(self._at(i, t + 0.01) - self._at(i, t)) > 1e-12 for i in range(3)]

    def _rebase(self) -> None:
        self.start, self.t0 = self.position(), time.monotonic()

    def move(self, goals: list[float | None], speed: list[float]) -> None:
        """Go to ``goals`` (None: leave that axis) at ``speed`` (0 … 1) of the top speed."""
        self._rebase()
        for axis, goal in enumerate(goals):
            if goal is not None:
                self.goal[axis] = min(max(goal, self.LOW[axis]), self.HIGH[axis])
                self.rate[axis] = self.top[axis] * speed[axis]

    def velocity(self, velocities: list[float | None]) -> None:
        """Move at ``velocities`` (−1 … 1 of the top speed; None: leave that axis)."""
        self._rebase()
        for axis, v in enumerate(velocities):
            if v is not None:
                self.goal[axis], self.rate[axis] = None, v * self.top[axis]

    def stop(self, axes: list[int]) -> None:
        self._rebase()
        for axis in axes:
            self.goal[axis], self.rate[axis] = None, 0.0


class FakeOnvifCamera:
    """A running fake ONVIF PTZ camera on 127.0.0.1; ``url`` to reach it, ``requests`` to inspect."""

    def __init__(self, user: str = "admin", password: str = "pass", *, port: int = 0, speed: float = 2.0,
                 zoom_speed: float = 2.0, continuous_only: bool = False, frozen_move_status: bool = False,
                 spherical: bool = False, no_ptz: bool = False, delay: float = 0.0, clock_offset: float = 0.0,
                 created_window: float = 300.0, pan_tilt_limits: tuple | None = None,
                 preset_positions: bool = True, continuous_zoom: bool = False):
        bindings()
        self.user, self.password = user, password
        self.continuous_only, self.frozen_move_status = continuous_only, frozen_move_status
        self.spherical, self.no_ptz, self.delay = spherical, no_ptz, delay
        self.clock_offset, self.created_window = clock_offset, created_window
        self.pan_tilt_limits = pan_tilt_limits
        self.preset_positions = preset_positions
        self.continuous_zoom = continuous_zoom or continuous_only
        self.head = Head(speed, zoom_speed)
        self.presets: dict[str, tuple[str, list[float]]] = {}
        self.requests: list[dict] = []
        self.nonces: set[bytes] = set()
        self.lock = threading.Lock()
        camera = self

        class Handler(http.server.BaseHTTPRequestHandler):
            protocol_version = "HTTP/1.1"

            def log_message(self, *args):
                pass

            def do_POST(self):
                camera.handle(self)

        self.server = http.server.ThreadingHTTPServer(("127.0.0.1", port), Handler)
        self.server.daemon_threads = True
        self.thread = threading.Thread(target=self.server.serve_forever, daemon=True)

    @property
    def url(self) -> str:
        return f"http://127.0.0.1:{self.server.server_address[1]}"

    def start(self) -> FakeOnvifCamera:
        self.thread.start()
        return self

    def stop(self) -> None:
        self.server.shutdown()
        self.server.server_close()

    def operations(self, service: str | None = None) -> list[str]:
        """The operations received so far (of one service: "device", "media", "ptz")."""
        return [r["operation"] for r in self.requests if service is None or r["service"] == service]

    def now(self) -> dt.datetime:
        return dt.datetime.now(dt.timezone.utc) + dt.timedelta(seconds=self.clock_offset)

    # --- HTTP and SOAP ----------------------------------------------------------------------

    def handle(self, handler) -> None:
        body = handler.rfile.read(int(handler.headers.get("Content-Length") or 0))
        entry = {"service": handler.path.rsplit("/", 1)[-1].removesuffix("_service"), "operation": None,
                 "auth": None, "status": None, "params": None}
        self.requests.append(entry)
        if self.delay:
            time.sleep(self.delay)
        try:
            status, answer = 200, self.answer(handler.path, body, entry)
        except Fault as fault:
            status, answer = (400 if fault.code == "Sender" else 500), fault.envelope()
        except Exception as exc:  # a bug here: answer it as a device would, and show it
            traceback.print_exc()
            status, answer = 500, Fault("Receiver", ["ter:Action"], f"{type(exc).__name__}: {exc}").envelope()
        entry["status"] = status
        try:
            handler.send_response(status)
            handler.send_header("Content-Type", "application/soap+xml; charset=utf-8")
            handler.send_header("Content-Length", str(len(answer)))
            handler.end_headers()
            handler.wfile.write(answer)
        except (BrokenPipeError, ConnectionResetError):  # the client gave up waiting
            handler.close_connection = True

    def answer(self, path: str, body: bytes, entry: dict) -> bytes:
        if path not in SERVICES or (self.no_ptz and path == "/onvif/ptz_service"):
            raise Fault("Sender", ["ter:InvalidArgVal"], f"no service at {path}")
        try:
            envelope = etree.fromstring(body, etree.XMLParser(resolve_entities=False, no_network=True))
        except etree.XMLSyntaxError as exc:
            raise Fault("Sender", ["ter:WellFormed"], f"not XML: {exc}") from None
        request = envelope.find(f"{{{SOAP_ENV}}}Body")
        request = request[0] if request is not None and len(request) else None
        binding, schema, ops = bindings()[path]
        operation = ops.get(request.tag) if request is not None else None
        if operation is None:
            raise Fault("Sender", ["ter:ActionNotSupported"], "the service has no such operation")
        entry["operation"] = operation.name
        entry["auth"] = self.authenticate(envelope)
        if operation.name not in PRE_AUTH and entry["auth"] != "ok":
            raise Fault("Sender", ["ter:NotAuthorized"], "Sender not Authorized")
        params = zeep.helpers.serialize_object(operation.input.body.parse(request, schema), dict)
        entry["params"] = params
        handler = getattr(self, f"op_{operation.name}", None)
        if handler is None:
            raise Fault("Receiver", ["ter:ActionNotSupported"], f"{operation.name} is not implemented here")
        with self.lock:
            values = handler(params or {})
        return etree.tostring(operation.output.serialize(**values).content, xml_declaration=True, encoding="utf-8")

    def authenticate(self, envelope) -> str | None:
        """None without a UsernameToken, "ok" for a valid one, else why it is refused."""
        token = envelope.find(f"{{{SOAP_ENV}}}Header/{{{WSSE}}}Security/{{{WSSE}}}UsernameToken")
        if token is None:
            return None
        user = token.findtext(f"{{{WSSE}}}Username")
        password = token.find(f"{{{WSSE}}}Password")
        nonce_text, created = token.findtext(f"{{{WSSE}}}Nonce"), token.findtext(f"{{{WSU}}}Created")
        if password is None or password.get("Type") != PASSWORD_DIGEST or not nonce_text or not created:
            return "not a PasswordDigest token"
        try:
            nonce = base64.b64decode(nonce_text, validate=True)
            when = dt.datetime.fromisoformat(created.strip())
        except ValueError:
            return "bad nonce or created"
        if when.tzinfo is None:
            when = when.replace(tzinfo=dt.timezone.utc)
        digest = base64.b64encode(hashlib.sha1(nonce + created.encode() + self.password.encode()).digest()).decode()
        if user != self.user or password.text != digest:
            return "wrong user or password"
        if abs((when - self.now()).total_seconds()) > self.created_window:
            return "created too far from the device's clock"
        with self.lock:
            if nonce in self.nonces:
                return "replayed nonce"
            self.nonces.add(nonce)
        return "ok"

    # --- device management ------------------------------------------------------------------

    def _xaddr(self, path: str) -> str:
        return f"{self.url}{path}"

    def op_GetSystemDateAndTime(self, params):
        now = self.now()
        return {"SystemDateAndTime": {
            "DateTimeType": "NTP", "DaylightSavings": False, "TimeZone": {"TZ": "UTC0"},
            "UTCDateTime": {"Time": {"Hour": now.hour, "Minute": now.minute, "Second": now.second},
                            "Date": {"Year": now.year, "Month": now.month, "Day": now.day}}}}

    def _services(self):
        for path, (_, _, namespace) in SERVICES.items():
            if not (self.no_ptz and path == "/onvif/ptz_service"):
                yield path, namespace

    def op_GetServices(self, params):
        return {"Service": [{"Namespace": ns, "XAddr": self._xaddr(path), "Version": {"Major": 2, "Minor": 60}}
                            for path, ns in self._services()]}

    def op_GetCapabilities(self, params):
        capabilities = {
            "Device": {"XAddr": self._xaddr("/onvif/device_service")},
            "Media": {"XAddr": self._xaddr("/onvif/media_service"),
                      "StreamingCapabilities": {"RTPMulticast": False, "RTP_TCP": True, "RTP_RTSP_TCP": True}},
        }
        if not self.no_ptz:
            capabilities["PTZ"] = {"XAddr": self._xaddr("/onvif/ptz_service")}
        return {"Capabilities": capabilities}

    # --- media ------------------------------------------------------------------------------

    def op_GetProfiles(self, params):
        profiles = [{"token": "profile_0", "fixed": True, "Name": "metadata only"}]
        if not self.no_ptz:
            profiles.append({"token": "profile_1", "fixed": True, "Name": "main", "PTZConfiguration": self.config()})
        return {"Profiles": profiles}

    # --- PTZ --------------------------------------------------------------------------------

    def config(self) -> dict:
        absolute = not self.continuous_only
        config = {"token": "ptz_config_1", "Name": "PTZ", "UseCount": 1, "NodeToken": "ptz_node_1",
                  "DefaultContinuousPanTiltVelocitySpace": PT_VELOCITY,
                  "DefaultContinuousZoomVelocitySpace": ZOOM_VELOCITY, "DefaultPTZTimeout": "PT10S"}
        if absolute:
            config.update(DefaultAbsolutePantTiltPositionSpace=PT_DEGREES if self.spherical else PT_POSITION,
                          DefaultAbsoluteZoomPositionSpace=None if self.continuous_zoom else ZOOM_POSITION,
                          DefaultRelativePanTiltTranslationSpace=(PT_TRANSLATION_DEGREES if self.spherical
                                                                  else PT_TRANSLATION),
                          DefaultRelativeZoomTranslationSpace=None if self.continuous_zoom else ZOOM_TRANSLATION,
                          DefaultPTZSpeed={"PanTilt": {"x": 1.0, "y": 1.0, "space": PT_SPEED},
                                           "Zoom": {"x": 1.0, "space": ZOOM_SPEED}})
        if self.pan_tilt_limits is not None:
            (x0, x1), (y0, y1) = self.pan_tilt_limits
            config["PanTiltLimits"] = {"Range": {"URI": PT_POSITION, "XRange": {"Min": x0, "Max": x1},
                                                 "YRange": {"Min": y0, "Max": y1}}}
        return config

    def op_GetConfigurations(self, params):
        return {"PTZConfiguration": [self.config()]}

    def op_GetNodes(self, params):
        def space2(uri, lo=-1.0, hi=1.0, ylo=-1.0, yhi=1.0):
            return {"URI": uri, "XRange": {"Min": lo, "Max": hi}, "YRange": {"Min": ylo, "Max": yhi}}

        def space1(uri, lo, hi):
            return {"URI": uri, "XRange": {"Min": lo, "Max": hi}}

        spaces = {"ContinuousPanTiltVelocitySpace": [space2(PT_VELOCITY)],
                  "ContinuousZoomVelocitySpace": [space1(ZOOM_VELOCITY, -1.0, 1.0)]}
        if not self.continuous_only:
            spaces.update(
                AbsolutePanTiltPositionSpace=[space2(PT_POSITION)] + (
                    [space2(PT_DEGREES, -180.0, 180.0, -90.0, 90.0)] if self.spherical else []),
                RelativePanTiltTranslationSpace=[space2(PT_TRANSLATION)] + (
                    [space2(PT_TRANSLATION_DEGREES, -360.0, 360.0, -180.0, 180.0)] if self.spherical else []),
                PanTiltSpeedSpace=[space1(PT_SPEED, 0.0, 1.0)])
        if not self.continuous_zoom:
            spaces.update(AbsoluteZoomPositionSpace=[space1(ZOOM_POSITION, 0.0, 1.0)],
                          RelativeZoomTranslationSpace=[space1(ZOOM_TRANSLATION, -1.0, 1.0)],
                          ZoomSpeedSpace=[space1(ZOOM_SPEED, 0.0, 1.0)])
        return {"PTZNode": [{"token": "ptz_node_1", "FixedHomePosition": False, "Name": "head",
                             "SupportedPTZSpaces": spaces, "MaximumNumberOfPresets": 64, "HomeSupported": False}]}

    def _profile(self, params) -> None:
        if params.get("ProfileToken") != "profile_1":
            raise Fault("Sender", ["ter:InvalidArgVal", "ter:NoProfile"], f"no profile {params.get('ProfileToken')!r}")

    def _position(self, xyz: list[float]) -> dict:
        if self.spherical:
            pan_tilt = {"x": xyz[0] * 180.0, "y": xyz[1] * 90.0, "space": PT_DEGREES}
        else:
            pan_tilt = {"x": xyz[0], "y": xyz[1], "space": PT_POSITION}
        return {"PanTilt": pan_tilt, "Zoom": {"x": xyz[2], "space": ZOOM_POSITION}}

    def op_GetStatus(self, params):
        self._profile(params)
        moving = [False, False, False] if self.frozen_move_status else self.head.moving()
        return {"PTZStatus": {
            "Position": self._position(self.head.position()),
            "MoveStatus": {"PanTilt": "MOVING" if moving[0] or moving[1] else "IDLE",
                           "Zoom": "MOVING" if moving[2] else "IDLE"},
            "UtcTime": self.now().replace(tzinfo=None)}}

    def _refuse_without_spaces(self, name: str) -> None:
        if self.continuous_only:
            raise Fault("Receiver", ["ter:ActionNotSupported", "ter:PTZNotSupported"],
                        f"{name} is not supported by this PTZ node")

    def _refuse_continuous_zoom(self, name: str) -> None:
        if self.continuous_zoom:
            raise Fault("Sender", ["ter:InvalidArgVal", "ter:SpaceNotSupported"],
                        f"{name}: this PTZ node has no zoom position space")

    def _speeds(self, speed) -> list[float]:
        pan_tilt = (speed or {}).get("PanTilt") or {}
        zoom = (speed or {}).get("Zoom") or {}
        return [pan_tilt.get("x", 1.0), pan_tilt.get("y", 1.0), zoom.get("x", 1.0)]

    def _from_space(self, vector: dict, degrees_space: str, index: int) -> float:
        value = vector["x" if index == 0 else "y"]
        if vector.get("space") == degrees_space:
            return value / (180.0 if index == 0 else 90.0)
        return value

    def op_AbsoluteMove(self, params):
        self._profile(params)
        self._refuse_without_spaces("AbsoluteMove")
        position = params.get("Position") or {}
        goals: list[float | None] = [None, None, None]
        if position.get("PanTilt"):
            goals[0] = self._from_space(position["PanTilt"], PT_DEGREES, 0)
            goals[1] = self._from_space(position["PanTilt"], PT_DEGREES, 1)
        if position.get("Zoom"):
            self._refuse_continuous_zoom("AbsoluteMove")
            goals[2] = position["Zoom"]["x"]
        self._within_limits(goals)
        self.head.move(goals, self._speeds(params.get("Speed")))
        return {}

    def _within_limits(self, goals) -> None:
        for axis, goal in enumerate(goals):
            if goal is not None and not Head.LOW[axis] - 1e-9 <= goal <= Head.HIGH[axis] + 1e-9:
                raise Fault("Sender", ["ter:InvalidArgVal", "ter:InvalidPosition"], f"position {goal} out of range")

    def op_RelativeMove(self, params):
        self._profile(params)
        self._refuse_without_spaces("RelativeMove")
        translation = params.get("Translation") or {}
        at = self.head.position()
        goals: list[float | None] = [None, None, None]
        if translation.get("PanTilt"):
            goals[0] = at[0] + self._from_space(translation["PanTilt"], PT_TRANSLATION_DEGREES, 0)
            goals[1] = at[1] + self._from_space(translation["PanTilt"], PT_TRANSLATION_DEGREES, 1)
        if translation.get("Zoom"):
            self._refuse_continuous_zoom("RelativeMove")
            goals[2] = at[2] + translation["Zoom"]["x"]
        self.head.move(goals, self._speeds(params.get("Speed")))  # clamped at the limits, as cameras do
        return {}

    def op_ContinuousMove(self, params):
        self._profile(params)
        velocity = params.get("Velocity") or {}
        values: list[float | None] = [None, None, None]
        if velocity.get("PanTilt"):
            values[0], values[1] = velocity["PanTilt"]["x"], velocity["PanTilt"]["y"]
        if velocity.get("Zoom"):
            values[2] = velocity["Zoom"]["x"]
        if any(v is not None and abs(v) > 1.0 for v in values):
            raise Fault("Sender", ["ter:InvalidArgVal", "ter:InvalidVelocity"], f"velocity {values} out of range")
        self.head.velocity(values)
        return {}

    def op_Stop(self, params):
        self._profile(params)
        pan_tilt = params.get("PanTilt") is not False
        zoom = params.get("Zoom") is not False
        self.head.stop(([0, 1] if pan_tilt else []) + ([2] if zoom else []))
        return {}

    def op_GetPresets(self, params):
        self._profile(params)
        return {"Preset": [{"token": token, "Name": name,
                            "PTZPosition": self._position(xyz) if self.preset_positions else None}
                           for token, (name, xyz) in self.presets.items()]}

    def op_SetPreset(self, params):
        self._profile(params)
        if any(self.head.moving()):
            raise Fault("Receiver", ["ter:Action", "ter:MovingPTZ"], "the head is moving")
        token = params.get("PresetToken")
        if token is not None and token not in self.presets:
            raise Fault("Sender", ["ter:InvalidArgVal", "ter:NoToken"], f"no preset {token!r}")
        token = token or str(1 + max((int(t) for t in self.presets if t.isdigit()), default=0))
        self.presets[token] = (params.get("PresetName") or f"preset {token}", self.head.position())
        return {"PresetToken": token}

    def op_GotoPreset(self, params):
        self._profile(params)
        token = params.get("PresetToken")
        if token not in self.presets:
            raise Fault("Sender", ["ter:InvalidArgVal", "ter:NoToken"], f"no preset {token!r}")
        self.head.move(list(self.presets[token][1]), self._speeds(params.get("Speed")))
        return {}


def main() -> None:
    parser = argparse.ArgumentParser(description="A fake ONVIF PTZ camera (SOAP from onvif-zeep-async's WSDLs) "
                                                 "on 127.0.0.1.")
    parser.add_argument("--port", type=int, default=8000)
    parser.add_argument("--user", default="admin")
    parser.add_argument("--password-file", required=True)
    parser.add_argument("--continuous-only", action="store_true", help="the PTZ node lists only velocity spaces")
    parser.add_argument("--frozen-move-status", action="store_true", help="MoveStatus says IDLE even while moving")
    parser.add_argument("--spherical", action="store_true", help="also list the spherical spaces in degrees")
    parser.add_argument("--no-ptz", action="store_true", help="offer no PTZ service")
    args = parser.parse_args()
    with open(args.password_file, encoding="utf-8") as f:
        password = f.readline().rstrip("\r\n")
    camera = FakeOnvifCamera(args.user, password, port=args.port, continuous_only=args.continuous_only,
                             frozen_move_status=args.frozen_move_status, spherical=args.spherical,
                             no_ptz=args.no_ptz).start()
    print(f"fake ONVIF camera at {camera.url} (user {args.user!r})", flush=True)
    try:
        camera.thread.join()
    except KeyboardInterrupt:
        camera.stop()


if __name__ == "__main__":
    main()
