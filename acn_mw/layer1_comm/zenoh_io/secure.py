"""A local network run securely (``acn up --secure``, DESIGN.md §12): its certificates and ACL.

:func:`prepare_local` writes, in one folder, the CA (kept and reused when it is already
there), a certificate for each camera ``cam-<id>``, the simulated plant (which plays every
perceiver), the readers (the live map, and ``acn up``'s wire observer) and the one router
``router-<site>``, and ``acl.json`` for the network; :class:`SecureNetwork` then hands out each device's ``[zenoh.tls]`` section and the
router's command-line flags.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

from acn_mw.config.tls import TlsSection
from acn_mw.layer1_comm.zenoh_io import certs
from acn_mw.layer1_comm.zenoh_io.acl import network_acl, write_acl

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
    write_acl(folder / ACL_FILE, network_acl(net, cameras, world=world, world_perceivers=cameras, readers=readers))
    return SecureNetwork(folder, certs.router_name(site))
