"""The scenario flags' ``--set KEY=VALUE`` (acn_mw.config.flags.apply_set), as acn sim and acn up parse it."""

import argparse

import pytest

from acn_mw.config.base import ConfigError
from acn_mw.config.flags import add_scenario_arguments, apply_set, scenario_from_args
from acn_mw.config.scenario import ScenarioConfig


def parse(*argv: str) -> ScenarioConfig:
    parser = argparse.ArgumentParser()
    add_scenario_arguments(parser, ScenarioConfig())
    return scenario_from_args(parser.parse_args(list(argv)), ScenarioConfig())


def test_set_reaches_a_nested_key_with_a_json_value_or_a_string():
    scenario = parse("--set", "timers.scheduler_s=0.25", "--set", "drofacn.profile=thesis")
    assert scenario.timers.scheduler_s == 0.25
    assert scenario.drofacn.profile == "thesis"


@pytest.mark.parametrize("item, named", [("nosuch.x=1", "'nosuch' is not a section"),
                                         ("timers.scheduler_s", "expected KEY=VALUE")])
def test_a_bad_set_names_itself(item, named):
    with pytest.raises(ConfigError) as err:
        parse("--set", item)
    assert named in str(err.value)


def test_create_makes_the_missing_sections_of_a_partial_scenario():
    data = {"grid": 10}
    apply_set(data, "drofacn.profile=thesis", create=True)
    assert data == {"grid": 10, "drofacn": {"profile": "thesis"}}
    with pytest.raises(ConfigError):
        apply_set({"grid": 10}, "grid.x=1", create=True)  # a value is not a section
