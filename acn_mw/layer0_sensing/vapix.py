"""HTTP side of the Axis VAPIX PTZ API: ``/axis-cgi/com/ptz.cgi`` with Digest authentication.

What Axis documents (VAPIX "Pan/tilt/zoom API", developer.axis.com/vapix/network-video/
pantiltzoom-api) and what :class:`VapixClient` does with it:

- a command (``pan=``, ``tilt=``, ``zoom=``, ``rpan=``, ``continuouspantiltmove=``,
  ``move=stop`` …) succeeds with **204 No Content**;
- a query (``query=position``, ``query=limits``) answers **200** with ``key=value`` lines;
- an error answers **200** too, with a body beginning ``Error:`` — so a body beginning
  ``Error:`` is an error whatever the status;
- access needs a viewer account with PTZ control; the camera challenges with **401** and
  ``WWW-Authenticate: Digest …`` (RFC 7616; MD5 on older firmware, SHA-256 offered by newer).

The client answers the challenge (Digest, preferring SHA-256 over MD5; qop ``auth``), keeps
the nonce and counts ``nc`` so later requests authenticate at once, and renews the nonce
when the camera says ``stale=true``. HTTP Basic is used only over HTTPS: a camera that offers
only Basic over plain HTTP is refused before the password leaves; over HTTPS a certificate
that does not verify is an ``auth`` error at once (not retried). Timeouts and connection
failures are retried ``retries`` times with exponential backoff — but a relative move that
may have reached the camera is not repeated. Failures are :class:`VapixError` (a
DriveError) with the protocol's codes ``auth``, ``device``, ``timeout``, ``unreachable``.
"""

from __future__ import annotations

import base64
import hashlib
import http.client
import logging
import re
import secrets
import ssl
import threading
import time
import urllib.parse
from dataclasses import dataclass, field

from acn_mw.layer0_sensing.drive import DriveError

log = logging.getLogger(__name__)

PTZ_CGI = "/axis-cgi/com/ptz.cgi"

_HASHES = {"MD5": hashlib.md5, "SHA-256": hashlib.sha256}
_PREFERENCE = ("SHA-256", "SHA-256-SESS", "MD5", "MD5-SESS")


class VapixError(DriveError):
    """A failed VAPIX request: ``code`` is auth, device, timeout or unreachable."""


# --- WWW-Authenticate and Digest (RFC 7616) ------------------------------------------------

_AUTH_TOKEN = re.compile(r'\s*,?\s*([A-Za-z0-9!#$%&\'*+.^_`|~-]+)(?:\s*=\s*("(?:[^"\\]|\\.)*"|[^,\s]*))?')


@dataclass
class Challenge:
    """One challenge of a WWW-Authenticate header: its scheme and parameters (lower-case keys)."""

    scheme: str
    params: dict[str, str] = field(default_factory=dict)


def parse_www_authenticate(values: list[str]) -> list[Challenge]:
    """Every challenge in the WWW-Authenticate header values (several may share one header)."""
    out: list[Challenge] = []
    for value in values:
        pos = 0
        while pos < len(value):
            match = _AUTH_TOKEN.match(value, pos)
            if not match or match.end() == pos:
                break
            pos = match.end()
            name, raw = match.group(1), match.group(2)
            if raw is None:
                out.append(Challenge(name.lower()))
            elif out:
                if raw.startswith('"'):
                    raw = re.sub(r"\\(.)", r"\1", raw[1:-1])
                out[-1].params[name.lower()] = raw
    return out


def digest_response(*, algorithm: str, username: str, realm: str, password: str, method: str, uri: str,
                    nonce: str, nc: str | None = None, cnonce: str | None = None, qop: str | None = None) -> str:
    """The ``response`` of RFC 7616 §3.4.1 for qop ``auth`` (or none, RFC 2069)."""
    base = algorithm.upper().removesuffix("-SESS")
    hash_fn = _HASHES[base]

    def h(text: str) -> str:
        return hash_fn(text.encode("utf-8")).hexdigest()

    ha1 = h(f"{username}:{realm}:{password}")
    if algorithm.upper().endswith("-SESS"):
        ha1 = h(f"{ha1}:{nonce}:{cnonce}")
    ha2 = h(f"{method}:{uri}")
    if qop:
        return h(f"{ha1}:{nonce}:{nc}:{cnonce}:{qop}:{ha2}")
    return h(f"{ha1}:{nonce}:{ha2}")


def best_digest(challenges: list[Challenge]) -> Challenge | None:
    """The strongest usable Digest challenge (SHA-256 before MD5; qop auth or none)."""
    usable = []
    for challenge in challenges:
        if challenge.scheme != "digest" or "nonce" not in challenge.params:
            continue
        algorithm = challenge.params.get("algorithm", "MD5").upper()
        qops = [q.strip() for q in challenge.params.get("qop", "").split(",") if q.strip()]
        if algorithm in _PREFERENCE and (not qops or "auth" in qops):
            usable.append((_PREFERENCE.index(algorithm), challenge))
    return min(usable, key=lambda pair: pair[0])[1] if usable else None


class _Digest:
    """Client state of one Digest challenge: the nonce and its request counter."""

    def __init__(self, challenge: Challenge, username: str, password: str):
        self.params = challenge.params
        self.username, self.password = username, password
        self.algorithm = self.params.get("algorithm", "MD5").upper()
        qops = [q.strip() for q in self.params.get("qop", "").split(",") if q.strip()]
        self.qop = "auth" if "auth" in qops else None
        self.nc = 0

    def header(self, method: str, uri: str) -> str:
        self.nc += 1
        nc = f"{self.nc:08x}"
        cnonce = secrets.token_hex(8)
        realm, nonce = self.params.get("realm", ""), self.params["nonce"]
        response = digest_response(algorithm=self.algorithm, username=self.username, realm=realm,
                                   password=self.password, method=method, uri=uri, nonce=nonce,
                                   nc=nc, cnonce=cnonce, qop=self.qop)
        parts = [f'username="{_quote(self.username)}"', f'realm="{_quote(realm)}"', f'nonce="{_quote(nonce)}"',
                 f'uri="{_quote(uri)}"', f"algorithm={self.algorithm}", f'response="{response}"']
        if self.qop:
            parts += [f"qop={self.qop}", f"nc={nc}", f'cnonce="{cnonce}"']
        if "opaque" in self.params:
            parts.append(f'opaque="{_quote(self.params["opaque"])}"')
        return "Digest " + ", ".join(parts)


def _quote(text: str) -> str:
    return text.replace("\\", "\\\\").replace('"', '\\"')


# --- the client -----------------------------------------------------------------------------


def parse_kv(text: str) -> dict[str, str]:
    """``key=value`` lines (the body of ``query=position`` / ``query=limits``)."""
    out = {}
    for line in text.splitlines():
        key, sep, value = line.partition("=")
        if sep and key.strip():
            out[key.strip()] = value.strip()
    return out


class VapixClient:
    """Blocking, thread-safe client of one camera's ``ptz.cgi``.

    ``url`` is ``http://HOST[:PORT]`` or ``https://…`` (a path prefix is kept); the password
    comes from the caller (read from a file by ``acn actuator``), never from the URL.
    """

    def __init__(self, url: str, user: str, password: str, *, timeout: float = 3.0, retries: int = 2,
                 backoff: float = 0.2, max_backoff: float = 2.0, camera: int | None = None,
                 ssl_context: ssl.SSLContext | None = None):
        parts = urllib.parse.urlsplit(url)
        if parts.scheme not in ("http", "https") or not parts.hostname:
            raise ValueError(f"--url {url!r}: expected http://HOST[:PORT] or https://HOST[:PORT]")
        if parts.username or parts.password:
            raise ValueError(f"--url {url!r}: give the user with --user and the password with --password-file, "
                             "not in the URL")
        try:
            self.port = parts.port or (443 if parts.scheme == "https" else 80)
        except ValueError:
            raise ValueError(f"--url {url!r}: bad port") from None
        if timeout <= 0 or retries < 0 or backoff < 0:
            raise ValueError("timeout must be > 0, retries and backoff ≥ 0")
        self.url = url.rstrip("/")
        self.https = parts.scheme == "https"
        self.host = parts.hostname
        self.prefix = parts.path.rstrip("/")
        self.user, self._password = user, password
        self.timeout, self.retries, self.backoff, self.max_backoff = timeout, retries, backoff, max_backoff
        self.camera = camera
        self.ssl_context = ssl_context
        self.requests_sent = 0
        self._conn: http.client.HTTPConnection | None = None
        self._digest: _Digest | None = None
        self._basic = False
        self._lock = threading.Lock()

    def close(self) -> None:
        with self._lock:
            self._drop()

    def _drop(self) -> None:
        if self._conn is not None:
            self._conn.close()
            self._conn = None

    def _connection(self) -> http.client.HTTPConnection:
        if self._conn is None:
            if self.https:
                self._conn = http.client.HTTPSConnection(self.host, self.port, timeout=self.timeout,
                                                         context=self.ssl_context)
            else:
                self._conn = http.client.HTTPConnection(self.host, self.port, timeout=self.timeout)
        return self._conn

    def _authorization(self, uri: str) -> str | None:
        if self._digest is not None:
            return self._digest.header("GET", uri)
        if self._basic:
            token = base64.b64encode(f"{self.user}:{self._password}".encode()).decode()
            return f"Basic {token}"
        return None

    def _roundtrip(self, uri: str) -> tuple[int, str, list[str], bytes, bool]:
        headers = {"Host": self.host if self.port in (80, 443) else f"{self.host}:{self.port}",
                   "Accept": "text/plain", "User-Agent": "acn_mw"}
        auth = self._authorization(uri)
        if auth:
            headers["Authorization"] = auth
        conn = self._connection()
        try:
            self.requests_sent += 1
            conn.request("GET", uri, headers=headers)
            response = conn.getresponse()
            body = response.read()
        except BaseException:
            self._drop()
            raise
        if response.will_close:
            self._drop()
        return response.status, response.reason, response.headers.get_all("WWW-Authenticate") or [], body, bool(auth)

    def _on_401(self, challenges: list[str], sent_auth: bool, rounds: int) -> None:
        parsed = parse_www_authenticate(challenges)
        digest = best_digest(parsed)
        stale = digest is not None and digest.params.get("stale", "").lower() == "true"
        if (sent_auth and not stale) or rounds > 3:
            raise VapixError("auth", f"camera at {self.url} refused user {self.user!r} (HTTP 401): "
                                     "wrong user name or password, or the user may not control PTZ")
        if digest is not None:
            self._digest, self._basic = _Digest(digest, self.user, self._password), False
            return
        if any(c.scheme == "basic" for c in parsed):
            if not self.https:
                raise VapixError("auth", f"camera at {self.url} offers only HTTP Basic authentication over "
                                         "plain HTTP; refusing to send the password unencrypted "
                                         "(use an https:// URL, or enable Digest on the camera)")
            self._basic = True
            return
        schemes = ", ".join(sorted({c.scheme for c in parsed})) or "none"
        raise VapixError("auth", f"camera at {self.url} asks for authentication this client cannot give "
                                 f"(schemes: {schemes})")

    def request(self, params: dict[str, object], *, idempotent: bool = True) -> str:
        """One ptz.cgi request; returns the body ("" for 204). Raises VapixError."""
        if self.camera is not None:
            params = {"camera": self.camera, **params}
        query = urllib.parse.urlencode(params, safe=",")
        uri = f"{self.prefix}{PTZ_CGI}?{query}"
        with self._lock:
            return self._request_locked(uri, query, idempotent)

    def _request_locked(self, uri: str, query: str, idempotent: bool) -> str:
        attempt, rounds, delay = 0, 0, self.backoff
        while True:
            retriable = idempotent
            try:
                status, reason, challenges, body, sent_auth = self._roundtrip(uri)
            except TimeoutError:
                error = VapixError("timeout", f"camera at {self.url} did not answer {query} within "
                                              f"{self.timeout:g} s")
            except ssl.SSLCertVerificationError as exc:  # retrying cannot help; the operator can
                raise VapixError("auth", f"camera at {self.url}: its TLS certificate was not accepted "
                                         f"({exc.verify_message or exc.reason}); give the CA that signed it "
                                         "with --ca-file, or --insecure for a self-signed one") from None
            except ConnectionRefusedError as exc:
                retriable = True  # nothing reached the camera
                error = VapixError("unreachable", f"cannot reach camera at {self.url}: {exc.strerror or exc}")
            except (OSError, http.client.HTTPException) as exc:
                error = VapixError("unreachable", f"cannot reach camera at {self.url}: {exc}")
            else:
                if status == 401:
                    rounds += 1
                    self._on_401(challenges, sent_auth, rounds)
                    continue
                text = body.decode("utf-8", "replace")
                if text.lstrip().startswith("Error:"):
                    raise VapixError("device", f"camera at {self.url} refused {query}: {text.strip()}")
                if status in (200, 204):
                    return "" if status == 204 else text
                first_line = text.strip().splitlines()[0][:200] if text.strip() else ""
                error = VapixError("auth" if status == 403 else "device",
                                   f"camera at {self.url} answered {query} with HTTP {status} {reason}"
                                   + (f": {first_line}" if first_line else ""))
                if status < 500:
                    raise error
            if not retriable or attempt >= self.retries:
                raise error
            attempt += 1
            log.info("%s; retry %d of %d in %.2f s", error.message, attempt, self.retries, delay)
            time.sleep(delay)
            delay = min(delay * 2, self.max_backoff)
