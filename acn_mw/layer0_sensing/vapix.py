"""HTTP side of the Axis VAPIX PTZ API — ``/axis-cgi/com/ptz.cgi`` — and its JPEG snapshots, with Digest authentication.

What Axis documents (VAPIX "Pan/tilt/zoom API", developer.axis.com/vapix/network-video/
pantiltzoom-api) and what :class:`VapixClient` does with it:

- a command (``pan=``, ``tilt=``, ``zoom=``, ``rpan=``, ``continuouspantiltmove=``,
  ``move=stop`` …) succeeds with **204 No Content**;
- a query (``query=position``, ``query=limits``) answers **200** with ``key=value`` lines;
- an error answers **200** too, with a body beginning ``Error:`` — so a body beginning
  ``Error:`` is an error whatever the status;
- a snapshot (VAPIX Video streaming API, ``/axis-cgi/jpg/image.cgi[?resolution=WxH]``, access
  control "viewer") answers **200 image/jpeg** with the image, or an error;
- access needs a viewer account with PTZ control; the camera challenges with **401** and
  ``WWW-Authenticate: Digest …`` (RFC 7616; MD5 on older firmware, SHA-256 offered by newer).

The HTTP stack is aiohttp, the one the ONVIF driver's client (onvif-zeep-async) runs on, so
both camera drivers share one client library. Digest (RFC 7616, qop ``auth``; MD5, SHA-256
and their ``-sess`` forms) is aiohttp's ``DigestAuthMiddleware``: it answers the first Digest
challenge the camera lists (RFC 7616 §3.7: a server lists its challenges most preferred
first), keeps the nonce and counts ``nc`` so later requests authenticate at once, and takes
the new nonce when the camera answers 401 ``stale=true``. HTTP Basic is used only over HTTPS:
a camera that offers only Basic over plain HTTP is refused before the password leaves; over
HTTPS a certificate that does not verify is an ``auth`` error at once (not retried).
Timeouts and connection failures are retried ``retries`` times with exponential backoff — but
a relative move that may have reached the camera is not repeated. Failures are
:class:`VapixError` (a DriveError) with the protocol's codes ``auth``, ``device``,
``timeout``, ``unreachable``.
"""

from __future__ import annotations

import asyncio
import base64
import logging
import ssl
import urllib.parse

import aiohttp

from acn_mw.layer0_sensing.drive import DriveError, split_camera_url

log = logging.getLogger(__name__)

PTZ_CGI = "/axis-cgi/com/ptz.cgi"
IMAGE_CGI = "/axis-cgi/jpg/image.cgi"


class VapixError(DriveError):
    """A failed VAPIX request: ``code`` is auth, device, timeout or unreachable."""


def parse_kv(text: str) -> dict[str, str]:
    """``key=value`` lines (the body of ``query=position`` / ``query=limits``)."""
    out = {}
    for line in text.splitlines():
        key, sep, value = line.partition("=")
        if sep and key.strip():
            out[key.strip()] = value.strip()
    return out


def challenge_schemes(values: list[str]) -> set[str]:
    """The authentication schemes of WWW-Authenticate header values (one challenge each)."""
    return {value.split(None, 1)[0].lower() for value in values if value.strip()}


class VapixClient:
    """asyncio client of one camera's ``ptz.cgi`` and ``image.cgi``; use it from one event loop.

    ``url`` is ``http://HOST[:PORT]`` or ``https://…`` (a path prefix is kept); the password
    comes from the caller (read from a file by ``acn actuator``), never from the URL.
    ``requests_sent`` counts the attempts made (a Digest handshake inside one attempt is
    aiohttp's).
    """

    def __init__(self, url: str, user: str, password: str, *, timeout: float = 3.0, retries: int = 2,
                 backoff: float = 0.2, max_backoff: float = 2.0, camera: int | None = None,
                 ssl_context: ssl.SSLContext | None = None):
        parts = split_camera_url(url)
        if ":" in user:
            raise ValueError(f"--user {user!r}: a user name cannot contain ':' (RFC 7617)")
        if timeout <= 0 or retries < 0 or backoff < 0:
            raise ValueError("timeout must be > 0, retries and backoff ≥ 0")
        self.url = url.rstrip("/")
        self.https = parts.scheme == "https"
        self.user, self._password = user, password
        self.timeout, self.retries, self.backoff, self.max_backoff = timeout, retries, backoff, max_backoff
        self.camera = camera
        self.ssl_context = ssl_context
        self.requests_sent = 0
        self._digest = aiohttp.DigestAuthMiddleware(user, password)
        self._basic: dict[str, str] | None = None  # the Authorization header, once Basic is taken up
        self._session: aiohttp.ClientSession | None = None

    def _client(self) -> aiohttp.ClientSession:
        if self._session is None:
            self._session = aiohttp.ClientSession(
                connector=aiohttp.TCPConnector(ssl=self.ssl_context if self.ssl_context is not None else True),
                middlewares=(self._digest,),
                timeout=aiohttp.ClientTimeout(total=None, sock_connect=self.timeout, sock_read=self.timeout),
                headers={"User-Agent": "acn_mw"},
            )
        return self._session

    async def close(self) -> None:
        if self._session is not None:
            await self._session.close()
            self._session = None

    def _refused(self) -> VapixError:
        return VapixError("auth", f"camera at {self.url} refused user {self.user!r} (HTTP 401): "
                                  "wrong user name or password, or the user may not control PTZ")

    def _on_401(self, challenges: list[str]) -> None:
        """A 401 the Digest middleware did not answer: take up Basic over HTTPS, or refuse."""
        schemes = challenge_schemes(challenges)
        if self._basic is not None or "digest" in schemes:
            raise self._refused()
        if "basic" in schemes:
            if not self.https:
                raise VapixError("auth", f"camera at {self.url} offers only HTTP Basic authentication over "
                                         "plain HTTP; refusing to send the password unencrypted "
                                         "(use an https:// URL, or enable Digest on the camera)")
            token = base64.b64encode(f"{self.user}:{self._password}".encode()).decode()
            self._basic = {"Authorization": f"Basic {token}"}
            return
        raise VapixError("auth", f"camera at {self.url} asks for authentication this client cannot give "
                                 f"(schemes: {', '.join(sorted(schemes)) or 'none'})")

    async def request(self, params: dict[str, object], *, idempotent: bool = True) -> str:
        """One ptz.cgi request; returns the body ("" for 204). Raises VapixError."""
        status, _, body, _ = await self._get(PTZ_CGI, params, idempotent=idempotent)
        return "" if status == 204 else body.decode("utf-8", "replace")

    async def snapshot(self, resolution: str | None = None) -> bytes:
        """One JPEG from ``/axis-cgi/jpg/image.cgi`` (VAPIX Video streaming API: "returns the
        specified JPEG image, or an error"); ``resolution`` is ``WxH`` or None for the camera's
        default. Raises VapixError: ``device`` for an answer that is not a JPEG."""
        params: dict[str, object] = {} if resolution is None else {"resolution": resolution}
        status, content_type, body, query = await self._get(IMAGE_CGI, params, idempotent=True, accept="image/jpeg")
        if status != 200 or not content_type.startswith("image/jpeg") or body[:2] != b"\xff\xd8":
            text = body[:200].decode("utf-8", "replace").strip()
            raise VapixError("device", f"camera at {self.url} answered image.cgi{'?' + query if query else ''} "
                                       f"with {content_type or 'no content type'}, not a JPEG"
                                       + (f": {text.splitlines()[0]}" if text else ""))
        return body

    async def _get(self, path: str, params: dict[str, object], *, idempotent: bool,
                   accept: str = "text/plain") -> tuple[int, str, bytes, str]:
        """GET ``path?params`` with the retries and errors of the class docstring:
        (status 200 or 204, content type, body, query)."""
        if self.camera is not None:
            params = {"camera": self.camera, **params}
        query = urllib.parse.urlencode(params, safe=",")
        url = f"{self.url}{path}" + (f"?{query}" if query else "")
        what = f"{path.rsplit('/', 1)[-1]}?{query}" if path != PTZ_CGI else query
        attempt, delay = 0, self.backoff
        while True:
            retriable = idempotent
            self.requests_sent += 1
            try:
                headers = {**(self._basic or {}), "Accept": accept}
                async with self._client().get(url, headers=headers, allow_redirects=False) as response:
                    status, reason = response.status, response.reason or ""
                    challenges = response.headers.getall("WWW-Authenticate", [])
                    content_type = response.headers.get("Content-Type", "")
                    body = await response.read()
            except aiohttp.ClientConnectorCertificateError as exc:  # retrying cannot help; the operator can
                cause = exc.certificate_error
                raise VapixError("auth", f"camera at {self.url}: its TLS certificate was not accepted "
                                         f"({getattr(cause, 'verify_message', None) or cause}); give the CA that "
                                         "signed it with --ca-file, or --insecure for a self-signed one") from None
            except aiohttp.ConnectionTimeoutError:
                retriable = True  # no connection, so nothing reached the camera
                error = VapixError("timeout", f"camera at {self.url} did not accept a connection within "
                                              f"{self.timeout:g} s")
            except TimeoutError:
                error = VapixError("timeout", f"camera at {self.url} did not answer {what} within "
                                              f"{self.timeout:g} s")
            except aiohttp.ClientConnectorError as exc:
                retriable = True  # nothing reached the camera
                error = VapixError("unreachable", f"cannot reach camera at {self.url}: "
                                                  f"{exc.os_error.strerror or exc.os_error}")
            except aiohttp.ClientError as exc:
                if type(exc) is aiohttp.ClientError:  # what the Digest middleware raises for a challenge it cannot answer
                    raise VapixError("auth", f"camera at {self.url}: {exc}") from None
                error = VapixError("unreachable", f"cannot reach camera at {self.url}: {exc}")
            else:
                if status == 401:
                    self._on_401(challenges)
                    continue
                text = body[:4096].decode("utf-8", "replace") if not content_type.startswith("image/") else ""
                if text.lstrip().startswith("Error:"):
                    raise VapixError("device", f"camera at {self.url} refused {what}: {text.strip()}")
                if status in (200, 204):
                    return status, content_type, body, query
                first_line = text.strip().splitlines()[0][:200] if text.strip() else ""
                error = VapixError("auth" if status == 403 else "device",
                                   f"camera at {self.url} answered {what} with HTTP {status} {reason}"
                                   + (f": {first_line}" if first_line else ""))
                if status < 500:
                    raise error
            if not retriable or attempt >= self.retries:
                raise error
            attempt += 1
            log.info("%s; retry %d of %d in %.2f s", error.message, attempt, self.retries, delay)
            await asyncio.sleep(delay)
            delay = min(delay * 2, self.max_backoff)
