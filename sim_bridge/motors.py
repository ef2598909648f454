"""DC-motor parameters and the closed-form facts of the notes' motor model (eqs 11-17).

The simulated motor itself is MuJoCo's native ``<dcmotor>`` actuator (electrical state = the
armature current, kept in ``data.act``); this module only reads its parameters back from the
compiled model and states what the notes predict for them, so tests can compare the two.
MuJoCo's dcmotor uses one constant K = sqrt(K_t K_e) for torque and back-EMF; for the RE 25
(K_t = 0.0234, K_e = 0.02346) that is 0.023430, 0.13 % from each, and the product K_t K_e (which
sets every pole of eq 14) is unchanged.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from robot_control.model import MotorParams

try:  # mujoco is needed only to read a compiled model.
    import mujoco
except ImportError:  # pragma: no cover - the plant cannot run without it anyway
    mujoco = None


def motor_params_from_model(model: 'mujoco.MjModel', actuator: int, current_limit: float = 0.0,
                            coulomb_friction: float = 0.0) -> MotorParams:
    """Read one ``<dcmotor>`` actuator of a compiled model back as MotorParams."""
    if model.actuator_dyntype[actuator] != mujoco.mjtDyn.mjDYN_DCMOTOR:
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_ACTUATOR, actuator)
        raise ValueError(f'actuator {name!r} is not a dcmotor with inductance')
    resistance = float(model.actuator_gainprm[actuator, 0])
    constant = float(model.actuator_gainprm[actuator, 1])
    return MotorParams(
        resistance=resistance,
        inductance=float(model.actuator_dynprm[actuator, 0]) * resistance,
        torque_constant=constant,
        back_emf_constant=constant,
        rotor_inertia=float(model.actuator_armature[actuator]),
        viscous_friction=float(model.actuator_damping[actuator]),
        gear_ratio=float(model.actuator_gear[actuator, 0]),
        voltage_limit=float(model.actuator_ctrlrange[actuator, 1]),
        current_limit=current_limit,
        coulomb_friction=coulomb_friction,
    )


def voltage_limited(voltage: np.ndarray, params: 'DriveArrays') -> np.ndarray:
    """The drive's voltage limit: ``voltage`` clamped to +-V_max (a new array)."""
    return np.minimum(np.maximum(voltage, params.negative_voltage_limit), params.voltage_limit)


def current_limited_voltage(voltage: np.ndarray, motor_speed: np.ndarray,
                            params: 'DriveArrays') -> np.ndarray:
    """The drive's current limit on a ``voltage_limited`` command: clamped to the window that
    keeps |i| <= I_max on the motors that have one.

    In steady state i = (V - K_b w) / R, so V in [K_b w - R I_max, K_b w + R I_max] bounds the
    current; with L / R = 0.1 ms the current settles inside one 1 ms step.
    """
    emf = params.back_emf_constant * motor_speed
    low, high = emf - params.current_span, emf + params.current_span
    if not params.all_current_limited:  # (as a rule every motor has the limit: no where)
        low = np.where(params.limited, low, -np.inf)
        high = np.where(params.limited, high, np.inf)
    return np.minimum(np.maximum(voltage, low), high)


@dataclass(frozen=True)
class DriveArrays:
    """Per-actuator drive limits as arrays, for the vectorised per-step limiter."""

    voltage_limit: np.ndarray
    current_limit: np.ndarray
    resistance: np.ndarray
    back_emf_constant: np.ndarray
    # derived in __post_init__: which motors are limited (any, all), R I_max and -V_max
    limited: np.ndarray = field(init=False)
    any_current_limit: bool = field(init=False)
    all_current_limited: bool = field(init=False)
    current_span: np.ndarray = field(init=False)
    negative_voltage_limit: np.ndarray = field(init=False)

    def __post_init__(self) -> None:
        limited = self.current_limit > 0.0
        object.__setattr__(self, 'negative_voltage_limit', -self.voltage_limit)
        object.__setattr__(self, 'limited', limited)
        object.__setattr__(self, 'any_current_limit', bool(limited.any()))
        object.__setattr__(self, 'all_current_limited', bool(limited.all()))
        object.__setattr__(self, 'current_span', self.resistance * self.current_limit)

    @classmethod
    def from_params(cls, motors: list[MotorParams]) -> 'DriveArrays':
        """Stack a list of MotorParams."""
        return cls(
            voltage_limit=np.array([m.voltage_limit for m in motors]),
            current_limit=np.array([m.current_limit for m in motors]),
            resistance=np.array([m.resistance for m in motors]),
            back_emf_constant=np.array([m.back_emf_constant for m in motors]),
        )
