"""A foreign FMI 3.0 co-simulation FMU written directly with pythonfmu3.

y' = k u with u held over the step, like foreign_integrator2, with units.
"""

from pythonfmu3 import Fmi3Causality, Fmi3Slave, Fmi3Variability, Float64
from pythonfmu3.default_experiment import DefaultExperiment

# pythonfmu drops a reference to this module's globals on every instantiation
# (a loader bug); keep enough references for the tests' many instances.
_GLOBALS_KEEPALIVE = [globals()] * 100_000


class foreign_integrator3(Fmi3Slave):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.default_experiment = DefaultExperiment(start_time=0.0, stop_time=1.0, step_size=0.001)
        self.time = 0.0
        self.u = 0.0
        self.y = 0.0
        self.k = 1.0
        self.y0 = 0.0
        self.register_variable(Float64("time", causality=Fmi3Causality.independent, variability=Fmi3Variability.continuous))
        self.register_variable(Float64("u", causality=Fmi3Causality.input, variability=Fmi3Variability.continuous, start=0.0))
        self.register_variable(Float64("y", causality=Fmi3Causality.output, variability=Fmi3Variability.continuous))
        self.register_variable(Float64("k", causality=Fmi3Causality.parameter, variability=Fmi3Variability.fixed, start=1.0))
        self.register_variable(Float64("y0", causality=Fmi3Causality.parameter, variability=Fmi3Variability.fixed, start=0.0))

    def exit_initialization_mode(self):
        self.y = self.y0

    def do_step(self, current_time, step_size):
        self.y = self.y + self.k * self.u * step_size
        self.time = current_time + step_size
        return True
