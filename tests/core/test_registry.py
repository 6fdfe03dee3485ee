"""The component registry: entry points and register(), and nothing of the product in the framework."""

from __future__ import annotations

import pytest

from cosim import registry
from cosim.errors import ScenarioError
from cosim.registry import known_components, register, resolve_class


@pytest.fixture
def clean_registry(monkeypatch):
    monkeypatch.setattr(registry, "_REGISTERED", {})


def test_entry_points_are_the_known_components(clean_registry):
    from importlib.metadata import entry_points

    assert known_components() == {ep.name: ep.value for ep in entry_points(group="cosim.components")}


def test_an_unknown_name_lists_the_known_ones(clean_registry):
    with pytest.raises(ScenarioError, match=r"unknown component 'hybridd'; known: .*\bhybrid\b.*\bsupervisor\b"):
        resolve_class("hybridd", what="scenario x.toml: components.c.type")


def test_register_a_class_and_a_target_string(clean_registry):
    from fmus.examples import Gain, Integrator

    register("my_gain", Gain)
    register("my_integrator", "fmus.examples:Integrator")
    assert resolve_class("my_gain") is Gain
    assert resolve_class("my_integrator") is Integrator
    assert known_components()["my_gain"] == "fmus.examples:Gain"


def test_register_replaces_an_entry_point_of_the_same_name(clean_registry):
    from fmus.examples import Gain

    register("integrator", Gain)
    assert resolve_class("integrator") is Gain
    assert known_components()["integrator"] == "fmus.examples:Gain"


def test_a_registered_target_that_is_no_component_is_refused(clean_registry):
    register("not_a_component", "pathlib:Path")
    with pytest.raises(ScenarioError, match="'not_a_component' is not a cosim Component class"):
        resolve_class("not_a_component")
