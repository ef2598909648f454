"""Nominal linear models a controller designs against, derived from the robot description.

Chapter 3 works at the motor shaft: J theta_m'' + B theta_m' = u - d (eq 16) with
J = J_m + J_l / r^2, B = B_m + K_b K_m / R + B_l / r^2, u = K_m V / R, d = +tau_l / r
(errata 4-5). J_l comes from Pinocchio's M(q0) (which already holds J_m r^2). The flexible
joint (eqs 39-50) is written on the link side: theta_m is the motor angle divided by r, its
inertia J_m r^2 and damping r^2 (B_m + K_b K_m / R), and u the link-side torque r K_m V / R.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from robot_control.dynamics import RigidBodyDynamics
from robot_control.model import RobotDescription


@dataclass(frozen=True)
class ReducedJointModel:
    """Eq 16 for one joint, motor-shaft units."""

    inertia: float  # J [kg.m^2]
    damping: float  # B [N.m.s/rad]
    gear_ratio: float  # r
    torque_per_volt: float  # K_m / R [N.m/V]

    def volts(self, motor_torque: np.ndarray | float) -> np.ndarray | float:
        """V = R u / K_m."""
        return motor_torque / self.torque_per_volt


def reduced_joint_models(robot: RobotDescription, q0: np.ndarray | None = None
                         ) -> list[ReducedJointModel]:
    """One eq-16 model per motor at configuration ``q0`` (zeros by default).

    On a flexible joint the load is lumped rigidly (the slow, low-frequency view).
    """
    dynamics = RigidBodyDynamics(robot)
    q = np.zeros(dynamics.nv) if q0 is None else np.asarray(q0, float)
    mass = dynamics.mass_matrix(q)
    models = []
    for motor, joint, motor_joint in zip(robot.motors, robot.joint_names,
                                         robot.motor_joint_names):
        r = motor.gear_ratio
        indices = {dynamics.velocity_index(joint), dynamics.velocity_index(motor_joint)}
        link_side_inertia = sum(mass[i, i] for i in indices)
        link_side_damping = sum((robot.joint_damping or {}).get(name, 0.0)
                                for name in {joint, motor_joint})
        models.append(ReducedJointModel(
            inertia=link_side_inertia / r**2,
            damping=motor.reduced_damping + link_side_damping / r**2,
            gear_ratio=r, torque_per_volt=motor.torque_per_volt()))
    return models


@dataclass(frozen=True)
class FlexibleJointModel:
    """Eqs 39-40 (errata 11) on the link side."""

    load_inertia: float  # J_l
    load_damping: float  # B_l
    motor_inertia: float  # J_m r^2
    motor_damping: float  # r^2 (B_m + K_b K_m / R)
    stiffness: float  # k [N.m/rad]
    gear_ratio: float
    torque_per_volt: float  # link-side torque per volt: r K_m / R

    def volts(self, torque: np.ndarray | float) -> np.ndarray | float:
        """Voltage giving link-side motor torque ``torque``."""
        return torque / self.torque_per_volt

    @property
    def arguments(self) -> tuple[float, float, float, float, float]:
        """(J_l, B_l, J_m, B_m, k) in the order of robot_control.analysis."""
        return (self.load_inertia, self.load_damping, self.motor_inertia, self.motor_damping,
                self.stiffness)


def flexible_joint_model(robot: RobotDescription) -> FlexibleJointModel:
    """The flexible joint of a robot with one motor and one link encoder."""
    if robot.spring_stiffness <= 0.0 or robot.n_joints != 1:
        raise ValueError(f'robot {robot.name!r} has no flexible joint')
    dynamics = RigidBodyDynamics(robot)
    mass = dynamics.mass_matrix(np.zeros(dynamics.nv))
    link, rotor = robot.joint_names[0], robot.motor_joint_names[0]
    motor = robot.motors[0]
    r = motor.gear_ratio
    damping = robot.joint_damping or {}
    return FlexibleJointModel(
        load_inertia=mass[dynamics.velocity_index(link)][dynamics.velocity_index(link)],
        load_damping=damping.get(link, 0.0),
        motor_inertia=mass[dynamics.velocity_index(rotor)][dynamics.velocity_index(rotor)],
        motor_damping=r**2 * motor.reduced_damping + damping.get(rotor, 0.0),
        stiffness=robot.spring_stiffness, gear_ratio=r,
        torque_per_volt=r * motor.torque_per_volt())
