"""The robots, each described once in MJCF (``assets/``), and the scenario edits applied to them.

``build_robot`` loads the MJCF into an ``MjSpec``, applies the scenario's overrides (gravity,
gear ratio, voltage limit, Coulomb friction, flexible-joint spring), compiles it for MuJoCo and
returns, beside the model, a ``RobotDescription``: plain data (the final MJCF text, joint names,
motor parameters, the reflected rotor inertia per joint) that the controller side -- which must
not import MuJoCo -- hands to Pinocchio. Both engines therefore read the same MJCF.

A process keeps the models it compiled (``functools.lru_cache``, per robot and the overrides
that shape it): a study's worker, which builds the same robot for run after run, compiles it
once and hands each plant its own copy (``MjModel`` copy: the plant sets its time step and
flags on it). A caller's ``edit`` is code, not data: a build with one is never cached.
"""

from __future__ import annotations

import copy
import functools
import json
from pathlib import Path
from typing import Any, Callable, Mapping

import mujoco

from robot_control.errors import ConfigError
from robot_control.model import RobotDescription
from sim_bridge.motors import motor_params_from_model

ASSETS = Path(__file__).resolve().parent / 'assets'

ROBOTS: dict[str, str] = {
    'dc_motor': 'dc_motor.xml',
    'single_link': 'single_link.xml',
    'flexible_joint': 'flexible_joint.xml',
    'two_link_arm': 'two_link_arm.xml',
    'arm7': 'arm7.xml',
}

FT_SITE = 'ft_site'
DEFAULT_CONTROL_PERIOD = 0.001  # s: sim_bridge's declared default (sim_bridge.parameters)
SPRING_SUFFIX = '_spring'
LOAD_ENCODER_SUFFIX = '_load_encoder'
ENCODER_SUFFIX = '_encoder'


def robot_path(name: str) -> Path:
    """The MJCF file of a named robot; ConfigError lists the known ones."""
    if name not in ROBOTS:
        raise ConfigError(f'robot: unknown robot {name!r} (known: {", ".join(ROBOTS)})')
    return ASSETS / ROBOTS[name]


def _per_motor(name: str, values: list[float], n: int) -> list[float]:
    if not values:
        return []
    if len(values) == 1:
        return values * n
    if len(values) != n:
        raise ConfigError(f'{name}: expected {n} values (one per motor), got {len(values)}')
    return values


# the overrides build_robot and describe read: the key of a compiled model (test_study_models
# checks that the two functions read no other)
BUILD_KEYS = ('gravity', 'payload', 'gear_ratio', 'coulomb_friction', 'motor_viscous_friction',
              'voltage_limit', 'flexible.stiffness', 'flexible.damping', 'flexible.backlash',
              'current_limit', 'control_period')
MODEL_CACHE_SIZE = 32  # robots x override sets a process keeps compiled


def build_robot(name: str, overrides: Mapping[str, Any] | None = None,
                edit: Callable[[mujoco.MjSpec], None] | None = None
                ) -> tuple[mujoco.MjModel, RobotDescription]:
    """Compile robot ``name`` with scenario ``overrides`` (sim_bridge parameter names).

    ``edit`` may change the spec further before compiling (tests use it to zero a damping).
    Without one the compiled model is kept (see the module's docstring): the caller gets a
    copy of its own and the shared description (frozen data).
    """
    if edit is not None:
        return _compile(name, dict(overrides or {}), edit)
    given = dict(overrides or {})
    key = json.dumps({k: given[k] for k in BUILD_KEYS if k in given}, sort_keys=True,
                     default=repr)
    model, description = _compiled(name, key)
    return copy.copy(model), description


@functools.lru_cache(maxsize=MODEL_CACHE_SIZE)
def _compiled(name: str, key: str) -> tuple[mujoco.MjModel, RobotDescription]:
    """The model of ``name`` with the overrides ``key`` (JSON of the BUILD_KEYS given)."""
    return _compile(name, json.loads(key), None)


def model_cache_info() -> Any:
    """Hits and misses of the compiled-model cache (``functools`` cache_info)."""
    return _compiled.cache_info()


def _compile(name: str, overrides: dict[str, Any],
             edit: Callable[[mujoco.MjSpec], None] | None) -> tuple[mujoco.MjModel,
                                                                    RobotDescription]:
    """build_robot's work: the spec loaded, edited, compiled and described."""
    spec = mujoco.MjSpec.from_file(str(robot_path(name)))
    if not overrides.get('gravity', True):
        spec.option.gravity = [0.0, 0.0, 0.0]
    payload = float(overrides.get('payload', 0.0))
    if payload > 0.0:
        tool = spec.body('tool')
        if tool is None:
            raise ConfigError(f'payload: robot {name!r} has no tool body to carry it')
        tool.mass = tool.mass + payload
    actuators = list(spec.actuators)
    n = len(actuators)
    gears = _per_motor('gear_ratio', list(overrides.get('gear_ratio', [])), n)
    coulomb = float(overrides.get('coulomb_friction', 0.0))
    viscous = float(overrides.get('motor_viscous_friction', 0.0))
    voltage_limit = overrides.get('voltage_limit')
    for index, actuator in enumerate(actuators):
        if gears:
            actuator.gear[0] = gears[index]
        if voltage_limit:  # 0 / None: the motor's own rating from the MJCF
            actuator.ctrlrange = [-float(voltage_limit), float(voltage_limit)]
        actuator.damping[0] = viscous
        joint = spec.joint(actuator.target)
        # Coulomb friction at the motor shaft, reflected through the gear as dry friction.
        joint.frictionloss = coulomb * float(actuator.gear[0])
    stiffness = 0.0
    for tendon in spec.tendons:
        if tendon.name.endswith(SPRING_SUFFIX):
            if overrides.get('flexible.stiffness', 0.0) > 0.0:
                tendon.stiffness = [float(overrides['flexible.stiffness']), 0.0, 0.0]
            tendon.damping = [float(overrides.get('flexible.damping', 0.0)), 0.0, 0.0]
            half_play = 0.5 * float(overrides.get('flexible.backlash', 0.0))
            tendon.springlength = [-half_play, half_play]
            stiffness = float(tendon.stiffness[0])
    if edit is not None:
        edit(spec)
    model = spec.compile()
    return model, describe(name, model, spec.to_xml(), overrides, stiffness)


def describe(name: str, model: mujoco.MjModel, mjcf: str, overrides: Mapping[str, Any],
             stiffness: float) -> RobotDescription:
    """The pure-data view of a compiled robot."""
    obj = mujoco.mjtObj
    motors, motor_joints = [], []
    reflected: dict[str, float] = {}
    for actuator in range(model.nu):
        params = motor_params_from_model(model, actuator,
                                         float(overrides.get('current_limit', 0.0)),
                                         float(overrides.get('coulomb_friction', 0.0)))
        joint = mujoco.mj_id2name(model, obj.mjOBJ_JOINT, model.actuator_trnid[actuator, 0])
        motors.append(params)
        motor_joints.append(joint)
        # MuJoCo adds gear^2 * actuator armature to M; Pinocchio must be given the same.
        reflected[joint] = reflected.get(joint, 0.0) + params.rotor_inertia * params.gear_ratio**2
    load_joints = []
    for sensor in range(model.nsensor):
        if model.sensor_type[sensor] == mujoco.mjtSensor.mjSENS_JOINTPOS:
            joint = model.sensor_objid[sensor]
            load_joints.append(mujoco.mj_id2name(model, obj.mjOBJ_JOINT, joint))
    # the link joints: a load encoder's joint where there is one (flexible), else the motor's
    joint_names = [load_joints[i] if i < len(load_joints) else j
                   for i, j in enumerate(motor_joints)]
    has_ft = mujoco.mj_name2id(model, obj.mjOBJ_SITE, FT_SITE) >= 0
    return RobotDescription(
        name=name, mjcf=mjcf, joint_names=tuple(joint_names),
        motor_joint_names=tuple(motor_joints),
        measured_names=tuple(motor_joints) + tuple(load_joints),
        motors=tuple(motors), reflected_rotor_inertia=reflected,
        gravity=(float(model.opt.gravity[0]), float(model.opt.gravity[1]),
                 float(model.opt.gravity[2])), has_ft_sensor=has_ft,
        ft_frame=FT_SITE, spring_stiffness=stiffness,
        joint_damping={mujoco.mj_id2name(model, obj.mjOBJ_JOINT, j):
                       float(model.dof_damping[model.jnt_dofadr[j]]) for j in range(model.njnt)},
        control_period=float(overrides.get('control_period', DEFAULT_CONTROL_PERIOD)))
