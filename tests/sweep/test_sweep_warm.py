"""Worker warm-up imports the modules of the swept scenario's components, found through the registry."""

from __future__ import annotations

import os
from pathlib import Path

from cosim.sweep.runner import LocalExecutor, component_modules, warm

SCENARIOS = Path(__file__).resolve().parents[2] / "scenarios"


def test_component_modules_of_a_scenario():
    assert component_modules(SCENARIOS / "msd-pd.toml") == ("fmus.examples",)


def test_component_modules_follow_names_and_module_class_specs():
    mods = component_modules(SCENARIOS / "yang2024-obstacle.toml", variant="htda")
    assert mods == ("fmus.plant.components", "fmus.human_leg", "fmus.assistance.tdmaccs", "fmus.sensing",
                    "fmus.interaction.htda", "fmus.interaction.gate", "fmus.assistance.hybrid",
                    "fmus.assistance.supervisor", "fmus.probes")


def test_warm_imports_the_modules_and_skips_what_does_not_import():
    assert warm(("json", "no_such_module_anywhere")) == os.getpid()


def _loaded(name: str) -> bool:
    import sys

    return name in sys.modules


def test_local_workers_warm_up_on_a_scenario():
    with LocalExecutor(workers=1) as ex:
        assert ex._pool.submit(_loaded, "fmus.examples").result() is False
        ex.warm_up(SCENARIOS / "msd-pd.toml")
        assert ex._pool.submit(_loaded, "fmus.examples").result() is True
