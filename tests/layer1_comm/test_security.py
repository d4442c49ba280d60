"""Mutual TLS and the router's access control, with real Zenoh sessions on loopback (DESIGN.md §12).

A router in this process (``mode: "router"``) with the network's certificates and ACL, and
clients holding the certificates ``acn certs`` writes. "Never arrives" is tested by order: a
client's forged put is followed, on the same link and at the same priority, by a put the ACL
allows; Zenoh keeps that order per link and priority, so once the allowed sample is in, the
forged one would have been delivered before it.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import stat
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
import zenoh
from cryptography import x509
from cryptography.x509.oid import NameOID

from acn_mw.commands import main
from acn_mw.config.base import ConfigError, load_toml
from acn_mw.config.node import ZenohSection
from acn_mw.config.tls import TlsSection
from acn_mw.layer1_comm import keys
from acn_mw.layer1_comm.wire import TIM
from acn_mw.layer1_comm.zenoh_io import certs
from acn_mw.layer1_comm.zenoh_io.acl import network_acl, write_acl
from acn_mw.layer1_comm.zenoh_io.session import free_tcp_port, wait_for_tcp, zenoh_config, zenoh_config_dict

NET = "sec"
CELL = (1, 1)
WAIT_S = 5.0


@pytest.fixture(scope="module")
def pki(tmp_path_factory) -> Path:
    """The network's CA and certificates: cameras 3, 4; perceiver 0; router site-a; world; map."""
    out = tmp_path_factory.mktemp("pki")
    certs.write_network(out, certs.network_devices([3, 4], [0], ["site-a"], ["world", "map"]))
    write_acl(out / "acl.json", network_acl(NET, [3, 4], [0], world="world", readers=["map"], sites=["site-a"]))
    return out


@pytest.fixture(scope="module")
def stranger_pki(tmp_path_factory) -> Path:
    """Another CA, with a certificate that claims to be camera 3."""
    out = tmp_path_factory.mktemp("stranger")
    certs.write_network(out, certs.network_devices([3]))
    return out


def tls_of(folder: Path, name: str | None, ca: Path | None = None) -> TlsSection:
    ca = ca or folder
    if name is None:
        return TlsSection(ca=str(ca / "ca.pem"), mutual=False)
    return TlsSection(ca=str(ca / "ca.pem"), certificate=str(folder / f"{name}.pem"), key=str(folder / f"{name}.key"))


@pytest.fixture
def router(pki):
    """Factory: an mTLS router on a free loopback port, with or without the ACL; its endpoint."""
    opened = []

    def start(acl: bool) -> str:
        endpoint = f"tls/127.0.0.1:{free_tcp_port()}"
        access = network_acl(NET, [3, 4], [0], world="world", readers=["map"]) if acl else None
        opened.append(zenoh.open(zenoh_config("router", listen=[endpoint], tls=tls_of(pki, "router-site-a"),
                                              access_control=access)))
        return endpoint

    yield start
    for s in opened:
        s.close()


@pytest.fixture
def client():
    """Factory: a client session with a given TLS section; all closed at the end."""
    opened = []

    def open_client(endpoint: str, tls: TlsSection) -> zenoh.Session:
        s = zenoh.open(zenoh_config("client", connect=[endpoint], tls=tls))
        opened.append(s)
        return s

    yield open_client
    for s in opened:
        s.close()


class Inbox:
    """Samples of a subscriber, and a wait for the first one on a given key."""

    def __init__(self):
        self.samples: list[tuple[str, bytes]] = []
        self._changed = threading.Condition()

    def __call__(self, sample: zenoh.Sample) -> None:
        with self._changed:
            self.samples.append((str(sample.key_expr), sample.payload.to_bytes()))
            self._changed.notify_all()

    def wait_for(self, key: str, timeout: float = WAIT_S) -> bool:
        with self._changed:
            return self._changed.wait_for(lambda: any(k == key for k, _ in self.samples), timeout=timeout)

    def keys(self) -> set[str]:
        with self._changed:
            return {k for k, _ in self.samples}


def publisher(session: zenoh.Session, key: str) -> zenoh.Publisher:
    """A camera channel's publisher as the node declares it (express, one priority for all)."""
    return session.declare_publisher(key, express=True, priority=zenoh.Priority.INTERACTIVE_HIGH)


def wait_matching(pub: zenoh.Publisher) -> bool:
    """Whether the publisher learns of a subscriber within WAIT_S (the router told it one listens)."""
    done = threading.Event()
    listener = pub.declare_matching_listener(lambda status: status.matching and done.set())
    matched = done.is_set() or pub.matching_status.matching or done.wait(WAIT_S)
    listener.undeclare()
    return matched


# --- certificates -------------------------------------------------------------------------


def test_parse_ids_takes_ranges_and_names_the_bad_part():
    assert certs.parse_ids("0-3,12, 2") == [0, 1, 2, 3, 12]
    for bad, why in (("3-1", "backwards"), ("a", "'a'"), ("1-", "'1-'"), ("-2", "'-2'"), ("4294967295", "beyond")):
        with pytest.raises(ValueError, match=why):
            certs.parse_ids(bad)


def test_certificates_name_each_device_and_chain_to_the_ca(pki):
    ca = x509.load_pem_x509_certificate((pki / "ca.pem").read_bytes())
    for name in ("cam-3", "cam-4", "perceiver-0", "router-site-a", "world", "map"):
        cert = x509.load_pem_x509_certificate((pki / f"{name}.pem").read_bytes())
        assert cert.subject.get_attributes_for_oid(NameOID.COMMON_NAME)[0].value == name
        cert.verify_directly_issued_by(ca)
        assert stat.S_IMODE(os.stat(pki / f"{name}.key").st_mode) == 0o600
    assert stat.S_IMODE(os.stat(pki / "ca.key").st_mode) == 0o600
    router = x509.load_pem_x509_certificate((pki / "router-site-a.pem").read_bytes())
    san = router.extensions.get_extension_for_class(x509.SubjectAlternativeName).value
    assert {"localhost", "router-site-a"} <= set(san.get_values_for_type(x509.DNSName))
    assert {str(ip) for ip in san.get_values_for_type(x509.IPAddress)} == {"127.0.0.1", "::1"}
    assert ca.extensions.get_extension_for_class(x509.BasicConstraints).value.ca


def test_an_existing_ca_is_kept_unless_forced(tmp_path):
    certs.write_network(tmp_path, certs.network_devices([0]))
    first = (tmp_path / "ca.pem").read_bytes()
    with pytest.raises(FileExistsError, match="--force"):
        certs.write_network(tmp_path, certs.network_devices([1]))
    certs.write_network(tmp_path, certs.network_devices([1]), reuse_ca=True)
    assert (tmp_path / "ca.pem").read_bytes() == first
    ca = x509.load_pem_x509_certificate(first)
    x509.load_pem_x509_certificate((tmp_path / "cam-1.pem").read_bytes()).verify_directly_issued_by(ca)
    certs.write_network(tmp_path, [], force=True)
    assert (tmp_path / "ca.pem").read_bytes() != first


def test_acn_certs_writes_the_network_and_its_acl(tmp_path, capsys):
    out = tmp_path / "certs"
    assert main(["certs", "--out", str(out), "--cameras", "0-1", "--perceivers", "0", "--routers", "site-a",
                 "--clients", "world,map", "--network", "grid"]) == 0
    names = {p.name for p in out.iterdir()}
    assert {"ca.pem", "ca.key", "cam-0.pem", "cam-1.key", "perceiver-0.pem", "router-site-a.key", "world.pem",
            "map.key", "acl.json"} <= names
    zenoh.Config.from_json5(f'{{"access_control": {(out / "acl.json").read_text()}}}')
    assert main(["certs", "--out", str(out), "--cameras", "2"]) == 1
    assert "already exists" in capsys.readouterr().err
    assert main(["certs", "--out", str(out), "--cameras", "0-x"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--cameras '0-x'" in err


# --- configuration ------------------------------------------------------------------------


def test_zenoh_tls_table_is_validated(pki, tmp_path):
    def load(text: str) -> ZenohSection:
        path = tmp_path / "z.toml"
        path.write_text(text)
        return load_toml(ZenohSection, path)

    good = (f'connect = ["tls/127.0.0.1:7447"]\n[tls]\nca = "{pki}/ca.pem"\n'
            f'certificate = "{pki}/cam-3.pem"\nkey = "{pki}/cam-3.key"\n')
    assert load(good).tls.mutual
    loose = tmp_path / "loose.key"
    loose.write_bytes((pki / "cam-3.key").read_bytes())
    loose.chmod(0o644)
    for text, why in (
        (good.replace("tls/127.0.0.1:7447", "tcp/127.0.0.1:7447"), "every endpoint must be tls/"),
        (good.replace("cam-3.pem", "cam-9.pem"), "no such file"),
        (good.replace(f'"{pki}/cam-3.key"', f'"{loose}"'), "chmod 600"),
        (good.replace("cam-3.pem", "cam-3.key"), "not a PEM certificate"),
        (good.replace(f'key = "{pki}/cam-3.key"\n', ""), "give both or neither"),
        ('connect = ["tls/127.0.0.1:7447"]\n', "add a \\[zenoh.tls\\] table"),
    ):
        with pytest.raises(ConfigError, match=why):
            load(text)


def test_tls_section_becomes_zenohs_link_settings(pki):
    conf = zenoh_config_dict("client", connect=["tls/127.0.0.1:7447"], tls=tls_of(pki, "cam-3"))
    link = conf["transport"]["link"]["tls"]
    assert link["root_ca_certificate"] == str(pki / "ca.pem")
    assert link["connect_certificate"] == link["listen_certificate"] == str(pki / "cam-3.pem")
    assert link["connect_private_key"] == link["listen_private_key"] == str(pki / "cam-3.key")
    assert link["enable_mtls"] is True and link["verify_name_on_connect"] is True
    zenoh_config("client", connect=["tls/127.0.0.1:7447"], tls=tls_of(pki, "cam-3"))  # Zenoh takes it


def test_acl_patterns_include_the_keys_the_code_uses():
    """Each key a camera puts on (keys.py) is allowed for it and for no other camera."""
    acl = network_acl(NET, [3, 4], [0], world="world")
    zenoh.Config.from_json5(json.dumps({"access_control": acl}))

    def allowed(cn: str, message: str, flow: str, key: str) -> bool:
        policies = [p for p in acl["policies"] if f"cn-{cn}" in p["subjects"]]
        rules = {r["id"]: r for r in acl["rules"]}
        return any(message in rules[r]["messages"] and flow in rules[r]["flows"]
                   and any(zenoh.KeyExpr(e).includes(zenoh.KeyExpr(key)) for e in rules[r]["key_exprs"])
                   for p in policies for r in p["rules"])

    own = [keys.camera_key(NET, c, CELL, 3) for c in keys.CAMERA_CHANNELS]
    own += [keys.sync_key(NET, 3), keys.capture_key(NET, 3), keys.frame_key(NET, 3)]
    for key in own:
        assert allowed("cam-3", "put", "ingress", key), key
        assert not allowed("cam-4", "put", "ingress", key), key
    assert allowed("cam-3", "liveliness_token", "ingress", keys.alive_key(NET, 3))
    assert not allowed("cam-3", "liveliness_token", "ingress", keys.alive_key(NET, 4))
    assert allowed("perceiver-0", "put", "ingress", keys.perceiver_key(NET, 0))
    assert not allowed("cam-3", "put", "ingress", keys.perceiver_key(NET, 0))
    assert allowed("world", "put", "ingress", keys.perceiver_key(NET, 0))
    assert allowed("world", "declare_subscriber", "ingress", f"acn/{NET}/tim/*/*")  # the perceivers' relay
    assert not allowed("world", "put", "ingress", keys.camera_key(NET, "tim", CELL, 3))
    for sub in keys.camera_subscriptions(NET, "tim", CELL):
        assert allowed("cam-3", "declare_subscriber", "ingress", sub)
    assert not allowed("cam-3", "declare_subscriber", "ingress", f"acn/{NET}/**")
    assert not allowed("perceiver-0", "declare_subscriber", "ingress", keys.perceiver_key(NET, 0))


# --- real sessions: who gets in -----------------------------------------------------------


def test_mtls_client_with_a_valid_certificate_exchanges_a_sample(pki, router, client):
    endpoint = router(acl=False)
    inbox = Inbox()
    listener = client(endpoint, tls_of(pki, "cam-4"))
    sub = listener.declare_subscriber("demo/**", inbox)
    speaker = publisher(client(endpoint, tls_of(pki, "cam-3")), "demo/hello")
    assert wait_matching(speaker)
    speaker.put(b"hello")
    assert inbox.wait_for("demo/hello")
    assert inbox.samples == [("demo/hello", b"hello")]
    sub.undeclare()


def test_client_without_a_certificate_cannot_connect(pki, router, client):
    endpoint = router(acl=False)
    with pytest.raises(zenoh.ZError, match="Unable to connect"):
        client(endpoint, tls_of(pki, None))


def test_client_with_another_cas_certificate_cannot_connect(pki, stranger_pki, router, client):
    endpoint = router(acl=False)
    with pytest.raises(zenoh.ZError, match="Unable to connect"):  # the router refuses the stranger's cert
        client(endpoint, tls_of(stranger_pki, "cam-3", ca=pki))
    with pytest.raises(zenoh.ZError, match="Unable to connect"):  # and the stranger does not trust the router
        client(endpoint, tls_of(stranger_pki, "cam-3"))


def test_plain_tcp_client_cannot_talk_to_a_tls_router(router):
    endpoint = router(acl=False)
    with pytest.raises(zenoh.ZError):
        zenoh.open(zenoh_config("client", connect=["tcp/" + endpoint.removeprefix("tls/")])).close()


# --- real sessions: the access control ----------------------------------------------------


def test_camera_3_cannot_put_on_camera_4s_keys_but_can_on_its_own(pki, router, client):
    endpoint = router(acl=True)
    inbox = Inbox()
    cam4 = client(endpoint, tls_of(pki, "cam-4"))
    subs = [cam4.declare_subscriber(k, inbox) for c in keys.CAMERA_CHANNELS
            for k in keys.camera_subscriptions(NET, c, CELL)]
    cam3 = client(endpoint, tls_of(pki, "cam-3"))
    forged = {c: publisher(cam3, keys.camera_key(NET, c, CELL, 4)) for c in keys.CAMERA_CHANNELS}
    own = {c: publisher(cam3, keys.camera_key(NET, c, CELL, 3)) for c in keys.CAMERA_CHANNELS}
    # Every channel's subscription has reached cam-3, not only the TIMs' (a put before would be lost).
    assert all(wait_matching(own[c]) for c in keys.CAMERA_CHANNELS)
    # Puts are express and may be dropped on a loaded host (Zenoh's put drops under congestion),
    # so both rounds repeat until every own key arrived: each forged put gets as many chances.
    deadline = time.monotonic() + WAIT_S
    wanted = {keys.camera_key(NET, c, CELL, 3) for c in keys.CAMERA_CHANNELS}
    while not wanted <= inbox.keys() and time.monotonic() < deadline:
        for channel in keys.CAMERA_CHANNELS:
            forged[channel].put(b"forged")
        for channel in keys.CAMERA_CHANNELS:
            own[channel].put(b"own")
        inbox.wait_for(min(wanted - inbox.keys(), default=""), timeout=0.5)
    assert wanted <= inbox.keys(), wanted - inbox.keys()
    assert {k for k, _ in inbox.samples} == {keys.camera_key(NET, c, CELL, 3) for c in keys.CAMERA_CHANNELS}
    assert all(payload == b"own" for _, payload in inbox.samples)
    for s in subs:
        s.undeclare()


def test_a_forged_tim_on_a_perceiver_key_from_a_camera_does_not_arrive(pki, router, client):
    endpoint = router(acl=True)
    inbox = Inbox()
    cam4 = client(endpoint, tls_of(pki, "cam-4"))
    subs = [cam4.declare_subscriber(keys.perceiver_key(NET, 0), inbox),
            cam4.declare_subscriber(keys.camera_subscriptions(NET, "tim", CELL)[4], inbox)]
    cam3 = client(endpoint, tls_of(pki, "cam-3"))
    observed = TIM(7, 3, 1000, 1000, 0, 0, 1234, 1, 0).encode()
    fake_request, own_tim = publisher(cam3, keys.perceiver_key(NET, 0)), publisher(cam3, keys.camera_key(
        NET, "tim", CELL, 3))
    assert wait_matching(own_tim)
    fake_request.put(observed)
    own_tim.put(observed)
    assert inbox.wait_for(keys.camera_key(NET, "tim", CELL, 3))
    assert inbox.keys() == {keys.camera_key(NET, "tim", CELL, 3)}
    perceiver = publisher(client(endpoint, tls_of(pki, "perceiver-0")), keys.perceiver_key(NET, 0))
    assert wait_matching(perceiver)
    perceiver.put(TIM(8, 0xFFFFFFFF, 0, 0, 0, 0, 1234, 0, 0).encode())
    assert inbox.wait_for(keys.perceiver_key(NET, 0))  # the perceiver itself gets through
    for s in subs:
        s.undeclare()


def test_liveliness_tokens_and_capture_queries_follow_the_ids(pki, router, client):
    endpoint = router(acl=True)
    world = client(endpoint, tls_of(pki, "world"))
    queryable = world.declare_queryable(f"acn/{NET}/capture/*", lambda q: q.reply(q.key_expr, b"judged"))
    cam3 = client(endpoint, tls_of(pki, "cam-3"))
    tokens = [cam3.liveliness().declare_token(keys.alive_key(NET, k)) for k in (3, 4)]
    cam4 = client(endpoint, tls_of(pki, "cam-4"))
    seen: set[str] = set()
    for _ in range(50):  # until camera 3's token reached camera 4 through the router
        seen = {str(r.ok.key_expr) for r in cam4.liveliness().get(f"acn/{NET}/node/*/alive", timeout=WAIT_S)
                if r.ok is not None}
        if seen:
            break
    assert seen == {keys.alive_key(NET, 3)}
    own = [r.ok.payload.to_bytes() for r in cam3.get(keys.capture_key(NET, 3) + "?target=1", timeout=WAIT_S)
           if r.ok is not None]
    other = list(cam3.get(keys.capture_key(NET, 4) + "?target=1", timeout=1.0))
    assert own == [b"judged"] and other == []
    queryable.undeclare()
    for t in tokens:
        t.undeclare()


def test_the_map_reads_everything_and_puts_nothing(pki, router, client):
    endpoint = router(acl=True)
    inbox = Inbox()
    reader = client(endpoint, tls_of(pki, "map"))
    sub = reader.declare_subscriber(f"acn/{NET}/**", inbox)
    cam4_inbox = Inbox()
    cam4 = client(endpoint, tls_of(pki, "cam-4"))
    cam4_sub = cam4.declare_subscriber(keys.camera_subscriptions(NET, "hb", CELL)[4], cam4_inbox)
    cam3 = publisher(client(endpoint, tls_of(pki, "cam-3")), keys.camera_key(NET, "hb", CELL, 3))
    assert wait_matching(cam3)
    fake = publisher(reader, keys.camera_key(NET, "hb", CELL, 5))
    fake.put(b"forged")
    cam3.put(b"own")
    assert inbox.wait_for(keys.camera_key(NET, "hb", CELL, 3))
    assert cam4_inbox.wait_for(keys.camera_key(NET, "hb", CELL, 3))
    # No later put of the map's to order against: give the forged one a second (loopback: < 1 ms).
    assert not cam4_inbox.wait_for(keys.camera_key(NET, "hb", CELL, 5), timeout=1.0)
    sub.undeclare()
    cam4_sub.undeclare()


# --- the command, as a process ------------------------------------------------------------


@pytest.mark.multiprocess
def test_acn_router_process_admits_only_the_networks_devices(pki, stranger_pki, client):
    port = free_tcp_port()
    endpoint = f"tls/127.0.0.1:{port}"
    proc = subprocess.Popen([sys.executable, "-m", "acn_mw", "router", "--listen", endpoint, "--certs", str(pki),
                             "--acl", str(pki / "acl.json")], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        assert wait_for_tcp(endpoint, 20.0)
        inbox = Inbox()
        cam4 = client(endpoint, tls_of(pki, "cam-4"))
        sub = cam4.declare_subscriber(keys.camera_subscriptions(NET, "tim", CELL)[4], inbox)
        cam3 = client(endpoint, tls_of(pki, "cam-3"))
        forged, own = (publisher(cam3, keys.camera_key(NET, "tim", CELL, k)) for k in (4, 3))
        assert wait_matching(own)
        forged.put(b"forged")
        own.put(b"own")
        assert inbox.wait_for(keys.camera_key(NET, "tim", CELL, 3))
        assert inbox.keys() == {keys.camera_key(NET, "tim", CELL, 3)}
        with pytest.raises(zenoh.ZError):
            client(endpoint, tls_of(stranger_pki, "cam-3", ca=pki))
        sub.undeclare()
    finally:
        proc.send_signal(signal.SIGTERM)
        out, err = proc.communicate(timeout=20)
    assert proc.returncode == 0, err.decode()
    assert b"mutual TLS" in out and b"access control" in out


def test_acn_router_refuses_bad_tls_flags_in_one_line(pki, tmp_path, capsys):
    cases = [
        (["--certs", str(pki), "--listen", "tcp/127.0.0.1:7447"], "every endpoint must be tls/"),
        (["--listen", "tls/127.0.0.1:7447"], "give --certs DIR"),
        (["--certs", str(tmp_path / "none")], "no such directory"),
        (["--tls-ca", str(pki / "ca.pem")], "go together"),
        (["--certs", str(pki), "--name", "router-site-b"], "no such file"),
        (["--certs", str(pki), "--acl", str(pki / "ca.pem")], "not JSON"),
    ]
    for flags, why in cases:
        assert main(["router", *flags]) == 2, flags
        err = capsys.readouterr().err
        assert why in err and err.count("\n") == 1, (flags, err)


def test_acn_router_prints_a_config_zenoh_accepts(pki, capsys):
    assert main(["router", "--certs", str(pki), "--acl", str(pki / "acl.json"), "--print-config"]) == 0
    text = capsys.readouterr().out
    conf = zenoh.Config.from_json5(text)
    assert conf.get_json("listen/endpoints") == '["tls/127.0.0.1:7447"]'
    assert '"enabled":true' in conf.get_json("access_control").replace(" ", "")


def test_the_example_in_deploy_secure_is_what_the_code_writes():
    folder = Path(__file__).resolve().parents[2] / "deploy" / "secure"
    acl = json.loads((folder / "acl.json").read_text())
    assert acl == network_acl("acn", range(9), range(9), world="world", readers=["map"], sites=["site-a"])
    router = zenoh.Config.from_json5((folder / "router.json5").read_text())
    assert json.loads(router.get_json("access_control"))["policies"] == acl["policies"]


def test_a_local_secure_network_runs_with_what_prepare_local_writes(tmp_path, client):
    from acn_mw.layer1_comm.zenoh_io.secure import prepare_local

    net = prepare_local(tmp_path / "certs", NET, range(2))
    ca = (tmp_path / "certs" / "ca.pem").read_bytes()
    assert prepare_local(tmp_path / "certs", NET, range(2)) == net  # run again: the same CA
    assert (tmp_path / "certs" / "ca.pem").read_bytes() == ca
    flags = net.router_flags()
    endpoint = f"tls/127.0.0.1:{free_tcp_port()}"
    acl = json.loads(Path(flags[flags.index("--acl") + 1]).read_text())
    router_session = zenoh.open(zenoh_config("router", listen=[endpoint], tls=net.tls(net.router),
                                             access_control=acl))
    try:
        inbox = Inbox()
        cam0 = client(endpoint, net.tls("cam-0"))
        sub = cam0.declare_subscriber(keys.perceiver_key(NET, 1), inbox)
        plant = publisher(client(endpoint, net.tls("world")), keys.perceiver_key(NET, 1))
        assert wait_matching(plant)
        plant.put(TIM(1, 0xFFFFFFFF, 0, 0, 0, 0, 0, 0, 0).encode())
        assert inbox.wait_for(keys.perceiver_key(NET, 1))
        sub.undeclare()
    finally:
        router_session.close()


# --- revoking a stolen device key ---------------------------------------------------------------


def test_revoking_a_device_takes_it_out_of_the_acl_and_keeps_it_out(pki, tmp_path, capsys):
    folder = tmp_path / "certs"
    shutil.copytree(pki, folder)
    assert main(["certs", "--revoke", "cam-3", "--out", str(folder)]) == 0
    acl = json.loads((folder / "acl.json").read_text())
    names = {n for s in acl["subjects"] for n in s["cert_common_names"]}
    assert "cam-3" not in names and "cam-4" in names
    assert not any(p["id"] == "cam-3" for p in acl["policies"]) and not any(r["id"].startswith("cam-3-")
                                                                           for r in acl["rules"])
    assert {s for p in acl["policies"] for s in p["subjects"]} <= {s["id"] for s in acl["subjects"]}
    assert not (folder / "cam-3.key").exists()
    (entry,) = json.loads((folder / "revoked.json").read_text())
    serial = x509.load_pem_x509_certificate((pki / "cam-3.pem").read_bytes()).serial_number
    assert entry == {"name": "cam-3", "serial": format(serial, "x")}
    assert main(["certs", "--revoke", "cam-9", "--out", str(folder)]) == 1
    assert main(["certs", "--revoke", "cam-3", "--workdir", str(tmp_path / "none")]) == 1
    err = capsys.readouterr().err
    assert "'cam-9'" in err and "no ca.pem" in err and "Traceback" not in err


def test_a_local_secure_network_keeps_a_revoked_camera_out(tmp_path):
    from acn_mw.layer1_comm.zenoh_io.secure import prepare_local, revoke

    prepare_local(tmp_path / "certs", NET, range(3))
    revoke(tmp_path / "certs", ["cam-1"])
    net = prepare_local(tmp_path / "certs", NET, range(3))  # acn up --secure again, same workdir
    acl = json.loads((net.folder / "acl.json").read_text())
    names = {n for s in acl["subjects"] for n in s["cert_common_names"]}
    assert "cam-1" not in names and {"cam-0", "cam-2", "world"} <= names


@pytest.mark.multiprocess
def test_a_stolen_certificate_revoked_is_refused_by_the_next_router(pki, tmp_path, client):
    """The thief keeps a copy of cam-3's key and certificate; after ``acn certs --revoke cam-3``
    the restarted router lets it connect (no revocation list in Zenoh's TLS) but tells it of no
    listener and delivers nothing it puts, while camera 4 still works."""
    folder, stolen = tmp_path / "certs", tmp_path / "stolen"
    shutil.copytree(pki, folder)
    stolen.mkdir()
    for suffix in (".pem", ".key"):
        shutil.copy(pki / f"cam-3{suffix}", stolen / f"cam-3{suffix}")
    assert main(["certs", "--revoke", "cam-3", "--out", str(folder)]) == 0
    endpoint = f"tls/127.0.0.1:{free_tcp_port()}"
    proc = subprocess.Popen([sys.executable, "-m", "acn_mw", "router", "--listen", endpoint, "--certs", str(folder),
                             "--name", "router-site-a", "--acl", str(folder / "acl.json")],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        assert wait_for_tcp(endpoint, 20.0)
        inbox = Inbox()
        cam4 = client(endpoint, tls_of(folder, "cam-4"))
        subs = [cam4.declare_subscriber(k, inbox) for k in keys.camera_subscriptions(NET, "tim", CELL)]
        thief = client(endpoint, tls_of(stolen, "cam-3", ca=folder))
        forged = publisher(thief, keys.camera_key(NET, "tim", CELL, 3))
        own = publisher(client(endpoint, tls_of(folder, "cam-4")), keys.camera_key(NET, "tim", CELL, 4))
        assert wait_matching(own)
        assert not forged.matching_status.matching  # the router told it of no listener
        forged.put(b"stolen")
        own.put(b"own")
        assert inbox.wait_for(keys.camera_key(NET, "tim", CELL, 4))
        assert not inbox.wait_for(keys.camera_key(NET, "tim", CELL, 3), timeout=1.0)
        for s in subs:
            s.undeclare()
    finally:
        proc.send_signal(signal.SIGTERM)
        out, err = proc.communicate(timeout=20)
    assert proc.returncode == 0, err.decode()
