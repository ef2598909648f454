"""Rigid-body dynamics from Pinocchio, loaded from the same MJCF MuJoCo simulates.

M(q), C(q, qd), g(q) of eq 55, with the reflected rotor inertia J_m r^2 of every motor added
to the joint armature -- MuJoCo adds it to M through the actuator gear, so both engines hold
the same mass matrix. Also B of eq 55 from the motors and the joints, the tool frame's pose,
Jacobian J(q) and J_dot q_dot (eq 60), and a model made wrong on purpose (a payload at the tool,
scaled link masses) to show robustness against the true plant.

A process keeps the Pinocchio models it built, per MJCF text (``functools.lru_cache``): a
study's worker building the same robot run after run parses it once; each RigidBodyDynamics
gets its own copy (``pinocchio.Model``'s copy: its gravity and armature are set on it).
"""

from __future__ import annotations

import functools
import os
import tempfile
import xml.etree.ElementTree as ElementTree
from typing import Any

import numpy as np

from robot_control.errors import ConfigError
from robot_control.model import RobotDescription

TOOL_BODY = 'tool'


def edited_mjcf(mjcf: str, payload_error: float = 0.0, mass_scale: float = 1.0) -> str:
    """The MJCF with every link's mass and inertia scaled by ``mass_scale`` and the tool
    body's mass changed by ``payload_error`` [kg] (a point mass at the tool): the model of a
    controller that is wrong on purpose. The true plant keeps the MJCF as it is."""
    if payload_error == 0.0 and mass_scale == 1.0:
        return mjcf
    root = ElementTree.fromstring(mjcf)
    tool = None
    for body in root.iter('body'):
        inertial = body.find('inertial')
        if body.get('name') == TOOL_BODY:
            tool = inertial
        elif inertial is not None:
            inertial.set('mass', repr(float(inertial.get('mass', '0')) * mass_scale))
            for key in ('diaginertia', 'fullinertia'):
                if inertial.get(key):
                    values = [float(v) * mass_scale for v in inertial.get(key, '').split()]
                    inertial.set(key, ' '.join(repr(v) for v in values))
    if payload_error != 0.0:
        if tool is None:
            raise ConfigError(f'model.payload_error: the robot has no {TOOL_BODY!r} body with '
                              'an inertial to carry a payload')
        mass = float(tool.get('mass', '0')) + payload_error
        if mass < 0.0:
            raise ConfigError(f'model.payload_error={payload_error:g} kg leaves the tool a '
                              f'negative mass ({mass:g} kg)')
        tool.set('mass', repr(mass))
    return ElementTree.tostring(root, encoding='unicode')


def _import_pinocchio():
    try:
        import pinocchio
    except ImportError as error:  # pragma: no cover - pin is an install requirement
        raise ImportError('robot_control.dynamics needs Pinocchio: pip install pin') from error
    return pinocchio


MODEL_CACHE_SIZE = 32  # MJCF texts whose Pinocchio model a process keeps


@functools.lru_cache(maxsize=MODEL_CACHE_SIZE)
def _built(mjcf: str) -> Any:
    """Pinocchio's model of an MJCF text (parsed from a temporary file, once per text; never
    handed out: RigidBodyDynamics copies it)."""
    pin = _import_pinocchio()
    with tempfile.NamedTemporaryFile('w', suffix='.xml', delete=False) as handle:
        handle.write(mjcf)
        path = handle.name
    try:
        return pin.buildModelFromMJCF(path)
    finally:
        os.unlink(path)


def model_cache_info() -> Any:
    """Hits and misses of the Pinocchio model cache."""
    return _built.cache_info()


class RigidBodyDynamics:
    """Pinocchio model of a robot description; joint order = robot.measured/joint order."""

    def __init__(self, robot: RobotDescription, payload_error: float = 0.0,
                 mass_scale: float = 1.0, frame: str | None = None) -> None:
        """Load ``robot``'s MJCF, made wrong on purpose by ``payload_error`` / ``mass_scale``
        (see edited_mjcf); ``frame`` is the task frame (default: the F/T site if any)."""
        pin = _import_pinocchio()
        self._pin = pin
        self.robot = robot
        self.model = pin.Model(_built(edited_mjcf(robot.mjcf, payload_error, mass_scale)))
        self.model.gravity.linear = np.asarray(robot.gravity, dtype=float)
        armature = self.model.armature.copy()
        for joint, inertia in robot.reflected_rotor_inertia.items():
            armature[self.velocity_index(joint)] += inertia
        self.model.armature = armature
        self.data = self.model.createData()
        self.frame_name = frame or (robot.ft_frame if robot.has_ft_sensor else None)
        self.frame_id = (int(self.model.getFrameId(self.frame_name))
                         if self.frame_name is not None else -1)
        if self.frame_name is not None and self.frame_id >= len(self.model.frames):
            raise ConfigError(f'no frame {self.frame_name!r} in the model of {robot.name!r}')
        self.rigid = [self.velocity_index(j) for j in robot.joint_names] == \
            list(range(self.nv))  # q of eq 55 is the link joints (no flexible joint)
        self.damping = self._damping_matrix() if self.rigid else None

    def _damping_matrix(self) -> np.ndarray:
        """B of eq 55: diag(r^2 (B_m + K_b K_m / R)) from the motors, plus each joint's own
        viscous damping (the MJCF ``damping``, B_l), which the plant has too."""
        robot = self.robot
        diagonal = [m.gear_ratio**2 * m.reduced_damping + robot.joint_damping.get(j, 0.0)
                    for m, j in zip(robot.motors, robot.joint_names)]
        return np.diag(diagonal)

    def velocity_index(self, joint: str) -> int:
        """Index of ``joint`` in v (and in M's rows)."""
        if not self.model.existJointName(joint):
            raise KeyError(f'no joint {joint!r} in the Pinocchio model')
        return int(self.model.joints[self.model.getJointId(joint)].idx_v)

    @property
    def nv(self) -> int:
        """Number of velocity coordinates."""
        return int(self.model.nv)

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """M(q), symmetric, armature included."""
        M = self._pin.crba(self.model, self.data, np.asarray(q, dtype=float))
        return np.triu(M) + np.triu(M, 1).T

    def coriolis_matrix(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """C(q, qd) from Christoffel symbols (so that M_dot - 2C is skew)."""
        return self._pin.computeCoriolisMatrix(self.model, self.data, np.asarray(q, float),
                                               np.asarray(qd, float)).copy()

    def gravity(self, q: np.ndarray) -> np.ndarray:
        """g(q): the torque that holds the robot still."""
        return self._pin.computeGeneralizedGravity(self.model, self.data,
                                                   np.asarray(q, float)).copy()

    def inverse_dynamics(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
        """M qdd + C qd + g (RNEA)."""
        return self._pin.rnea(self.model, self.data, np.asarray(q, float), np.asarray(qd, float),
                              np.asarray(qdd, float)).copy()

    # -- the task frame (eqs 60-62) -------------------------------------------------------
    def _need_frame(self) -> int:
        if self.frame_id < 0:
            raise ConfigError(f'robot {self.robot.name!r} has no tool frame for task space')
        return self.frame_id

    def frame_pose(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(position, rotation matrix) of the task frame in the world."""
        frame = self._need_frame()
        pin = self._pin
        pin.framesForwardKinematics(self.model, self.data, np.asarray(q, float))
        placement = self.data.oMf[frame]
        return placement.translation.copy(), placement.rotation.copy()

    def joint_limits(self) -> dict[str, tuple[float, float]]:
        """{joint: (lower, upper)} of the joints the MJCF limits (its ``range``)."""
        model, limits = self.model, {}
        for name in self.robot.joint_names:
            index = int(model.joints[model.getJointId(name)].idx_q)
            low, high = float(model.lowerPositionLimit[index]), \
                float(model.upperPositionLimit[index])
            if -1e10 < low < high < 1e10:
                limits[name] = (low, high)
        return limits

    def reach(self) -> tuple[np.ndarray, float]:
        """(centre, radius) of a ball holding every pose the task frame can take: the first
        joint's origin, and the sum of the distances along the chain from it through each
        joint's origin to the frame (at q = 0; a revolute chain's lengths do not change)."""
        frame = self._need_frame()
        pin = self._pin
        pin.framesForwardKinematics(self.model, self.data, pin.neutral(self.model))
        points = [self.data.oMi[i].translation.copy() for i in range(1, self.model.njoints)]
        points.append(self.data.oMf[frame].translation.copy())
        return points[0], float(sum(np.linalg.norm(b - a) for a, b in zip(points, points[1:])))

    def frame_jacobian(self, q: np.ndarray) -> np.ndarray:
        """J(q), 6 x n: (linear; angular) velocity of the task frame, world axes."""
        frame = self._need_frame()
        pin = self._pin
        return pin.computeFrameJacobian(self.model, self.data, np.asarray(q, float), frame,
                                        pin.ReferenceFrame.LOCAL_WORLD_ALIGNED).copy()

    def frame_bias_acceleration(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """J_dot q_dot, 6: the task frame's classical acceleration at q_ddot = 0 (eq 60)."""
        frame = self._need_frame()
        pin = self._pin
        q, qd = np.asarray(q, float), np.asarray(qd, float)
        pin.forwardKinematics(self.model, self.data, q, qd, np.zeros_like(qd))
        acceleration = pin.getFrameClassicalAcceleration(
            self.model, self.data, frame, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        return np.concatenate([acceleration.linear, acceleration.angular])

    def frame_kinematics(self, q: np.ndarray, qd: np.ndarray
                         ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(position, rotation, J, J_dot q_dot) of the task frame from one kinematics pass:
        what frame_pose, frame_jacobian and frame_bias_acceleration give, per tick cheaper."""
        frame = self._need_frame()
        pin, model, data = self._pin, self.model, self.data
        pin.forwardKinematics(model, data, q, qd, np.zeros_like(qd))
        pin.computeJointJacobians(model, data)
        placement = pin.updateFramePlacement(model, data, frame)
        world = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        jacobian = pin.getFrameJacobian(model, data, frame, world)
        acceleration = pin.getFrameClassicalAcceleration(model, data, frame, world)
        return (placement.translation.copy(), placement.rotation.copy(), jacobian,
                np.concatenate([acceleration.linear, acceleration.angular]))

    def rotation_log(self, rotation: np.ndarray) -> np.ndarray:
        """The rotation vector of ``rotation`` (SO(3) logarithm)."""
        return self._pin.log3(np.asarray(rotation, float)).copy()

    def rotation_exp(self, vector: np.ndarray) -> np.ndarray:
        """The rotation of a rotation vector (SO(3) exponential)."""
        return self._pin.exp3(np.asarray(vector, float)).copy()
