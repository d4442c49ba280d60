"""A local network run securely (``acn up --secure``, DESIGN.md §12): its certificates and ACL.

:func:`prepare_local` writes, in one folder, the CA (kept and reused when it is already
there), a certificate for each camera ``cam-<id>``, the simulated plant (which plays every
perceiver), the readers (the live map, and ``acn up``'s wire observer) and the one router
``router-<site>``, and ``acl.json`` for the network (without the devices revoked there, :func:`revoke`); :class:`SecureNetwork` then hands out each device's ``[zenoh.tls]`` section and the
router's command-line flags.
"""

from __future__ import annotations

import json
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

from cryptography import x509

from acn_mw.config.tls import TlsSection
from acn_mw.layer1_comm.zenoh_io import certs
from acn_mw.layer1_comm.zenoh_io.acl import network_acl, without, write_acl

ACL_FILE = "acl.json"


@dataclass(frozen=True)
class SecureNetwork:
    """The certificates folder of one network and the name of its router."""

    folder: Path
    router: str

    def tls(self, name: str) -> TlsSection:
        """The ``[zenoh.tls]`` section of device ``name`` (``cam-3``, ``world`` …)."""
        return TlsSection(ca=str(self.folder / certs.CA_FILE), certificate=str(self.folder / f"{name}.pem"),
                          key=str(self.folder / f"{name}.key"))

    def router_flags(self) -> list[str]:
        """``acn router`` flags: its certificates and the access control."""
        return ["--certs", str(self.folder), "--name", self.router, "--acl", str(self.folder / ACL_FILE)]


def prepare_local(folder: str | Path, net: str, cameras: Iterable[int], *, world: str = "world",
                  readers: Iterable[str] = ("map", "observer"), site: str = "local") -> SecureNetwork:
    """Write the certificates and ACL of a one-router network whose plant plays the perceivers."""
    folder = Path(folder)
    cameras, readers = sorted(set(cameras)), list(readers)
    devices = certs.network_devices(cameras, (), [site], [world, *readers])
    reuse = (folder / certs.CA_FILE).exists() and (folder / certs.CA_KEY_FILE).exists()
    certs.write_network(folder, devices, reuse_ca=reuse)
    acl = network_acl(net, cameras, world=world, world_perceivers=cameras, readers=readers)
    write_acl(folder / ACL_FILE, without(acl, [e["name"] for e in certs.revoked(folder)]))
    return SecureNetwork(folder, certs.router_name(site))


def revoke(out: str | Path, names: list[str]) -> list[Path]:
    """Revoke devices by certificate name in ``out``: add them to ``revoked.json`` (with the
    serial of the certificate there, if any), delete their key and certificate, and take them
    out of ``acl.json`` if there is one, so the router refuses them at its next start. Returns
    the files written; ValueError for a name the folder never issued."""
    out = Path(out)
    entries = certs.revoked(out)
    known = {e["name"] for e in entries}
    acl_path = out / ACL_FILE
    acl = json.loads(acl_path.read_text(encoding="utf-8")) if acl_path.exists() else None
    named = set() if acl is None else {n for s in acl["subjects"] for n in s["cert_common_names"]}
    for name in names:
        pem = out / f"{name}.pem"
        if name not in known and not pem.exists() and name not in named:
            raise ValueError(f"{name!r}: no certificate {pem} and no such device in the access control")
        if name in known:
            continue
        serial = format(x509.load_pem_x509_certificate(pem.read_bytes()).serial_number, "x") if pem.exists() else None
        entries.append({"name": name, "serial": serial})
        for path in (pem, out / f"{name}.key"):
            path.unlink(missing_ok=True)
    written = [certs.write_atomic(out / certs.REVOKED_FILE, (json.dumps(entries, indent=1) + "\n").encode(), 0o644)]
    if acl is not None:
        written.append(write_acl(acl_path, without(acl, [e["name"] for e in entries])))
    return written
