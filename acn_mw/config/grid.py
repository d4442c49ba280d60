"""The thesis's n×n deployment (§6.2.1, Fig. 6.2) and the configs it implies.

Camera (i, j) has its center of movement at ((i+½)·A/n, (j+½)·A/n) and id j·n + i (row-major
from 0, DESIGN.md §7); its actuation radius is A/(2n); a perceiver sits at every center of
movement with sensing radius ``sensing_factor``·a_r.

A network run with mutual TLS gives each device its own ``[zenoh]`` (its certificate):
``write_grid(…, zenoh_of=…)`` asks for the section of each device by its certificate name —
``cam-<id>`` for the cameras, ``world`` for the plant (DESIGN.md §12).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from acn_mw.config.base import to_toml
from acn_mw.config.faults import Fault
from acn_mw.config.node import (
    ActuationSection,
    ActuatorSection,
    FaultSection,
    NetworkSection,
    NodeConfig,
    PerceiverRef,
    ZenohSection,
)
from acn_mw.config.scenario import ActuatorBinding, ScenarioConfig, WorldConfig, WorldSection

ACTUATOR_BASE_PORT = 7600


def grid_centers(n: int, area_m: float) -> np.ndarray:
    """Centers of movement, shape (n², 2), row ``k`` for camera id ``k``."""
    step = area_m / n
    j, i = np.divmod(np.arange(n * n), n)
    return np.column_stack(((i + 0.5) * step, (j + 0.5) * step))


def perceivers_near(scenario: ScenarioConfig, center: tuple[float, float]) -> list[PerceiverRef]:
    """Perceivers whose sensing disc meets the camera's potential actuation range.

    Without ENRA that range is the actuation disc; with it, the center of movement may move
    up to n_d·a_r (Alg. 7), so the reach grows to (1 + n_d)·a_r.
    """
    a_r = scenario.actuation_radius_m
    sensing = scenario.sensing_factor * a_r
    reach = a_r * (1 + scenario.enra.node_distance) if scenario.enra.enabled else a_r
    centers = grid_centers(scenario.grid, scenario.area_m)
    dist = np.hypot(centers[:, 0] - center[0], centers[:, 1] - center[1])
    return [
        PerceiverRef(id=int(k), position=(float(centers[k, 0]), float(centers[k, 1])), sensing_radius_m=sensing,
                     localization_error_m=scenario.loc_error_m)
        for k in np.flatnonzero(dist < sensing + reach)  # in one pass: 1,024 cameras ask it of 1,024 centers
    ]


def node_config(
    scenario: ScenarioConfig,
    camera_id: int,
    network: str = "acn",
    zenoh: ZenohSection | None = None,
    actuator_address: str | None = None,
    link_faults: Sequence[Fault] = (),
) -> NodeConfig:
    """The config of camera ``camera_id`` in ``scenario``'s grid (``link_faults``: the delay,
    loss and partition faults of a fault schedule, which its Layer 1 plays)."""
    a_r = scenario.actuation_radius_m
    cx, cy = grid_centers(scenario.grid, scenario.area_m)[camera_id]
    reach = scenario.transmission_factor * a_r
    return NodeConfig(
        id=camera_id,
        network=network,
        coordination="nocoord" if scenario.policy == "nocoord" else "drofacn",
        zenoh=zenoh or ZenohSection(),
        actuation=ActuationSection(
            kind="ptz" if scenario.policy == "ptz" else "mobile",
            center=(float(cx), float(cy)),
            actuation_radius_m=a_r,
            v_max_m_s=scenario.camera_speed_m_s,
            acceleration_m_s2=scenario.camera_acceleration_m_s2,
            pan_rate_deg_s=scenario.pan_rate_deg_s,
        ),
        camera=scenario.camera,
        quality=scenario.quality,
        timers=scenario.timers,
        mapping=scenario.mapping,
        drofacn=scenario.drofacn,
        network_reach=NetworkSection(transmission_range_m=reach, cell_size_m=reach),
        enra=scenario.enra,
        actuator=ActuatorSection(
            driver="sim", address=actuator_address or f"127.0.0.1:{ACTUATOR_BASE_PORT + camera_id}"
        ),
        faults=FaultSection(
            loss_c2c=scenario.loss_c2c,
            loss_perceiver=scenario.loss_perceiver,
            seed=(scenario.seed * 1_000_003 + camera_id) % 2**63,
            link=list(link_faults),
        ),
        perceivers=perceivers_near(scenario, (float(cx), float(cy))),
    )


def world_config(
    scenario: ScenarioConfig,
    network: str = "acn",
    zenoh: ZenohSection | None = None,
    actuator_addresses: list[str] | None = None,
    report: str | None = None,
) -> WorldConfig:
    addresses = actuator_addresses or [f"127.0.0.1:{ACTUATOR_BASE_PORT + k}" for k in range(scenario.cameras)]
    return WorldConfig(
        world=WorldSection(
            network=network,
            zenoh=zenoh or ZenohSection(),
            actuators=[ActuatorBinding(camera_id=k, address=a) for k, a in enumerate(addresses)],
            report=report,
        ),
        scenario=scenario,
    )


def write_grid(
    scenario: ScenarioConfig,
    out_dir: str | Path,
    network: str = "acn",
    zenoh: ZenohSection | None = None,
    actuator_addresses: list[str] | None = None,
    *,
    zenoh_of: Callable[[str], ZenohSection] | None = None,
    link_faults: Sequence[Fault] = (),
) -> list[Path]:
    """Write ``cam0.toml … cam{n²−1}.toml`` and ``world.toml``; returns the paths written.

    ``zenoh_of(name)``: each device's own ``[zenoh]`` (``cam-<id>``, ``world``) instead of
    ``zenoh`` for all; ``link_faults``: given to every camera."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    n = scenario.grid
    written = []
    header = f"acn_mw: {n}x{n} grid on a {scenario.area_m:g} m square (acn config grid {n}x{n})"
    for k in range(scenario.cameras):
        address = actuator_addresses[k] if actuator_addresses else None
        cfg = node_config(scenario, k, network, zenoh_of(f"cam-{k}") if zenoh_of else zenoh, address, link_faults)
        path = out / f"cam{k}.toml"
        path.write_text(to_toml(cfg.model_dump(mode="json"), f"{header}\ncamera {k}"), encoding="utf-8")
        written.append(path)
    world = world_config(scenario, network, zenoh_of("world") if zenoh_of else zenoh, actuator_addresses)
    path = out / "world.toml"
    path.write_text(to_toml(world.model_dump(mode="json"), f"{header}\nthe simulated plant"), encoding="utf-8")
    written.append(path)
    return written

