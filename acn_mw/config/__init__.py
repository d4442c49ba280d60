"""Configuration: pydantic models for a node and a scenario, loaded from TOML.

The models are imported on first use: the node's config holds sections that ACFSync's
modules define on top of :mod:`acn_mw.config.base`, which must import without them.
"""

from importlib import import_module

_WHERE = {"ConfigError": "base", "load_toml": "base", "NodeConfig": "node", "ScenarioConfig": "scenario",
          "WorldConfig": "scenario", "parse_grid": "scenario"}

__all__ = sorted(_WHERE)


def __getattr__(name: str):
    if name not in _WHERE:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(import_module(f"acn_mw.config.{_WHERE[name]}"), name)
