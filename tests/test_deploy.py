"""deploy/: the systemd units pass ``systemd-analyze verify``, every unit's command line built from
its example environment file is one our commands accept, the router configuration is what
``acn router --print-config`` prints, and a site of linked routers with unchanged nodes works:
three routers on loopback, the nodes of a 2×2 grid split among them, every node hears the
other three."""

import configparser
import json
import shlex
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from acn_mw.commands import build_parser as acn_parser
from acn_mw.commands.node import build_parser as node_parser
from acn_mw.config.base import load_toml
from acn_mw.config.perceiver import PerceiverConfig
from acn_mw.layer1_comm.zenoh_io.session import free_tcp_port, wait_for_tcp

from .test_node import write_node

DEPLOY = Path(__file__).resolve().parents[1] / "deploy"
UNITS = DEPLOY / "systemd"
SITE = DEPLOY / "site"
PREFIX = "/opt/acn/bin/"
INSTANCES = {"acn-router.service": ("router.env", None), "acn-node@.service": ("cam3.env", "3"),
             "acn-actuator@.service": ("actuator3.env", "3"), "acn-perceiver@.service": ("perceiver3.env", "3"),
             "acn-map.service": ("map.env", None)}


def unit(name: str) -> configparser.ConfigParser:
    parser = configparser.ConfigParser(interpolation=None, strict=True)
    parser.optionxform = str
    parser.read(UNITS / name, encoding="utf-8")
    return parser


def environment(path: Path) -> dict[str, str]:
    """An EnvironmentFile: KEY=VALUE lines, a value in double quotes taken whole."""
    out = {}
    for line in path.read_text(encoding="utf-8").splitlines():
        if line.strip() and not line.lstrip().startswith("#"):
            key, _, value = line.partition("=")
            out[key.strip()] = value.strip().removeprefix('"').removesuffix('"')
    return out


def command_line(exec_start: str, env: dict[str, str], instance: str | None) -> list[str]:
    """ExecStart as systemd expands it: %i, ${VAR} as one word, $VAR split at whitespace."""
    words = []
    for word in shlex.split(exec_start.replace("%i", instance or "")):
        if word.startswith("$") and not word.startswith("${"):
            words += env[word[1:]].split()
        else:
            for key, value in env.items():
                word = word.replace("${" + key + "}", value)
            words.append(word)
    return words


def test_units_are_notify_services_that_restart_on_failure():
    for name in ("acn-router.service", "acn-node@.service", "acn-perceiver@.service"):
        service = unit(name)["Service"]
        assert service["Type"] == "notify" and service["Restart"] == "on-failure", name
    node = unit("acn-node@.service")
    assert node["Service"]["WatchdogSec"] == "10s"
    assert node["Service"]["EnvironmentFile"] == "/etc/acn/cam%i.env"
    assert "acn-router.service" in node["Unit"]["After"]
    for name in INSTANCES:
        assert unit(name)["Service"]["ExecStart"].startswith(PREFIX), name


def test_every_command_line_is_accepted_by_its_command():
    for name, (env_file, instance) in INSTANCES.items():
        env = environment(SITE / env_file)
        argv = command_line(unit(name)["Service"]["ExecStart"], env, instance)
        program, args = Path(argv[0]).name, argv[1:]
        parsed = node_parser().parse_args(args) if program == "acn-node" else acn_parser(args).parse_args(args)
        if program == "acn-node":
            assert parsed.id == 3 and parsed.config == "/etc/acn/cam3.toml" and parsed.metrics == "0.0.0.0:9473"
        elif args[0] == "perceiver":
            assert parsed.id == 3 and parsed.config == "/etc/acn/perceiver3.toml"
    for k in (3, 4, 5):  # one environment file per node of the machine, each its own metrics port
        assert environment(SITE / f"cam{k}.env")["ACN_NODE_ARGS"].startswith(f"--metrics 0.0.0.0:{9470 + k} ")
    assert load_toml(PerceiverConfig, SITE / "perceiver3.toml").metrics.listen == "0.0.0.0:9493"


def test_the_router_configuration_is_what_acn_router_prints():
    args = environment(SITE / "router.env")["ACN_ROUTER_ARGS"].split()
    printed = subprocess.run([sys.executable, "-m", "acn_mw", "router", *args, "--print-config"],
                             capture_output=True, text=True, timeout=60, check=True).stdout
    assert json.loads(printed) == json.loads((SITE / "router.json5").read_text())
    secure = environment(SITE / "router-secure.env")["ACN_ROUTER_ARGS"]
    assert "--certs /etc/acn/certs --name router-site-b" in secure and "tls/acn-a.example.org:7447" in secure


def _verify(directory: Path) -> subprocess.CompletedProcess:
    names = [n.replace("@.", "@3.") for n in INSTANCES]
    return subprocess.run(["systemd-analyze", "verify", *names], cwd=directory, capture_output=True, text=True,
                          timeout=120)


def test_units_pass_systemd_analyze_verify(tmp_path):
    if shutil.which("systemd-analyze") is None:
        pytest.skip("systemd-analyze is absent here (it comes with Debian's systemd package)")
    bin_dir = Path(sys.executable).parent
    if not (bin_dir / "acn").exists() or not (bin_dir / "acn-node").exists():
        pytest.skip(f"acn and acn-node are not installed beside {sys.executable}: verify checks the executables")
    for name in INSTANCES:  # the units as installed with the prefix of this environment
        text = (UNITS / name).read_text(encoding="utf-8").replace(PREFIX, f"{bin_dir}/")
        (tmp_path / name).write_text(text, encoding="utf-8")
    result = _verify(tmp_path)
    # verify exits 0 even for a setting it ignores: its output must be empty.
    assert result.returncode == 0 and result.stderr == "" and result.stdout == "", result.stderr
    # The check can fail: a misspelt setting in a copy is reported.
    node = tmp_path / "acn-node@.service"
    node.write_text(node.read_text().replace("WatchdogSec=10s", "WatchdogSec=ten"))
    assert "WatchdogSec" in _verify(tmp_path).stderr or "sec value" in _verify(tmp_path).stderr


@pytest.mark.multiprocess
def test_a_site_of_linked_routers_with_unchanged_nodes(tmp_path):
    """deploy/README.md's topology on loopback: router b connects to a, c to a and b; the nodes
    connect only to their own site's router, as on their machines."""
    ports = {site: free_tcp_port() for site in "abc"}
    links = {"a": [], "b": ["a"], "c": ["a", "b"]}
    procs = []
    try:
        for site in "abc":
            argv = [sys.executable, "-m", "acn_mw", "router", "--listen", f"tcp/127.0.0.1:{ports[site]}"]
            for other in links[site]:
                argv += ["--connect", f"tcp/127.0.0.1:{ports[other]}"]
            procs.append(subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
            assert wait_for_tcp(f"tcp/127.0.0.1:{ports[site]}", 30.0)
        nodes, lines = [], {k: [] for k in range(4)}
        for k, site in enumerate("aabc"):
            path = write_node(tmp_path, k, f"tcp/127.0.0.1:{ports[site]}")
            node = subprocess.Popen([sys.executable, "-m", "acn_mw.commands.node", "--id", str(k), "--config",
                                     str(path), "--stats", str(tmp_path / f"s{k}.json")],
                                    stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
            threading.Thread(target=lambda n=node, k=k: lines[k].extend(n.stdout), daemon=True).start()
            nodes.append(node)
        procs += nodes
        deadline = time.monotonic() + 90  # a loaded machine takes its time to start four processes
        while time.monotonic() < deadline and not all(any("started:" in x for x in list(v)) for v in lines.values()):
            time.sleep(0.2)
        time.sleep(6.0)  # two heartbeat periods after the last one started
        for node in nodes:
            node.send_signal(signal.SIGTERM)
        for k, node in enumerate(nodes):
            assert node.wait(30) == 0, "".join(lines[k])
    finally:
        for proc in procs:
            if proc.poll() is None:
                proc.terminate()
                proc.wait(10)
    for k in range(4):
        stats = json.loads((tmp_path / f"s{k}.json").read_text())
        assert stats["neighbours_seen"] == sorted({0, 1, 2, 3} - {k}), (k, "".join(lines[k]))
