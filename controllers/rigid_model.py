"""Controller-side rigid-body model of the robot, built with Pinocchio.

The same URDF that builds the Exudyn plant (``fmus/robots/*.urdf``) builds
this model, so the controllers' M(q), C(q, qd), G(q) and ankle Jacobians are
those of the plant unless a mismatch is introduced on purpose.

:class:`PinocchioRobotModel` implements the ``RobotModel`` protocol of
:mod:`controllers.twolink` (``mass_matrix``, ``coriolis``, ``gravity``,
``ankle_position``, ``ankle_jacobian``, ``ankle_jacobian_dot``), so either
model plugs into the model-based controllers.

No file I/O here: pass an already-parsed ``pinocchio.Model`` or the URDF
*text* (the shell in ``fmus/`` reads the file).

Model variants
--------------
* robot alone: ``PinocchioRobotModel(urdf_text)``;
* robot plus human segments rigidly strapped to the links (what a
  controller that compensates the leg's weight assumes):
  ``model.with_segments([SegmentInertia("thigh", 7.5, 0.169, 0.12), ...])``;
* model mismatch: ``model.perturbed(mass_scale=1.1, com_scale=0.95,
  inertia_scale=1.2, links=("calf",))`` scales the inertial parameters of
  the named links (all links when ``links`` is None); ``perturbed_random(rng,
  relative=0.1)`` draws independent factors uniformly in
  ``[1 - relative, 1 + relative]`` for each link's mass, COM distance and
  inertia. Both return a new model; the original is unchanged. Joint
  geometry (link lengths) is never perturbed, so the kinematics stays exact.

Frames and signs follow ``docs/conventions.md`` (y up; hip about +z, knee
about -z), which the URDF encodes; gravity acts along -y of the hip frame.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np
import pinocchio as pin

from .errors import ControllerParameterError

__all__ = ["SegmentInertia", "PinocchioRobotModel", "RigidModelError"]


class RigidModelError(ControllerParameterError):
    """The Pinocchio model cannot be built or a parameter is invalid."""


@dataclass(frozen=True)
class SegmentInertia:
    """A body rigidly attached to a robot link (a human segment).

    Parameters
    ----------
    link : str
        Robot link (URDF body) it is strapped to.
    mass : float
        Mass [kg].
    com_distance : float
        Distance of its centre of mass from the link's joint along the link
        axis (-y of the link frame) [m].
    inertia : float
        Moment of inertia about its centre of mass, about z [kg.m2].
    """

    link: str
    mass: float
    com_distance: float
    inertia: float

    def __post_init__(self) -> None:
        if not self.mass > 0.0:
            raise RigidModelError(f"SegmentInertia {self.link}: mass = {self.mass!r} kg must be positive")
        if not self.inertia > 0.0:
            raise RigidModelError(f"SegmentInertia {self.link}: inertia = {self.inertia!r} kg.m2 must be positive")


class PinocchioRobotModel:
    """M, C, G and ankle kinematics of a planar robot from its URDF.

    Parameters
    ----------
    model : pinocchio.Model or str
        A parsed Pinocchio model, or URDF text.
    ankle_frames : sequence of str
        Frame names of the ankle(s); the task-space vector stacks their
        (x, y) positions in the hip frame [m]. Default ``("ankle",)``.
    gravity : float
        Gravitational acceleration [m/s2], acting along -y.
    """

    def __init__(self, model: "pin.Model | str", ankle_frames: Sequence[str] = ("ankle",), gravity: float = 9.81):
        if isinstance(model, str):
            try:
                model = pin.buildModelFromXML(model)
            except Exception as exc:  # pinocchio raises plain RuntimeError/ValueError
                raise RigidModelError(f"PinocchioRobotModel: cannot parse the URDF text ({exc})") from exc
        else:
            model = pin.Model(model)  # own copy: perturbations never touch the caller's model
        if not gravity >= 0.0:
            raise RigidModelError(f"PinocchioRobotModel: gravity = {gravity!r} m/s2 must be >= 0")
        model.gravity.linear = np.array([0.0, -gravity, 0.0])
        self.model = model
        self.data = model.createData()
        self.gravity_acceleration = float(gravity)
        self.ankle_frames = tuple(ankle_frames)
        self._frame_ids = []
        for name in self.ankle_frames:
            if not model.existFrame(name):
                known = ", ".join(f.name for f in model.frames)
                raise RigidModelError(f"PinocchioRobotModel: no frame {name!r} (known frames: {known})")
            self._frame_ids.append(model.getFrameId(name))
        self.nq = model.nq

    # ---------------------------------------------------------------- dynamics
    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """Joint-space inertia matrix M(q) [kg.m2], shape (n, n) (CRBA)."""
        m = pin.crba(self.model, self.data, np.asarray(q, dtype=float))
        return np.triu(m) + np.triu(m, 1).T

    def coriolis(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """Coriolis/centrifugal matrix C(q, qd) [kg.m2/s]; dM/dt - 2C is skew-symmetric."""
        return pin.computeCoriolisMatrix(self.model, self.data, np.asarray(q, float), np.asarray(qd, float)).copy()

    def gravity(self, q: np.ndarray) -> np.ndarray:
        """Gravity torque G(q) [N.m] (the torque that holds the robot still)."""
        return pin.computeGeneralizedGravity(self.model, self.data, np.asarray(q, float)).copy()

    def forward_dynamics(self, q: np.ndarray, qd: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """Joint accelerations qdd [rad/s2] under joint torques tau [N.m] (ABA)."""
        return pin.aba(self.model, self.data, np.asarray(q, float), np.asarray(qd, float), np.asarray(tau, float)).copy()

    def inverse_dynamics(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
        """Joint torques tau [N.m] = M qdd + C qd + G (RNEA)."""
        return pin.rnea(self.model, self.data, np.asarray(q, float), np.asarray(qd, float), np.asarray(qdd, float)).copy()

    # -------------------------------------------------------------- kinematics
    def ankle_position(self, q: np.ndarray) -> np.ndarray:
        """Ankle position(s) in H [m], shape (2 k,) for k ankle frames."""
        pin.framesForwardKinematics(self.model, self.data, np.asarray(q, float))
        return np.concatenate([self.data.oMf[f].translation[:2] for f in self._frame_ids])

    def ankle_jacobian(self, q: np.ndarray) -> np.ndarray:
        """Ankle Jacobian d(ankle)/dq [m/rad], shape (2 k, n)."""
        q = np.asarray(q, float)
        pin.computeJointJacobians(self.model, self.data, q)
        pin.updateFramePlacements(self.model, self.data)
        return np.vstack(
            [pin.getFrameJacobian(self.model, self.data, f, pin.LOCAL_WORLD_ALIGNED)[:2] for f in self._frame_ids]
        )

    def ankle_jacobian_dot(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """Time derivative of the ankle Jacobian [m/(rad.s)], shape (2 k, n)."""
        pin.computeJointJacobiansTimeVariation(self.model, self.data, np.asarray(q, float), np.asarray(qd, float))
        pin.updateFramePlacements(self.model, self.data)
        return np.vstack(
            [
                pin.getFrameJacobianTimeVariation(self.model, self.data, f, pin.LOCAL_WORLD_ALIGNED)[:2]
                for f in self._frame_ids
            ]
        )

    # ------------------------------------------------------------ model variants
    def _joint_of_link(self, link: str) -> int:
        for f in self.model.frames:
            if f.name == link and f.type == pin.FrameType.BODY:
                return f.parentJoint
        known = ", ".join(f.name for f in self.model.frames if f.type == pin.FrameType.BODY)
        raise RigidModelError(f"PinocchioRobotModel: no link {link!r} (known links: {known})")

    def _copy_with(self, model: "pin.Model") -> "PinocchioRobotModel":
        return PinocchioRobotModel(model, self.ankle_frames, self.gravity_acceleration)

    def with_segments(self, segments: Sequence[SegmentInertia]) -> "PinocchioRobotModel":
        """A new model with bodies (human segments) rigidly added to robot links."""
        model = pin.Model(self.model)
        for s in segments:
            j = self._joint_of_link(s.link)
            extra = pin.Inertia(s.mass, np.array([0.0, -s.com_distance, 0.0]), np.eye(3) * s.inertia)
            model.inertias[j] = model.inertias[j] + extra
        return self._copy_with(model)

    def perturbed(
        self,
        mass_scale: float = 1.0,
        com_scale: float = 1.0,
        inertia_scale: float = 1.0,
        links: Sequence[str] | None = None,
    ) -> "PinocchioRobotModel":
        """A new model with scaled inertial parameters (model mismatch).

        Parameters
        ----------
        mass_scale : float
            Factor on each link's mass [1].
        com_scale : float
            Factor on each link's COM position in its joint frame [1].
        inertia_scale : float
            Factor on each link's rotational inertia about its COM [1].
        links : sequence of str or None
            Links to perturb; all moving links when None.
        """
        for name, v in (("mass_scale", mass_scale), ("com_scale", com_scale), ("inertia_scale", inertia_scale)):
            if not v > 0.0:
                raise RigidModelError(f"PinocchioRobotModel.perturbed: {name} = {v!r} must be positive")
        model = pin.Model(self.model)
        joints = range(1, model.njoints) if links is None else [self._joint_of_link(n) for n in links]
        for j in joints:
            y = model.inertias[j]
            model.inertias[j] = pin.Inertia(y.mass * mass_scale, y.lever * com_scale, y.inertia * inertia_scale)
        return self._copy_with(model)

    def perturbed_random(self, rng: np.random.Generator, relative: float = 0.1) -> "PinocchioRobotModel":
        """A new model whose links' mass, COM and inertia are each scaled by U(1 - relative, 1 + relative).

        Parameters
        ----------
        rng : numpy.random.Generator
            Source of the factors (seed it for a reproducible test).
        relative : float
            Half-width of the uniform factor range [1], in [0, 1).
        """
        if not 0.0 <= relative < 1.0:
            raise RigidModelError(f"PinocchioRobotModel.perturbed_random: relative = {relative!r} must be in [0, 1)")
        model = pin.Model(self.model)
        for j in range(1, model.njoints):
            f = rng.uniform(1.0 - relative, 1.0 + relative, size=3)
            y = model.inertias[j]
            model.inertias[j] = pin.Inertia(y.mass * f[0], y.lever * f[1], y.inertia * f[2])
        return self._copy_with(model)
