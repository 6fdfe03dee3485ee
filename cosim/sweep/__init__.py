"""Parameter sweeps: a plan of runs, executors (local processes, Dask), a results table.

A sweep is a list of runs of one scenario, each with a set of dotted-key
overrides. Plans come from ``--set key=v1,v2`` options (a grid) or from the
scenario's ``[sweep]`` table::

    [sweep]
    kind = "grid"                   # grid | list | random
    [sweep.parameters]
    "components.pd.parameters.kp" = [100.0, 200.0, 400.0]
    "scenario.seed" = [1, 2]

    # kind = "list":   runs = [{ "components.pd.parameters.kp" = 100.0 }, ...]
    # kind = "random": n = 20, seed = 3, and [sweep.parameters] key = [low, high]

Each run writes its own folder ``run-NNNN`` (results.csv, manifest.json with
the overrides) as soon as it ends, so a sweep that is interrupted or whose
worker dies loses no finished run; running the same sweep again skips every
run whose manifest says completed with the same overrides.
"""

from .plan import plan_from_scenario, plan_grid
from .runner import SweepResult, run_sweep

__all__ = ["plan_grid", "plan_from_scenario", "run_sweep", "SweepResult"]
