"""A foreign FMI 2.0 co-simulation FMU written directly with pythonfmu.

It is not built through our exporter, so it has no units and no
dependencies information: the importer must cope with what such a tool
writes. y' = k u with u held over the step; fail_at / nan_at make it return
an error or a NaN output from that time on (for error-handling tests).
"""

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real
from pythonfmu.default_experiment import DefaultExperiment

# pythonfmu drops a reference to this module's globals on every instantiation
# (a loader bug); keep enough references for the tests' many instances.
_GLOBALS_KEEPALIVE = [globals()] * 100_000


class foreign_integrator2(Fmi2Slave):
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=1.0, step_size=0.001)

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.u = 0.0
        self.y = 0.0
        self.k = 1.0
        self.y0 = 0.0
        self.fail_at = 1e9
        self.nan_at = 1e9
        self.register_variable(Real("u", causality=Fmi2Causality.input, variability=Fmi2Variability.continuous))
        self.register_variable(Real("y", causality=Fmi2Causality.output, variability=Fmi2Variability.continuous))
        for p in ("k", "y0", "fail_at", "nan_at"):
            self.register_variable(Real(p, causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed))

    def exit_initialization_mode(self):
        self.y = self.y0

    def do_step(self, current_time, step_size):
        if current_time >= self.fail_at:
            return False
        self.y = self.y + self.k * self.u * step_size
        if current_time >= self.nan_at:
            self.y = float("nan")
        return True
