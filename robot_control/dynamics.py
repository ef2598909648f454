"""Rigid-body dynamics from Pinocchio, loaded from the same MJCF MuJoCo simulates.

M(q), C(q, qd), g(q) of eq 55, with the reflected rotor inertia J_m r^2 of every motor added
to the joint armature -- MuJoCo adds it to M through the actuator gear, so both engines hold
the same mass matrix.
"""

from __future__ import annotations

import os
import tempfile

import numpy as np

from robot_control.model import RobotDescription


def _import_pinocchio():
    try:
        import pinocchio
    except ImportError as error:  # pragma: no cover - pin is an install requirement
        raise ImportError('robot_control.dynamics needs Pinocchio: pip install pin') from error
    return pinocchio


class RigidBodyDynamics:
    """Pinocchio model of a robot description; joint order = robot.measured/joint order."""

    def __init__(self, robot: RobotDescription) -> None:
        pin = _import_pinocchio()
        self._pin = pin
        with tempfile.NamedTemporaryFile('w', suffix='.xml', delete=False) as handle:
            handle.write(robot.mjcf)
            path = handle.name
        try:
            self.model = pin.buildModelFromMJCF(path)
        finally:
            os.unlink(path)
        self.model.gravity.linear = np.asarray(robot.gravity, dtype=float)
        armature = self.model.armature.copy()
        for joint, inertia in robot.reflected_rotor_inertia.items():
            armature[self.velocity_index(joint)] += inertia
        self.model.armature = armature
        self.data = self.model.createData()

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
