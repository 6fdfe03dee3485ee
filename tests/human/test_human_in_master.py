"""The HumanLeg component in a closed loop under the co-simulation master.

The plant is a test-only component: the leg's own two-link pendulum
(:class:`human_models.dynamics.LegDynamics`) with RK4 substeps, standing in
for the robot plant's human segments.
"""

import numpy as np
from numpy.testing import assert_allclose

from cosim.component import Component
from cosim.master import Master, System
from cosim.ports import inp, out, par
from fmus.human_leg import HumanLeg
from human_models.anthropometry import leg_segments
from human_models.dynamics import LegDynamics


class _LegPendulum(Component):
    """Two-link leg pendulum for the test.

    Ports
    -----
    tau_hip, tau_knee : input [N.m]
    q_hip, q_knee : output [rad]
    qd_hip, qd_knee : output [rad/s]
    height : parameter [m]
    mass : parameter [kg]
    """

    PORTS = (
        inp("tau_hip", "N.m", 0.0, "hip torque"),
        inp("tau_knee", "N.m", 0.0, "knee torque"),
        out("q_hip", "rad", 0.0, "hip angle"),
        out("q_knee", "rad", 0.0, "knee angle"),
        out("qd_hip", "rad/s", 0.0, "hip velocity"),
        out("qd_knee", "rad/s", 0.0, "knee velocity"),
        par("height", "m", 1.75, "body height"),
        par("mass", "kg", 70.0, "body mass"),
    )
    PERIOD_NS = 1_250_000

    def _initialize(self, start_ns):
        self.dyn = LegDynamics(leg_segments(self.p["height"], self.p["mass"]))
        self.x = np.zeros(4)
        self.y[:] = list(self.x)

    def _do_step(self, t_ns, dt_ns):
        th, tk = self.u
        h = dt_ns * 1e-9 / 4

        def f(y):
            a = self.dyn.forward(y[0], y[1], y[2], y[3], th, tk)
            return np.array([y[2], y[3], a[0], a[1]])

        x = self.x
        for _ in range(4):
            k1 = f(x)
            k2 = f(x + 0.5 * h * k1)
            k3 = f(x + 0.5 * h * k2)
            k4 = f(x + h * k3)
            x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        self.x = x
        self.y[:] = [float(v) for v in x]


def test_leg_walks_in_closed_loop_under_the_master():
    system = System("human_closed_loop")
    system.add(HumanLeg(name="human"))
    system.add(_LegPendulum(name="plant"))
    for joint in ("hip", "knee"):
        system.connect(f"plant.q_{joint}", f"human.q_{joint}")
        system.connect(f"plant.qd_{joint}", f"human.qd_{joint}")
        system.connect(f"human.tau_{joint}", f"plant.tau_{joint}")
    signals = ["plant.q_hip", "plant.q_knee", "human.q_int_hip", "human.q_int_knee"]
    master = Master(system, record=signals)
    master.run(4_000_000_000)
    master.terminate()
    t = np.array([r[0] for r in master.rows]) * 1e-9
    v = np.array([r[1] for r in master.rows])
    steady = t > 2.0
    rms = np.degrees(np.sqrt(np.mean((v[steady, 0:2] - v[steady, 2:4]) ** 2, axis=0)))
    assert np.all(rms < 4.0), rms  # the stated bound of the core test
    assert_allclose(np.degrees(np.ptp(v[steady, 1])), 55.0, atol=10.0)  # the knee swings through the gait
