"""A certificate authority and one key + certificate per device, for Zenoh's mutual TLS.

DESIGN.md §12 (security): every device of a network proves who it is with a certificate of
the network's own CA, and the router's access control (:mod:`.acl`) grants keys by the
certificate's common name (CN) — ``cam-<id>``, ``perceiver-<id>``, ``router-<site>``, or a
named client such as ``world`` or ``map``. X.509 v3 as profiled by RFC 5280, built with the
``cryptography`` library; nothing here is home-made cryptography.

Choices (what rustls, Zenoh's TLS, accepts): ECDSA P-256 keys with SHA-256 signatures, keys in
unencrypted PKCS#8 PEM, mode 0600; the CA is marked ``CA:TRUE, pathlen:0`` and may only sign
certificates; a device certificate carries its CN as a DNS name too, the extended key usage
*client auth* (routers: *server auth* as well), and — for routers — the subject alternative
names ``localhost``, ``127.0.0.1`` and ``::1`` plus any host names given, because a client
checks the router's name against the endpoint it dialled (Zenoh's
``verify_name_on_connect``). Files: ``DIR/ca.pem`` + ``DIR/ca.key`` and ``DIR/<CN>.pem`` +
``DIR/<CN>.key``, each written atomically (temporary file, then rename).
"""

from __future__ import annotations

import datetime as dt
import ipaddress
import json
import os
import re
import secrets
import tempfile
from dataclasses import dataclass
from pathlib import Path

from cryptography import x509
from cryptography.hazmat.primitives import hashes, serialization
from cryptography.hazmat.primitives.asymmetric import ec
from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

from acn_mw.config.tls import certificate_name

CA_FILE = "ca.pem"
REVOKED_FILE = "revoked.json"
"""The devices revoked in a certificates folder (:func:`revoke`)."""
CA_KEY_FILE = "ca.key"
NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_-]{0,62}$")
"""A device or site name: one DNS label (letters, digits, ``-``; ``_`` allowed for sites)."""
LOOPBACK_NAMES = ("localhost", "127.0.0.1", "::1")
MAX_ID = 0xFFFFFFFE
CLOCK_SKEW = dt.timedelta(minutes=5)
"""Certificates are valid from a little before now, for devices whose clocks lag."""


def camera_name(camera_id: int) -> str:
    return f"cam-{camera_id}"


def perceiver_name(perceiver_id: int) -> str:
    return f"perceiver-{perceiver_id}"


def router_name(site: str) -> str:
    return f"router-{site}"


def parse_ids(text: str) -> list[int]:
    """``"0-8,12"`` → [0, 1, …, 8, 12]: comma-separated ids and inclusive ranges, sorted, unique.

    Raises ValueError naming the bad part."""
    ids: set[int] = set()
    for part in text.split(","):
        part = part.strip()
        low, dash, high = part.partition("-")
        if not low.isdigit() or (dash and not high.isdigit()):
            raise ValueError(f"{part!r} is not an id or a range like 0-8")
        first, last = int(low), int(high) if dash else int(low)
        if last < first:
            raise ValueError(f"range {part!r} runs backwards")
        if last > MAX_ID:
            raise ValueError(f"id {last} is beyond {MAX_ID}")
        if last - first >= 1_000_000:
            raise ValueError(f"range {part!r} has more than a million ids")
        ids.update(range(first, last + 1))
    return sorted(ids)


def parse_names(text: str) -> list[str]:
    """``"site-a,site-b"`` → ["site-a", "site-b"]; raises ValueError naming a bad name."""
    names = [n.strip() for n in text.split(",")]
    for name in names:
        if not NAME.match(name):
            raise ValueError(f"{name!r} is not a name of letters, digits, '-' and '_' (at most 63)")
    return list(dict.fromkeys(names))


@dataclass(frozen=True)
class Device:
    """One certificate to issue: its CN, and whether it is a router (a TLS server)."""

    name: str
    router: bool = False
    hosts: tuple[str, ...] = ()
    """Extra subject alternative names (DNS names or IP addresses) of a router."""


def network_devices(cameras: list[int] = (), perceivers: list[int] = (), sites: list[str] = (),
                    clients: list[str] = (), router_hosts: tuple[str, ...] = ()) -> list[Device]:
    """The devices of one network, named as DESIGN.md §12 says."""
    devices = [Device(camera_name(k)) for k in cameras]
    devices += [Device(perceiver_name(p)) for p in perceivers]
    devices += [Device(router_name(s), router=True, hosts=tuple(router_hosts)) for s in sites]
    devices += [Device(c) for c in clients]
    names = [d.name for d in devices]
    clash = sorted({n for n in names if names.count(n) > 1})
    if clash:
        raise ValueError(f"two devices would be called {clash[0]!r}")
    return devices


def new_ca(common_name: str = "acn_mw network CA", days: int = 3650,
           now: dt.datetime | None = None) -> tuple[ec.EllipticCurvePrivateKey, x509.Certificate]:
    """A self-signed CA that may sign device certificates only (``pathlen:0``)."""
    now = now or dt.datetime.now(dt.timezone.utc)
    key = ec.generate_private_key(ec.SECP256R1())
    name = x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, common_name),
                      x509.NameAttribute(NameOID.ORGANIZATION_NAME, "acn_mw")])
    public = key.public_key()
    cert = (
        x509.CertificateBuilder()
        .subject_name(name).issuer_name(name).public_key(public)
        .serial_number(_serial())
        .not_valid_before(now - CLOCK_SKEW).not_valid_after(now + dt.timedelta(days=days))
        .add_extension(x509.BasicConstraints(ca=True, path_length=0), critical=True)
        .add_extension(x509.KeyUsage(digital_signature=False, content_commitment=False, key_encipherment=False,
                                     data_encipherment=False, key_agreement=False, key_cert_sign=True,
                                     crl_sign=True, encipher_only=False, decipher_only=False), critical=True)
        .add_extension(x509.SubjectKeyIdentifier.from_public_key(public), critical=False)
        .sign(key, hashes.SHA256())
    )
    return key, cert


def issue(ca_key: ec.EllipticCurvePrivateKey, ca_cert: x509.Certificate, device: Device, days: int = 825,
          now: dt.datetime | None = None) -> tuple[ec.EllipticCurvePrivateKey, x509.Certificate]:
    """A fresh key and a certificate for ``device``, signed by the CA."""
    now = now or dt.datetime.now(dt.timezone.utc)
    key = ec.generate_private_key(ec.SECP256R1())
    public = key.public_key()
    usages = [ExtendedKeyUsageOID.CLIENT_AUTH] + ([ExtendedKeyUsageOID.SERVER_AUTH] if device.router else [])
    hosts = [device.name] + (list(LOOPBACK_NAMES) + list(device.hosts) if device.router else [])
    cert = (
        x509.CertificateBuilder()
        .subject_name(x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, device.name)]))
        .issuer_name(ca_cert.subject).public_key(public)
        .serial_number(_serial())
        .not_valid_before(now - CLOCK_SKEW).not_valid_after(now + dt.timedelta(days=days))
        .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True)
        .add_extension(x509.KeyUsage(digital_signature=True, content_commitment=False, key_encipherment=False,
                                     data_encipherment=False, key_agreement=False, key_cert_sign=False,
                                     crl_sign=False, encipher_only=False, decipher_only=False), critical=True)
        .add_extension(x509.ExtendedKeyUsage(usages), critical=False)
        .add_extension(x509.SubjectAlternativeName([_general_name(h) for h in dict.fromkeys(hosts)]), critical=False)
        .add_extension(x509.SubjectKeyIdentifier.from_public_key(public), critical=False)
        .add_extension(x509.AuthorityKeyIdentifier.from_issuer_public_key(ca_key.public_key()), critical=False)
        .sign(ca_key, hashes.SHA256())
    )
    return key, cert


def write_network(out: str | Path, devices: list[Device], *, force: bool = False, reuse_ca: bool = False,
                  ca_days: int = 3650, days: int = 825) -> list[Path]:
    """Write (or reuse) the CA in ``out`` and a key + certificate per device; the paths written.

    An existing CA is never replaced unless ``force`` (every certificate it signed would stop
    working); ``reuse_ca`` issues the devices' certificates from it instead, e.g. to add a
    camera to a running network. Raises FileExistsError, or ValueError for a CA that cannot be
    read."""
    out = Path(out)
    ca_pem, ca_key_path = out / CA_FILE, out / CA_KEY_FILE
    has_ca = ca_pem.exists() or ca_key_path.exists()
    if has_ca and reuse_ca:
        ca_key, ca_cert = load_ca(out)
        written = []
    elif has_ca and not force:
        raise FileExistsError(f"{ca_pem} already exists; --reuse-ca to issue certificates from it, "
                              "--force to replace it (the certificates it signed stop working)")
    else:
        out.mkdir(parents=True, exist_ok=True)
        ca_key, ca_cert = new_ca(days=ca_days)
        written = [_write_key(ca_key_path, ca_key), _write_cert(ca_pem, ca_cert)]
    for device in devices:
        key, cert = issue(ca_key, ca_cert, device, days=days)
        written += [_write_key(out / f"{device.name}.key", key), _write_cert(out / f"{device.name}.pem", cert)]
    return written


def revoked(out: str | Path) -> list[dict]:
    """The devices revoked in ``out`` (``revoked.json``): each ``{"name", "serial"}``; [] if none.
    ValueError names a file that is not such a list."""
    path = Path(out) / REVOKED_FILE
    if not path.exists():
        return []
    try:
        entries = json.loads(path.read_text(encoding="utf-8"))
        if not isinstance(entries, list) or not all(isinstance(e, dict) and isinstance(e.get("name"), str)
                                                    for e in entries):
            raise ValueError("expected a list of {\"name\": …, \"serial\": …}")
    except (OSError, ValueError) as exc:
        raise ValueError(f"{path}: {exc}") from None
    return entries


def load_ca(out: str | Path) -> tuple[ec.EllipticCurvePrivateKey, x509.Certificate]:
    """The CA key and certificate kept in ``out``; ValueError when they are missing or unusable."""
    out = Path(out)
    try:
        cert = x509.load_pem_x509_certificate((out / CA_FILE).read_bytes())
        key = serialization.load_pem_private_key((out / CA_KEY_FILE).read_bytes(), password=None)
    except (OSError, ValueError, TypeError) as exc:
        raise ValueError(f"cannot read the CA in {out}: {exc}") from None
    if not isinstance(key, ec.EllipticCurvePrivateKey) or key.public_key() != cert.public_key():
        raise ValueError(f"{out / CA_KEY_FILE} is not the key of {out / CA_FILE}")
    return key, cert


def common_name(cert_path: str | Path) -> str:
    """The CN of a PEM certificate (what Zenoh's access control matches)."""
    return certificate_name(str(cert_path))


def _serial() -> int:
    return secrets.randbits(159) | 1  # positive, at most 20 octets (RFC 5280 §4.1.2.2)


def _general_name(host: str) -> x509.GeneralName:
    try:
        return x509.IPAddress(ipaddress.ip_address(host))
    except ValueError:
        return x509.DNSName(host)


def _write_key(path: Path, key: ec.EllipticCurvePrivateKey) -> Path:
    data = key.private_bytes(serialization.Encoding.PEM, serialization.PrivateFormat.PKCS8,
                             serialization.NoEncryption())
    return write_atomic(path, data, 0o600)


def _write_cert(path: Path, cert: x509.Certificate) -> Path:
    return write_atomic(path, cert.public_bytes(serialization.Encoding.PEM), 0o644)


def write_atomic(path: Path, data: bytes, mode: int) -> Path:
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.")  # created 0600
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            os.fchmod(f.fileno(), mode)
        os.replace(tmp, path)
    except BaseException:
        os.unlink(tmp)
        raise
    return path
