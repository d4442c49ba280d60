"""Configuration: pydantic models for a node and a scenario, loaded from TOML."""

from acn_mw.config.base import ConfigError, load_toml
from acn_mw.config.node import NodeConfig
from acn_mw.config.scenario import ScenarioConfig, WorldConfig, parse_grid

__all__ = ["ConfigError", "NodeConfig", "ScenarioConfig", "WorldConfig", "load_toml", "parse_grid"]
