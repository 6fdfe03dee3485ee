"""Small components with closed-form behaviour, for the first scenarios and tests.

They are also the model for writing a component: declare ``PORTS``, the
period and the feedthrough on the class, build the core in ``_initialize``
and advance it in ``_do_step``; read inputs and write outputs by name
(``self.u[self.U.F]``, ``self.y[self.Y.x] = ...``), and declare joint-wise ports as groups
(:class:`JointPD`: ``u[U.q]`` is the list ``[q_hip, q_knee]``), never by
position.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import expm

from cosim.component import Component
from cosim.ports import inp, inp_group, out, out_group, par

__all__ = ["MassSpringDamper", "PDPositionController", "Gain", "Integrator", "Minimum", "JointPD"]


class MassSpringDamper(Component):
    """A mass on a spring and damper, driven by a force.

    m x'' + c x' + k x = F, integrated exactly over each step with the force
    held (zero-order hold of the input: the matrix exponential of the
    augmented system), so the component is exact at any period.

    Ports
    -----
    F : input [N]
        Applied force.
    x : output [m]
        Position.
    v : output [m/s]
        Velocity.
    mass : parameter [kg]
    stiffness : parameter [N/m]
    damping : parameter [N.s/m]
    x0 : parameter [m]
        Initial position.
    v0 : parameter [m/s]
        Initial velocity.
    """

    PORTS = (
        inp("F", "N", 0.0, "applied force"),
        out("x", "m", 0.0, "position"),
        out("v", "m/s", 0.0, "velocity"),
        par("mass", "kg", 1.0, "moving mass", min=1e-9),
        par("stiffness", "N/m", 100.0, "spring stiffness", min=0.0),
        par("damping", "N.s/m", 2.0, "viscous damping", min=0.0),
        par("x0", "m", 0.0, "initial position"),
        par("v0", "m/s", 0.0, "initial velocity"),
    )
    PERIOD_NS = 1_250_000
    CAN_SAVE_STATE = True

    def _initialize(self, start_ns: int) -> None:
        self._x = np.array([self.p["x0"], self.p["v0"]], dtype=float)
        self._dt_cache: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        y, Y = self.y, self.Y
        y[Y.x], y[Y.v] = float(self._x[0]), float(self._x[1])

    def _discrete(self, dt_ns: int) -> tuple[np.ndarray, np.ndarray]:
        m, k, c = self.p["mass"], self.p["stiffness"], self.p["damping"]
        aug = np.zeros((3, 3))
        aug[0, 1] = 1.0
        aug[1, 0], aug[1, 1], aug[1, 2] = -k / m, -c / m, 1.0 / m
        e = expm(aug * (dt_ns * 1e-9))
        return e[:2, :2].copy(), e[:2, 2].copy()

    def _do_step(self, t_ns: int, dt_ns: int) -> None:
        ab = self._dt_cache.get(dt_ns)
        if ab is None:
            ab = self._dt_cache[dt_ns] = self._discrete(dt_ns)
        a, b = ab
        x = self._x
        f = self.u[self.U.F]
        x0 = a[0, 0] * x[0] + a[0, 1] * x[1] + b[0] * f
        x1 = a[1, 0] * x[0] + a[1, 1] * x[1] + b[1] * f
        x[0], x[1] = x0, x1
        y, Y = self.y, self.Y
        y[Y.x], y[Y.v] = float(x0), float(x1)

    def _get_state(self):
        return self._x.copy()

    def _set_state(self, s) -> None:
        self._x[:] = s


class PDPositionController(Component):
    """PD position control with a saturated force, F = kp (x_ref - x) - kd v.

    Ports
    -----
    x_ref : input [m]
        Position set point.
    x : input [m]
        Measured position.
    v : input [m/s]
        Measured velocity.
    F : output [N]
        Commanded force, clamped to +-F_max.
    kp : parameter [N/m]
    kd : parameter [N.s/m]
    F_max : parameter [N]
    """

    PORTS = (
        inp("x_ref", "m", 0.0, "position set point"),
        inp("x", "m", 0.0, "measured position"),
        inp("v", "m/s", 0.0, "measured velocity"),
        out("F", "N", 0.0, "commanded force"),
        par("kp", "N/m", 200.0, "proportional gain", min=0.0),
        par("kd", "N.s/m", 20.0, "derivative gain", min=0.0),
        par("F_max", "N", 100.0, "force limit", min=0.0),
    )
    PERIOD_NS = 12_500_000
    FEEDTHROUGH = {"F": ("x_ref", "x", "v")}
    CAN_SAVE_STATE = True

    def _compute(self) -> None:
        u, U = self.u, self.U
        f = self.p["kp"] * (u[U.x_ref] - u[U.x]) - self.p["kd"] * u[U.v]
        fmax = self.p["F_max"]
        self.y[self.Y.F] = max(-fmax, min(fmax, f))

    def _initialize(self, start_ns: int) -> None:
        self._compute()

    def _do_step(self, t_ns: int, dt_ns: int) -> None:
        self._compute()


class Gain(Component):
    """y = k u, with direct feedthrough (for master tests and benchmarks).

    Ports
    -----
    u : input [1]
    y : output [1]
    k : parameter [1]
    """

    PORTS = (
        inp("u", "1", 0.0, "input signal"),
        out("y", "1", 0.0, "k times the input"),
        par("k", "1", 1.0, "gain"),
    )
    FEEDTHROUGH = {"y": ("u",)}
    CAN_SAVE_STATE = True

    def _initialize(self, start_ns: int) -> None:
        self.y[self.Y.y] = self.p["k"] * self.u[self.U.u]

    def _do_step(self, t_ns: int, dt_ns: int) -> None:
        self.y[self.Y.y] = self.p["k"] * self.u[self.U.u]


class Integrator(Component):
    """x' = k u with u held over the step (exact for ZOH input), y = x.

    Ports
    -----
    u : input [1]
    y : output [1]
        The integral, no feedthrough.
    k : parameter [1/s]
    y0 : parameter [1]
    """

    PORTS = (
        inp("u", "1", 0.0, "rate input"),
        out("y", "1", 0.0, "integral"),
        par("k", "1/s", 1.0, "integration gain"),
        par("y0", "1", 0.0, "initial value"),
    )
    CAN_SAVE_STATE = True

    def _initialize(self, start_ns: int) -> None:
        self.y[self.Y.y] = float(self.p["y0"])

    def _do_step(self, t_ns: int, dt_ns: int) -> None:
        y, i = self.y, self.Y.y
        y[i] = y[i] + self.p["k"] * self.u[self.U.u] * (dt_ns * 1e-9)


class Minimum(Component):
    """y = min(a, b), with direct feedthrough (e.g. TD-MACCS eq. 18, r0 = min over the legs).

    Ports
    -----
    a : input [1]
    b : input [1]
    y : output [1]
        The smaller of the two.
    """

    PORTS = (
        inp("a", "1", 1.0, "first value"),
        inp("b", "1", 1.0, "second value"),
        out("y", "1", 1.0, "min(a, b)"),
    )
    FEEDTHROUGH = {"y": ("a", "b")}
    CAN_SAVE_STATE = True

    def _initialize(self, start_ns: int) -> None:
        u, U = self.u, self.U
        self.y[self.Y.y] = min(u[U.a], u[U.b])

    def _do_step(self, t_ns: int, dt_ns: int) -> None:
        u, U = self.u, self.U
        self.y[self.Y.y] = min(u[U.a], u[U.b])


class JointPD(Component):
    """Joint-wise PD control of a hip/knee leg, tau = kp (q_ref - q) - kd qd.

    The worked example of port groups: each group expands to one scalar port
    per joint (``q`` -> ``q_hip``, ``q_knee``, the FMI variable names), the
    code reads and writes whole groups (``u[U.q]``, ``y[Y.tau] = ...``),
    and the feedthrough names groups.

    Ports
    -----
    q_ref_hip, q_ref_knee : input [rad]
        Reference joint angles (group ``q_ref``).
    q_hip, q_knee : input [rad]
        Measured joint angles (group ``q``).
    qd_hip, qd_knee : input [rad/s]
        Measured joint velocities (group ``qd``).
    tau_hip, tau_knee : output [N.m]
        Joint torque commands (group ``tau``), clamped to +-tau_max.
    kp : parameter [N.m/rad]
    kd : parameter [N.m.s/rad]
    tau_max : parameter [N.m]
    """

    JOINTS = ("hip", "knee")
    PORTS = (
        *inp_group("q_ref", JOINTS, "rad", 0.0, "reference joint angle"),
        *inp_group("q", JOINTS, "rad", 0.0, "measured joint angle"),
        *inp_group("qd", JOINTS, "rad/s", 0.0, "measured joint velocity"),
        *out_group("tau", JOINTS, "N.m", 0.0, "joint torque command"),
        par("kp", "N.m/rad", 50.0, "stiffness", min=0.0),
        par("kd", "N.m.s/rad", 2.0, "damping", min=0.0),
        par("tau_max", "N.m", 40.0, "torque limit", min=0.0),
    )
    FEEDTHROUGH = {"tau": ("q_ref", "q", "qd")}
    CAN_SAVE_STATE = True

    def _compute(self) -> None:
        u, U = self.u, self.U
        kp, kd, lim = self.p["kp"], self.p["kd"], self.p["tau_max"]
        self.y[self.Y.tau] = [max(-lim, min(lim, kp * (r - q) - kd * v)) for r, q, v in zip(u[U.q_ref], u[U.q], u[U.qd])]

    def _initialize(self, start_ns: int) -> None:
        self._compute()

    def _do_step(self, t_ns: int, dt_ns: int) -> None:
        self._compute()
