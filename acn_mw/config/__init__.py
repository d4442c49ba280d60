"""Configuration: pydantic models, one per concern, loaded from TOML — the ground floor.

Nothing here imports a layer of the camera: every other package may import ``acn_mw.config``.
"""

from acn_mw.config.base import ConfigError, load_toml
from acn_mw.config.node import NodeConfig
from acn_mw.config.scenario import ScenarioConfig, WorldConfig, parse_grid

__all__ = ["ConfigError", "NodeConfig", "ScenarioConfig", "WorldConfig", "load_toml", "parse_grid"]
