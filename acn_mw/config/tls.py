"""``[zenoh.tls]``: the certificates a device shows and trusts on Zenoh's TLS links (DESIGN.md §12).

Zenoh's ``transport/link/tls`` settings in the project's words: ``ca`` is the network's CA
(``root_ca_certificate``), ``certificate`` + ``key`` the device's own (Zenoh's listen and
connect certificate and private key), ``mutual`` Zenoh's ``enable_mtls``: a router then
accepts only clients with a certificate of that CA, and a client shows its own — what the
router's access control matches by common name. ``acn certs`` writes these files. Relative
paths are taken from the working directory of the process, as Zenoh does.
"""

from __future__ import annotations

import os
import stat
from pathlib import Path

from pydantic import Field, field_validator, model_validator

from acn_mw.config.base import Strict


def tls_endpoint_problem(endpoints: list[str], tls: bool) -> str | None:
    """Why these endpoints do not go with TLS set (or not set), or None when they do.

    With TLS every endpoint is ``tls/…``: a ``tcp/`` one beside it would let a stranger in
    without a certificate. Without TLS a ``tls/`` endpoint has no certificate to use."""
    for endpoint in endpoints:
        if tls and not endpoint.startswith("tls/"):
            return f"{endpoint!r} is not a tls/HOST:PORT endpoint, and TLS is set: every endpoint must be tls/"
        if not tls and endpoint.startswith("tls/"):
            return f"{endpoint!r} needs certificates, and TLS is not set"
    return None


class TlsSection(Strict):
    """Zenoh TLS with mutual authentication (``transport/link/tls``)."""

    ca: str = Field(min_length=1, description="PEM certificate of the network's CA, trusted for routers and peers")
    certificate: str | None = Field(
        None, min_length=1, description="PEM certificate of this device, signed by the CA (CN cam-<id>, …)")
    key: str | None = Field(None, min_length=1, description="PEM private key of that certificate (mode 0600)")
    mutual: bool = Field(True, description="mutual authentication: every side shows a certificate of the CA")
    verify_name: bool = Field(
        True, description="check that a router's certificate names the host of the endpoint dialled")
    close_on_expiry: bool = Field(False, description="close a link when the other side's certificate expires")

    @field_validator("ca", "certificate")
    @classmethod
    def _certificate_file(cls, value: str | None) -> str | None:
        if value is not None:
            _check_pem(value, "CERTIFICATE")
        return value

    @field_validator("key")
    @classmethod
    def _key_file(cls, value: str | None) -> str | None:
        if value is not None:
            _check_pem(value, "PRIVATE KEY")
            mode = os.stat(value).st_mode
            if mode & (stat.S_IRWXG | stat.S_IRWXO):
                raise ValueError(f"{value} can be read by others (mode {stat.S_IMODE(mode):04o}); chmod 600 it")
        return value

    @model_validator(mode="after")
    def _certificate_with_key(self) -> "TlsSection":
        if (self.certificate is None) != (self.key is None):
            raise ValueError("certificate and key go together: give both or neither")
        if self.mutual and self.certificate is None:
            raise ValueError("mutual authentication needs this device's certificate and key")
        return self


def certificate_name(path: str) -> str:
    """The common name (CN) of a PEM certificate, "" when it has none; ValueError when the file
    is not a certificate."""
    from cryptography import x509
    from cryptography.x509.oid import NameOID

    try:
        cert = x509.load_pem_x509_certificate(Path(path).read_bytes())
    except (OSError, ValueError) as exc:
        raise ValueError(f"cannot read the certificate {path}: {exc}") from None
    names = cert.subject.get_attributes_for_oid(NameOID.COMMON_NAME)
    return str(names[0].value) if names else ""


def check_certificate_name(tls: "TlsSection | None", name: str, who: str) -> None:
    """The router's ACL grants a device's keys by its certificate's name (DESIGN.md §12): a
    device showing another name than ``name`` (``cam-3``, ``perceiver-0``) would be denied
    everything it publishes, so the config is refused, naming ``who`` it is for."""
    if tls is None or tls.certificate is None:
        return
    found = certificate_name(tls.certificate)
    if found != name:
        raise ValueError(f"zenoh.tls.certificate {tls.certificate} is {found!r}'s, not {who}'s ({name})")


def _check_pem(path: str, kind: str) -> None:
    try:
        head = Path(path).read_bytes()[:4096]
    except FileNotFoundError:
        raise ValueError(f"no such file: {path}") from None
    except OSError as exc:
        raise ValueError(f"cannot read {path}: {exc.strerror}") from None
    if b"-----BEGIN " not in head or f"{kind}-----".encode() not in head:
        raise ValueError(f"{path} is not a PEM {kind.lower()}")
