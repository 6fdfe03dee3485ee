"""A component for sweep tests: a worker process that steps it dies when told to.

The run to kill is named by the environment variable COSIM_TEST_KILL_KP
(the kp value of that run), so the same plan can be rerun without it.
"""

import os

from fmus.examples import PDPositionController


class KillablePD(PDPositionController):
    """PD controller whose process exits at its first step when kp matches COSIM_TEST_KILL_KP.

    Ports
    -----
    Those of PDPositionController: x_ref, x, v (inputs), F (output), kp, kd, F_max.
    """

    def _do_step(self, t_ns, dt_ns):
        kill = os.environ.get("COSIM_TEST_KILL_KP")
        if kill is not None and float(kill) == self.p["kp"]:
            os._exit(3)
        super()._do_step(t_ns, dt_ns)
