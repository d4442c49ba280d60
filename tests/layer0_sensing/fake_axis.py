"""An HTTP server that behaves as Axis documents its PTZ camera (VAPIX Pan/tilt/zoom API).

It stands in for the one thing that cannot exist here — a camera — and follows the vendor's
documentation (developer.axis.com/vapix/network-video/pantiltzoom-api):

- ``GET /axis-cgi/com/ptz.cgi?…``; commands answer **204 No Content**; ``query=position`` and
  ``query=limits`` answer **200 text/plain** ``key=value`` lines; errors answer **200** with a
  body ``Error:[message]`` (``Error:query: unknown value: …`` for a bad query value);
- an absolute pan/tilt/zoom beyond the limits is clamped to them ("if an absolute pan to
  position 150 is requested, but the upper limit is set to 140, the new pan position will be
  140");
- the head moves toward its goal at ``speed`` °/s (zoom at ``zoom_speed`` steps/s), or
  continuously at percent of that after ``continuouspantiltmove`` until ``move=stop``;
- ``GET /axis-cgi/jpg/image.cgi[?resolution=WxH]`` (VAPIX Video streaming API, "JPEG image
  (snapshot) CGI") answers **200 image/jpeg** with the current image — ``snapshot()``, a BGR
  frame (a vtest.avi frame, a rendered scene …), JPEG-encoded — resized to ``resolution`` if
  given; a resolution it does not offer answers **200 text/plain** ``Error: …``; with
  ``snapshot_fail`` set, it answers that HTTP status instead (a camera whose snapshots fail);
- requests without valid credentials get **401** with ``WWW-Authenticate: Digest`` (RFC 7616,
  qop=auth; MD5 and/or SHA-256, one challenge per algorithm in the order given, most preferred
  first as RFC 7616 §3.7 asks), or ``Basic`` when configured so; a nonce used more than
  ``nonce_uses`` times is answered 401 with ``stale=true``.

The Digest check here is written independently of the client (aiohttp's DigestAuthMiddleware):
hashlib, per the RFC, checked against the RFCs' golden vectors and urllib's
HTTPDigestAuthHandler in the tests.

Run it by hand to try ``acn actuator --driver axis``::

    python tests/layer0_sensing/fake_axis.py --port 8080 --user root --password-file pw.txt
"""

from __future__ import annotations

import argparse
import base64
import hashlib
import http.server
import re
import secrets
import ssl
import threading
import time
import urllib.parse

import cv2
import numpy as np

LIMITS = {"MinPan": -170.0, "MaxPan": 170.0, "MinTilt": -20.0, "MaxTilt": 90.0, "MinZoom": 1, "MaxZoom": 9999}


class Head:
    """Pan, tilt and zoom moving at bounded speeds toward goals, or continuously."""

    def __init__(self, speed: float, zoom_speed: float, limits: dict):
        self.speed, self.zoom_speed, self.limits = speed, zoom_speed, limits
        self.t0 = time.monotonic()
        self.start = [0.0, 0.0, 1.0]
        self.goal = [0.0, 0.0, 1.0]
        self.rate = [0.0, 0.0, 0.0]  # continuous, per axis (None goal while continuous)
        self.lock = threading.Lock()

    def _bounds(self, axis):
        name = ("Pan", "Tilt", "Zoom")[axis]
        return self.limits[f"Min{name}"], self.limits[f"Max{name}"]

    def _at(self, axis: int, t: float) -> float:
        lo, hi = self._bounds(axis)
        dt = t - self.t0
        if self.rate[axis]:
            return min(max(self.start[axis] + self.rate[axis] * dt, lo), hi)
        step = (self.zoom_speed if axis == 2 else self.speed) * dt
        delta = self.goal[axis] - self.start[axis]
        return self.goal[axis] if abs(delta) <= step else self.start[axis] + step * (1 if delta > 0 else -1)

    def position(self) -> list[float]:
        with self.lock:
            t = time.monotonic()
            return [self._at(i, t) for i in range(3)]

    def command(self, goals=(None, None, None), rates=None) -> None:
        with self.lock:
            t = time.monotonic()
            now = [self._at(i, t) for i in range(3)]
            self.start, self.t0 = now, t
            if rates is not None:
                self.rate = [r for r in rates]
                self.goal = list(now)
                return
            for axis, goal in enumerate(goals):
                if goal is not None:
                    lo, hi = self._bounds(axis)
                    self.goal[axis] = min(max(goal, lo), hi)
                    self.rate[axis] = 0.0
                elif self.rate[axis]:
                    self.rate[axis] = 0.0
                    self.goal[axis] = now[axis]


def digest_response(*, algorithm: str, username: str, realm: str, password: str, method: str, uri: str,
                    nonce: str, nc: str | None = None, cnonce: str | None = None, qop: str | None = None) -> str:
    """The ``response`` of RFC 7616 §3.4.1 for qop ``auth`` (or none, RFC 2069): what the camera expects."""
    h = {"MD5": hashlib.md5, "SHA-256": hashlib.sha256}[algorithm.upper().removesuffix("-SESS")]

    def hexh(text: str) -> str:
        return h(text.encode("utf-8")).hexdigest()

    ha1 = hexh(f"{username}:{realm}:{password}")
    if algorithm.upper().endswith("-SESS"):
        ha1 = hexh(f"{ha1}:{nonce}:{cnonce}")
    ha2 = hexh(f"{method}:{uri}")
    if qop:
        return hexh(f"{ha1}:{nonce}:{nc}:{cnonce}:{qop}:{ha2}")
    return hexh(f"{ha1}:{nonce}:{ha2}")


def _parse_auth_params(text: str) -> dict[str, str]:
    return {k.lower(): v[1:-1] if v.startswith('"') else v
            for k, v in re.findall(r'(\w+)=("(?:[^"\\]|\\.)*"|[^,\s]+)', text)}


class FakeAxisCamera:
    """A running fake camera on 127.0.0.1; ``url`` to reach it, ``requests`` to inspect."""

    def __init__(self, user: str = "root", password: str = "pass", *, realm: str = "AXIS_ACCC8E0A1B2C",
                 algorithms: tuple[str, ...] = ("MD5",), basic_only: bool = False, nonce_uses: int = 10_000,
                 speed: float = 200.0, zoom_speed: float = 20_000.0, limits: dict | None = None,
                 delay: float = 0.0, fail_first: list[int] | None = None, port: int = 0,
                 tls: tuple[str, str] | None = None, snapshot=None, snapshot_fail: int | None = None,
                 resolutions: tuple[str, ...] = ("1280x720", "768x576", "704x576", "640x480", "352x288")):
        self.user, self.password, self.realm = user, password, realm
        self.algorithms, self.basic_only, self.nonce_uses = algorithms, basic_only, nonce_uses
        self.limits = dict(LIMITS if limits is None else limits)
        self.head = Head(speed, zoom_speed, self.limits)
        self.delay = delay
        self.fail_first = list(fail_first or [])
        self.snapshot = snapshot or (lambda: np.full((576, 768, 3), 128, np.uint8))
        self.snapshot_fail = snapshot_fail
        self.resolutions = resolutions
        self.requests: list[dict] = []
        self.nonces: dict[str, int] = {}
        camera = self

        class Handler(http.server.BaseHTTPRequestHandler):
            protocol_version = "HTTP/1.1"

            def log_message(self, *args):
                pass

            def do_GET(self):
                camera.handle(self)

        self.server = http.server.ThreadingHTTPServer(("127.0.0.1", port), Handler)
        self.scheme = "http"
        if tls is not None:  # (certificate file, key file): serve HTTPS, as Axis cameras can
            context = ssl.SSLContext(ssl.PROTOCOL_TLS_SERVER)
            context.load_cert_chain(*tls)
            self.server.socket = context.wrap_socket(self.server.socket, server_side=True)
            self.scheme = "https"
        self.server.daemon_threads = True
        self.thread = threading.Thread(target=self.server.serve_forever, daemon=True)

    @property
    def url(self) -> str:
        return f"{self.scheme}://127.0.0.1:{self.server.server_address[1]}"

    def start(self) -> FakeAxisCamera:
        self.thread.start()
        return self

    def stop(self) -> None:
        self.server.shutdown()
        self.server.server_close()

    # --- authentication ---------------------------------------------------------------------

    def _challenge(self, handler, stale=False) -> None:
        headers = []
        if self.basic_only:
            headers.append(f'Basic realm="{self.realm}"')
        else:
            for algorithm in self.algorithms:
                nonce = secrets.token_hex(16)
                self.nonces[nonce] = 0
                headers.append(f'Digest realm="{self.realm}", nonce="{nonce}", algorithm={algorithm}, qop="auth"'
                               + (", stale=true" if stale else ""))
        body = b"<HTML><HEAD><TITLE>401 Unauthorized</TITLE></HEAD><BODY>401 Unauthorized</BODY></HTML>\n"
        handler.send_response(401, "Unauthorized")
        for value in headers:
            handler.send_header("WWW-Authenticate", value)
        handler.send_header("Content-Type", "text/html")
        handler.send_header("Content-Length", str(len(body)))
        handler.end_headers()
        handler.wfile.write(body)

    def _authorized(self, handler) -> tuple[bool, bool, str | None, str | None]:
        """(ok, stale, scheme, Digest algorithm) for the request's Authorization header."""
        value = handler.headers.get("Authorization")
        if not value:
            return False, False, None, None
        scheme, _, rest = value.partition(" ")
        if scheme.lower() == "basic":
            try:
                user, _, password = base64.b64decode(rest).decode().partition(":")
            except ValueError:
                return False, False, "basic", None
            return self.basic_only and user == self.user and password == self.password, False, "basic", None
        if scheme.lower() != "digest" or self.basic_only:
            return False, False, scheme.lower(), None
        p = _parse_auth_params(rest)
        algorithm = p.get("algorithm", "MD5").upper()
        if algorithm not in self.algorithms or p.get("nonce") not in self.nonces:
            return False, False, "digest", algorithm
        if p.get("username") != self.user or p.get("realm") != self.realm or p.get("uri") != handler.path:
            return False, False, "digest", algorithm
        expected = digest_response(algorithm=algorithm, username=self.user, realm=self.realm, password=self.password,
                                   method="GET", uri=p["uri"], nonce=p["nonce"], nc=p.get("nc"),
                                   cnonce=p.get("cnonce"), qop=p.get("qop"))
        if p.get("response") != expected:
            return False, False, "digest", algorithm
        self.nonces[p["nonce"]] += 1
        if self.nonces[p["nonce"]] > self.nonce_uses:
            return False, True, "digest", algorithm
        return True, False, "digest", algorithm

    # --- PTZ --------------------------------------------------------------------------------

    def handle(self, handler) -> None:
        url = urllib.parse.urlsplit(handler.path)
        params = dict(urllib.parse.parse_qsl(url.query, keep_blank_values=True))
        ok, stale, scheme, algorithm = self._authorized(handler)
        entry = {"path": url.path, "params": params, "auth": scheme, "ok": ok, "algorithm": algorithm}
        self.requests.append(entry)
        if self.delay:
            time.sleep(self.delay)
        if self.fail_first:
            status = self.fail_first.pop(0)
            entry["status"] = status
            return self._send(handler, status, b"Service Unavailable\n", reason="Service Unavailable")
        if not ok:
            entry["status"] = 401
            return self._challenge(handler, stale)
        if url.path == "/axis-cgi/jpg/image.cgi":
            status, body, kind = self.image(params)
            entry["status"] = status
            return self._send(handler, status, body, content_type=kind)
        if url.path != "/axis-cgi/com/ptz.cgi":
            entry["status"] = 404
            return self._send(handler, 404, b"Not Found\n")
        status, body = self.ptz(params)
        entry["status"] = status
        self._send(handler, status, body.encode())

    def _send(self, handler, status: int, body: bytes, reason: str | None = None,
              content_type: str = "text/plain") -> None:
        handler.send_response(status, reason)
        if status != 204:
            handler.send_header("Content-Type", content_type)
            handler.send_header("Content-Length", str(len(body)))
        handler.end_headers()
        if status != 204:
            handler.wfile.write(body)

    def image(self, params: dict[str, str]) -> tuple[int, bytes, str]:
        """image.cgi: (status, body, content type)."""
        if self.snapshot_fail is not None:
            return self.snapshot_fail, b"Service Unavailable\n", "text/plain"
        params.pop("camera", None)
        frame = self.snapshot()
        resolution = params.pop("resolution", None)
        if resolution is not None:
            if resolution not in self.resolutions:
                return 200, f"Error: resolution {resolution} is not supported\n".encode(), "text/plain"
            w, h = (int(v) for v in resolution.split("x"))
            frame = cv2.resize(frame, (w, h), interpolation=cv2.INTER_AREA)
        ok, jpeg = cv2.imencode(".jpg", frame, [cv2.IMWRITE_JPEG_QUALITY, 85])
        return 200, jpeg.tobytes(), "image/jpeg"

    def ptz(self, params: dict[str, str]) -> tuple[int, str]:
        params.pop("camera", None)
        if "query" in params:
            what = params["query"]
            if what == "position":
                pan, tilt, zoom = self.head.position()
                return 200, (f"pan={pan:.4f}\ntilt={tilt:.4f}\nzoom={round(zoom)}\niris=6427\nfocus=8265\n"
                             "brightness=4999\nautofocus=on\nautoiris=on\n")
            if what == "limits":
                lim = self.limits
                return 200, "".join(f"{k}={v:g}\n" for k, v in lim.items()) + "MinIris=1\nMaxIris=9999\n"
            return 200, f"Error:query: unknown value: {what}\n"
        try:
            goals = [None, None, None]
            rates = None
            for key, value in params.items():
                if key in ("pan", "tilt", "zoom"):
                    goals[("pan", "tilt", "zoom").index(key)] = float(value)
                elif key in ("rpan", "rtilt", "rzoom"):
                    axis = ("rpan", "rtilt", "rzoom").index(key)
                    goals[axis] = self.head.position()[axis] + float(value)
                elif key == "continuouspantiltmove":
                    x, y = (float(v) for v in value.split(","))
                    rates = [x / 100 * self.head.speed, y / 100 * self.head.speed, (rates or [0, 0, 0])[2]]
                elif key == "continuouszoommove":
                    rates = (rates or [0.0, 0.0, 0.0])[:2] + [float(value) / 100 * self.head.zoom_speed]
                elif key == "move" and value in ("stop", "home"):
                    rates = [0.0, 0.0, 0.0] if value == "stop" else None
                    if value == "home":
                        goals = [0.0, 0.0, 1.0]
                else:
                    return 200, f"Error:{key}: unknown argument\n"
        except ValueError:
            return 200, f"Error:invalid value in {params}\n"
        if rates is not None:
            self.head.command(rates=rates)
        else:
            self.head.command(goals=goals)
        return 204, ""


def main() -> None:
    parser = argparse.ArgumentParser(description="A fake Axis PTZ camera (VAPIX ptz.cgi) on 127.0.0.1.")
    parser.add_argument("--port", type=int, default=8080)
    parser.add_argument("--user", default="root")
    parser.add_argument("--password-file", required=True)
    parser.add_argument("--sha256", action="store_true", help="offer Digest SHA-256 (first) besides MD5")
    parser.add_argument("--basic", action="store_true", help="offer only HTTP Basic")
    parser.add_argument("--tls", nargs=2, metavar=("CERT", "KEY"), help="serve HTTPS with this certificate")
    args = parser.parse_args()
    password = open(args.password_file, encoding="utf-8").read().strip()
    camera = FakeAxisCamera(args.user, password, port=args.port, basic_only=args.basic,
                            algorithms=("SHA-256", "MD5") if args.sha256 else ("MD5",),
                            tls=tuple(args.tls) if args.tls else None).start()
    print(f"fake Axis camera at {camera.url} (user {args.user!r})", flush=True)
    try:
        camera.thread.join()
    except KeyboardInterrupt:
        camera.stop()


if __name__ == "__main__":
    main()
