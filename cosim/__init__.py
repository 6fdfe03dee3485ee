"""rehab-cosim: co-simulation workbench for rehabilitation-robot control.

Small factories for the common cases::

    import cosim
    scn = cosim.load_scenario("scenarios/msd-pd.toml")
    result = cosim.run(scn, "results/msd-pd")
"""

from .component import Component
from .errors import CosimError
from .ports import Causality, Port, PortType, inp, out, par

__all__ = ["Component", "CosimError", "Port", "Causality", "PortType", "inp", "out", "par", "load_scenario", "run"]


def load_scenario(path, overrides=None, variant=None):
    """Read and validate a scenario file (see :mod:`cosim.scenario.config`)."""
    from .scenario.config import load_scenario as _load

    return _load(path, overrides, variant)


def run(scenario, out_dir=None, **kwargs):
    """Run a scenario (see :func:`cosim.scenario.runner.run_scenario`)."""
    from .scenario.runner import run_scenario

    return run_scenario(scenario, out_dir, **kwargs)
