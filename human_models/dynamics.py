"""Rigid-body dynamics of the human leg alone: a two-link pendulum hanging from a fixed hip.

Coordinates q = (q_hip, q_knee) of docs/conventions.md; absolute segment
angles from the downward vertical theta1 = q_hip, theta2 = q_hip - q_knee.
In absolute angles (standard double pendulum, m1 c1 / m2 the thigh COM and
shank+foot):

    M_abs = [[I1 + m1 c1^2 + m2 L1^2, m2 L1 c2 cos(t1 - t2)],
             [m2 L1 c2 cos(t1 - t2),  I2 + m2 c2^2]]
    h     = m2 L1 c2 sin(t1 - t2) (theta2'^2, -theta1'^2)
    g     = g ((m1 c1 + m2 L1) sin t1, m2 c2 sin t2)

and with theta = T q, T = [[1, 0], [1, -1]], the joint-space equations are
T^T M_abs T q'' + T^T (h + g) = tau (T^T maps the joint torques exactly:
virtual power tau_hip q_hip' + tau_knee q_knee'). Used for the neural
controller's internal model (feedforward) and for testing the leg without
the robot.
"""

from __future__ import annotations

import math

from .anthropometry import GRAVITY, LegSegments

__all__ = ["LegDynamics", "simulate_unassisted"]


class LegDynamics:
    """Two-link leg dynamics from :class:`LegSegments`.

    Parameters
    ----------
    segments : LegSegments
    gravity : float
        [m/s2]
    """

    def __init__(self, segments: LegSegments, gravity: float = GRAVITY) -> None:
        th, sh = segments.thigh, segments.shank_foot
        self.l1 = th.length
        self.m2 = sh.mass
        self.c2 = sh.com
        self.j1 = th.inertia + th.mass * th.com**2 + sh.mass * th.length**2
        self.j2 = sh.inertia + sh.mass * sh.com**2
        self.k = sh.mass * th.length * sh.com
        self.g1 = (th.mass * th.com + sh.mass * th.length) * gravity
        self.g2 = sh.mass * sh.com * gravity

    def terms(self, q_hip: float, q_knee: float, qd_hip: float, qd_knee: float):
        """Joint-space mass matrix (m00, m01, m11) [kg.m2] and bias torques (b0, b1) [N.m]."""
        t1, t2 = q_hip, q_hip - q_knee
        w1, w2 = qd_hip, qd_hip - qd_knee
        c = self.k * math.cos(q_knee)  # cos(t1 - t2)
        s = self.k * math.sin(q_knee)
        a00, a01, a11 = self.j1, c, self.j2
        h0, h1 = s * w2 * w2, -s * w1 * w1
        g0, g1 = self.g1 * math.sin(t1), self.g2 * math.sin(t2)
        # T^T M T with T = [[1, 0], [1, -1]]
        m00 = a00 + 2 * a01 + a11
        m01 = -(a01 + a11)
        m11 = a11
        b0 = h0 + g0 + h1 + g1
        b1 = -(h1 + g1)
        return m00, m01, m11, b0, b1

    def inverse(self, q_hip, q_knee, qd_hip, qd_knee, qdd_hip, qdd_knee) -> tuple[float, float]:
        """Joint torques [N.m] that produce the given accelerations [rad/s2]."""
        m00, m01, m11, b0, b1 = self.terms(q_hip, q_knee, qd_hip, qd_knee)
        return m00 * qdd_hip + m01 * qdd_knee + b0, m01 * qdd_hip + m11 * qdd_knee + b1

    def forward(self, q_hip, q_knee, qd_hip, qd_knee, tau_hip, tau_knee) -> tuple[float, float]:
        """Joint accelerations [rad/s2] under joint torques [N.m]."""
        m00, m01, m11, b0, b1 = self.terms(q_hip, q_knee, qd_hip, qd_knee)
        r0, r1 = tau_hip - b0, tau_knee - b1
        det = m00 * m11 - m01 * m01
        return (m11 * r0 - m01 * r1) / det, (m00 * r1 - m01 * r0) / det

    def energy(self, q_hip, q_knee, qd_hip, qd_knee) -> float:
        """Kinetic plus potential energy [J] (zero potential with the leg hanging straight)."""
        m00, m01, m11, _, _ = self.terms(q_hip, q_knee, qd_hip, qd_knee)
        kin = 0.5 * (m00 * qd_hip**2 + 2 * m01 * qd_hip * qd_knee + m11 * qd_knee**2)
        pot = self.g1 * (1 - math.cos(q_hip)) + self.g2 * (1 - math.cos(q_hip - q_knee))
        return kin + pot


def simulate_unassisted(model, duration: float, q0=(0.0, 0.0), qd0=(0.0, 0.0), substeps: int = 4, motion=None):
    """Run a leg model on its own segments (no robot): a two-link pendulum from a fixed hip.

    Parameters
    ----------
    model : HumanLegModel
        Stepped at its ``p.dt``; its segments give the pendulum.
    duration : float
        [s]
    q0, qd0 : pair of float
        Initial angles [rad] and velocities [rad/s].
    substeps : int
        RK4 substeps of the pendulum per model step [1].
    motion : callable, optional
        ``motion(t) -> (q_hip, q_knee, qd_hip, qd_knee)`` imposes the joint
        motion kinematically (passive-stretch tests) instead of integrating.

    Returns
    -------
    dict of numpy arrays
        ``t`` [s], ``q`` (n, 2) [rad], ``qd`` (n, 2) [rad/s], ``q_int`` (n, 2) [rad],
        ``tau`` (n, 2) [N.m], ``activations`` (n, 7) [1]; row k is the state at t[k].
    """
    import numpy as np

    dyn = LegDynamics(model.segments)
    dt = model.p.dt
    steps = int(round(duration / dt))
    h = dt / substeps
    x = [q0[0], q0[1], qd0[0], qd0[1]]
    t0 = model.time
    if motion is not None:
        x = list(motion(t0))
    model.reset(t0, x[0], x[1], x[2], x[3])
    out_t = np.empty(steps + 1)
    out_q = np.empty((steps + 1, 2))
    out_qd = np.empty((steps + 1, 2))
    out_qi = np.empty((steps + 1, 2))
    out_tau = np.empty((steps + 1, 2))
    out_a = np.empty((steps + 1, model.n))

    def record(k):
        out_t[k] = model.time
        out_q[k] = x[0], x[1]
        out_qd[k] = x[2], x[3]
        out_qi[k] = model.intended[0], model.intended[1]
        out_tau[k] = model.tau_hip, model.tau_knee
        out_a[k] = model.activations

    record(0)

    def f(y, th, tk):
        a0, a1 = dyn.forward(y[0], y[1], y[2], y[3], th, tk)
        return (y[2], y[3], a0, a1)

    for k in range(1, steps + 1):
        th, tk = model.tau_hip, model.tau_knee
        model.step(x[0], x[1], x[2], x[3])
        if motion is not None:
            x = list(motion(model.time))
        else:
            for _ in range(substeps):  # classic RK4 with the torque held over the step
                k1 = f(x, th, tk)
                k2 = f([x[i] + 0.5 * h * k1[i] for i in range(4)], th, tk)
                k3 = f([x[i] + 0.5 * h * k2[i] for i in range(4)], th, tk)
                k4 = f([x[i] + h * k3[i] for i in range(4)], th, tk)
                x = [x[i] + h / 6.0 * (k1[i] + 2 * k2[i] + 2 * k3[i] + k4[i]) for i in range(4)]
        record(k)
    return {"t": out_t, "q": out_q, "qd": out_qd, "q_int": out_qi, "tau": out_tau, "activations": out_a}
