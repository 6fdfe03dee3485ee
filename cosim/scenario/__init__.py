"""Scenario files, runner, recorder, stimuli (and verdicts, in the validation layer)."""

from .config import Scenario, load_scenario, parse_scenario
from .runner import RunResult, build_system, run_scenario

__all__ = ["Scenario", "load_scenario", "parse_scenario", "run_scenario", "build_system", "RunResult"]
