"""Pure data about the robot that both sides share: motors and the robot description.

Nothing here imports MuJoCo: controllers see only this (DESIGN.md, Layers).
"""

from __future__ import annotations

import json
from functools import cached_property
from dataclasses import asdict, dataclass, field
from typing import Any, Mapping

import numpy as np


@dataclass(frozen=True)
class MotorParams:
    """One joint's motor and drive, SI units; angles and speeds on the motor side."""

    resistance: float  # R [ohm]
    inductance: float  # L [H]
    torque_constant: float  # K_m [N.m/A]
    back_emf_constant: float  # K_b [V.s/rad]
    rotor_inertia: float  # J_m [kg.m^2]
    viscous_friction: float  # B_m [N.m.s/rad] at the motor shaft
    gear_ratio: float  # r: motor angle = r * joint angle
    voltage_limit: float  # V_max [V]
    current_limit: float = 0.0  # drive limit [A]; 0 = none
    coulomb_friction: float = 0.0  # tau_C at the motor shaft [N.m]

    @property
    def reduced_inertia(self) -> float:
        """J of eq 16 at the motor shaft (no load lumped in)."""
        return self.rotor_inertia

    @property
    def reduced_damping(self) -> float:
        """B of eq 16: B_m + K_b K_m / R (errata 4)."""
        electrical = self.back_emf_constant * self.torque_constant / self.resistance
        return self.viscous_friction + electrical

    def torque_per_volt(self) -> float:
        """u = (K_m / R) V: the reduced model's input gain (eq 15-16)."""
        return self.torque_constant / self.resistance

    def no_load_speed(self, voltage: float) -> float:
        """Steady motor speed under constant V with no load: (K_m / R) V / B (eq 15 at s -> 0)."""
        return self.torque_per_volt() * voltage / self.reduced_damping

    def stall_current(self, voltage: float) -> float:
        """Current at zero speed: V / R."""
        return voltage / self.resistance

    def stall_torque(self, voltage: float) -> float:
        """Motor torque at zero speed: K_m V / R."""
        return self.torque_constant * self.stall_current(voltage)

    def characteristic_poles(self, load_inertia: float = 0.0) -> np.ndarray:
        """Roots of s[(Ls + R)(J s + B_m) + K_b K_m] (eq 14), J = J_m + J_l / r^2; sorted."""
        inertia = self.rotor_inertia + load_inertia / self.gear_ratio**2
        quadratic = np.polymul([self.inductance, self.resistance],
                               [inertia, self.viscous_friction])
        quadratic = np.polyadd(quadratic, [self.back_emf_constant * self.torque_constant])
        poles = np.concatenate([[0.0], np.roots(quadratic)])
        return np.sort_complex(poles.astype(complex))[::-1]


@dataclass(frozen=True)
class RobotDescription:
    """What a controller may know about the robot: no MuJoCo objects, only data.

    ``joint_names`` are the robot's configuration q (the link joints); ``motor_joint_names``
    are the joints the motors drive (the same joints, except on a flexible joint, where the
    motor drives the rotor joint ``<joint>_motor``). ``measured_names`` is the order of
    positions in joint_states: one encoder per motor, then each load-side encoder.
    """

    name: str
    mjcf: str
    joint_names: tuple[str, ...]
    motor_joint_names: tuple[str, ...]
    measured_names: tuple[str, ...]
    motors: tuple[MotorParams, ...]
    reflected_rotor_inertia: Mapping[str, float]
    gravity: tuple[float, float, float]
    has_ft_sensor: bool
    ft_frame: str
    spring_stiffness: float = 0.0
    # viscous B at each joint (link side)
    joint_damping: Mapping[str, float] = field(default_factory=dict)
    # the plant's measurement/command period [s]: every controller checks its gains at this
    control_period: float = 0.001

    @property
    def n_joints(self) -> int:
        """Number of motors (= length of a motor_voltage command)."""
        return len(self.motors)

    @cached_property
    def gear_ratios(self) -> np.ndarray:
        """r per motor (read-only)."""
        return _read_only([m.gear_ratio for m in self.motors])

    @cached_property
    def voltage_limits(self) -> np.ndarray:
        """V_max per motor (read-only; asked for every tick)."""
        return _read_only([m.voltage_limit for m in self.motors])

    @cached_property
    def negative_voltage_limits(self) -> np.ndarray:
        """-V_max per motor (read-only; the lower clamp, asked for every tick)."""
        return _read_only((-self.voltage_limits).tolist())

    @cached_property
    def inside_voltage_limits(self) -> tuple[float, float]:
        """(lowest, highest): the window inside every drive's +-V_max -- a voltage vector
        within it is its own clamp."""
        return (float(np.max(self.negative_voltage_limits)), float(np.min(self.voltage_limits)))


def _read_only(values: list[float]) -> np.ndarray:
    array = np.array(values)
    array.setflags(write=False)
    return array


def description_to_json(robot: RobotDescription) -> str:
    """The description as JSON (published latched on /sim_bridge/plant_description by
    sim_bridge; on /robot_description before the URDF took that topic)."""
    data = asdict(robot)
    data['motors'] = [asdict(m) for m in robot.motors]
    return json.dumps(data)


def description_from_json(text: str) -> RobotDescription:
    """Inverse of description_to_json (the plant's control period included)."""
    data: dict[str, Any] = json.loads(text)
    data['motors'] = tuple(MotorParams(**m) for m in data['motors'])
    for key in ('joint_names', 'motor_joint_names', 'measured_names', 'gravity'):
        data[key] = tuple(data[key])
    return RobotDescription(**data)
