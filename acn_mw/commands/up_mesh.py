"""``acn up --routers K``: the live network over a mesh of K linked Zenoh routers, as K sites run it.

DESIGN.md §2: several machines run one router per site, connected to each other; nodes are
unchanged. Here the sites are strips of the area across x: camera k belongs to site
⌊K·x_k/A⌋ by the x of its center of movement, and its config connects it to that site's router
only. Router 0 listens where ``--router`` says (the world and ``--map`` connect to it); router
i > 0 listens on a free loopback port and connects to every router before it. Everything
between sites — heartbeats and TIMs of the cameras on either side of a border, the perceivers'
requests and the capture judgements of the world — crosses the routers' links by Zenoh's own
routing (subscriptions, liveliness tokens and queryables propagate between routers); there is
no relay of ours.
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from pathlib import Path

from acn_mw.config.base import to_toml
from acn_mw.config.grid import grid_centers, node_config
from acn_mw.config.node import ZenohSection
from acn_mw.config.scenario import ScenarioConfig
from acn_mw.layer1_comm.zenoh_io.session import free_tcp_port, wait_for_tcp

MAX_ROUTERS = 16


def sites(scenario: ScenarioConfig, routers: int) -> list[int]:
    """The site (router index) of every camera, by the x of its center of movement."""
    centers = grid_centers(scenario.grid, scenario.area_m)
    return [min(routers - 1, int(routers * x / scenario.area_m)) for x, _ in centers]


def endpoints(first: str, routers: int) -> list[str]:
    """Router 0 at ``first``, the others on free loopback ports."""
    return [first] + [f"tcp/127.0.0.1:{free_tcp_port()}" for _ in range(routers - 1)]


def router_argv(python: str, k: int, listen: list[str]) -> list[str]:
    """``acn router`` of site ``k``: listens on its endpoint, connects to the routers before it."""
    connect = [arg for endpoint in listen[:k] for arg in ("--connect", endpoint)]
    return [python, "-m", "acn_mw", "router", "--listen", listen[k], *connect]


def write_site_configs(scenario: ScenarioConfig, workdir: Path, network: str, listen: list[str],
                       actuator_addresses: list[str]) -> list[int]:
    """Point every camera's ``[zenoh] connect`` at its site's router (``write_grid`` wrote them all
    for router 0); returns the cameras' sites."""
    site = sites(scenario, len(listen))
    for k, s in enumerate(site):
        if s == 0:
            continue
        cfg = node_config(scenario, k, network, ZenohSection(connect=[listen[s]]), actuator_addresses[k])
        header = f"acn_mw: {scenario.grid}x{scenario.grid} grid on a {scenario.area_m:g} m square\ncamera {k}, site {s}"
        (workdir / f"cam{k}.toml").write_text(to_toml(cfg.model_dump(mode="json"), header), encoding="utf-8")
    if len(listen) > 1:
        for s, endpoint in enumerate(listen):
            print(f"acn up: site {s}: router {endpoint}, cameras {[k for k, at in enumerate(site) if at == s]}",
                  file=sys.stderr)
    return site


def start_more_routers(listen: list[str], start: Callable[[str, list[str], Path], object], python: str,
                       workdir: Path, timeout_s: float = 15.0) -> tuple[list, object | None]:
    """Start routers 1 … K−1 with ``start(name, argv, log_path)`` (router 0 is up); returns them,
    and the one that did not come up (or None)."""
    started = []
    for k in range(1, len(listen)):
        router = start(f"router {k}", router_argv(python, k, listen), workdir / f"router{k}.log")
        started.append(router)
        if not wait_for_tcp(listen[k], timeout_s) or not router.alive():
            return started, router
    return started, None
