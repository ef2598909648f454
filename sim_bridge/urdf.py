"""URDF of a robot, generated from the model MuJoCo compiled from its MJCF: one source of truth.

What ROS tools read on ``/robot_description`` (robot_state_publisher, RViz, MoveIt, Foxglove)
is written here from the compiled ``mujoco.MjModel`` -- the very model the plant steps, with
the scenario's edits -- and never kept by hand beside the MJCF. The mapping:

* links: the MJCF's bodies by name; the world body is the root link ``world``. A body's
  inertial is its mass, its centre of mass and its full inertia tensor about the COM in the
  body's axes (MuJoCo's principal inertia rotated back by ``body_iquat``; ``rpy`` 0).
* joints: a hinge is ``revolute`` where the MJCF limits it (``range``) and ``continuous``
  where not; a slide is ``prismatic`` (a range is required: URDF has no unlimited prismatic
  joint). The joint's origin is the body's pose in its parent (``body_pos``, ``body_quat``)
  and its axis the MJCF's, in the body frame. A joint anchored off the body's origin
  (``pos`` on the joint), or a body with several joints, gets intermediate massless links
  ``<body>__<joint>`` so that every body link still lands exactly on MuJoCo's body frame. A
  body with no joint is welded to its parent: a ``fixed`` joint ``<parent>_to_<body>``.
  ``<limit effort velocity>`` come from the joint's motors (dcmotor: r K_m I_max at the joint,
  I_max the drive's current limit or the stall current V_max / R; the no-load speed
  (K_m / R) V_max / B / r), 0 where no motor drives it; ``<dynamics>`` from ``damping`` and
  ``frictionloss``. A ball or free joint has no URDF counterpart: refused (ConfigError).
* sites (``ft_site``, the F/T sensor's frame): massless links of the same name on a fixed
  joint ``<body>_to_<site>`` at the site's pose.
* geoms of a body: each is drawn (``<visual>``, its rgba as the material) and is a collision
  shape (``<collision>``; the robots' link geoms have contype/conaffinity 0 in the MJCF only
  because the plant's contacts are force laws, and the planner collides them with
  obstacles). box, sphere and cylinder map exactly (URDF's box takes full edges, its cylinder
  the full length, along z as MuJoCo's); a capsule, which URDF lacks, is a cylinder of its
  radius and length plus a sphere at each end -- their union is the capsule exactly. A
  plane, ellipsoid, mesh, height field or SDF is left out with a comment saying so (none of
  the robots has one). Geoms on the world body are the environment, not the robot (the
  two-link arm's drawn wall): left out.
* the motors: a ``<transmission>`` per actuator (SimpleTransmission, its gear as the
  mechanicalReduction) names the joint it drives. Their rotor inertia (MuJoCo's actuator
  armature, r^2 J_m at the joint) has no place in URDF: a comment gives it per joint.
* the flexible joint: its rotor and its link are separate bodies on separate hinges
  (``joint1_motor``, ``joint1``) under the fixed ``base``, so both are URDF joints and both
  encoders' angles in ``/joint_states`` place them. The torsional spring joining them (a fixed
  tendon theta_l - theta_m / r with stiffness k and a dead band) is not expressible in URDF --
  a ``mimic`` would make the joint rigid -- so a comment states it; the plant description
  (sim_bridge's own topic) carries k.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Iterator, Mapping, Sequence
from xml.sax.saxutils import quoteattr

import numpy as np

from robot_control.errors import ConfigError

if TYPE_CHECKING:
    import mujoco

    from robot_control.model import MotorParams, RobotDescription

WORLD = 'world'
INDENT = '  '


def robot_urdf(name: str, overrides: Mapping[str, object] | None = None) -> str:
    """The URDF of robot ``name`` as the plant builds it for ``overrides`` (sim_bridge
    parameter names: gear ratios, payload, current limit change limits and inertias)."""
    from sim_bridge.robots import build_robot
    model, description = build_robot(name, overrides)
    return urdf_from_model(model, description)


def urdf_from_model(model: 'mujoco.MjModel', description: 'RobotDescription | None' = None
                    ) -> str:
    """URDF text of a compiled MuJoCo model (see the module's docstring for the mapping);
    ``description`` gives the motors with the scenario's drive limits (default: read from the
    model, no current limit)."""
    return '\n'.join(_Writer(model, description).lines()) + '\n'


def number(value: float) -> str:
    """A float as URDF text that reads back as the same double (shortest round trip)."""
    value = float(value)
    if value == 0.0:
        return '0'
    return repr(value)


def numbers(values: Sequence[float] | np.ndarray) -> str:
    """Space-separated ``number``s."""
    return ' '.join(number(v) for v in values)


def rotation_to_rpy(rotation: np.ndarray) -> tuple[float, float, float]:
    """URDF's roll, pitch, yaw of a rotation matrix: R = Rz(yaw) Ry(pitch) Rx(roll)."""
    r = np.asarray(rotation, dtype=float)
    # yaw zeroes the (1, 0) entry; what is left, Ry(pitch) Rx(roll), is read off entries of
    # size cos or sin of its angles: no loss of precision near pitch = +-pi/2, where yaw is
    # ill-defined (any yaw works there, roll takes up the rest)
    yaw = math.atan2(r[1, 0], r[0, 0])
    rest = np.array([[math.cos(yaw), math.sin(yaw), 0.0],
                     [-math.sin(yaw), math.cos(yaw), 0.0],
                     [0.0, 0.0, 1.0]]) @ r
    pitch = math.atan2(-rest[2, 0], rest[0, 0])
    roll = math.atan2(-rest[1, 2], rest[1, 1])
    return roll, pitch, yaw


def quat_to_matrix(quat: Sequence[float] | np.ndarray) -> np.ndarray:
    """Rotation matrix of a MuJoCo quaternion (w, x, y, z), normalised."""
    w, x, y, z = np.asarray(quat, dtype=float) / np.linalg.norm(quat)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


@dataclass(frozen=True)
class Pose:
    """A rigid transform: ``position`` and ``rotation`` (3 x 3) of a child in its parent."""

    position: np.ndarray
    rotation: np.ndarray

    @staticmethod
    def of(position: Sequence[float] | np.ndarray,
           quat: Sequence[float] | np.ndarray | None = None) -> 'Pose':
        """From a position and a MuJoCo quaternion (default: no rotation)."""
        rotation = np.eye(3) if quat is None else quat_to_matrix(quat)
        return Pose(np.asarray(position, dtype=float).copy(), rotation)

    def then(self, other: 'Pose') -> 'Pose':
        """This transform followed by ``other`` (expressed in this one's child frame)."""
        return Pose(self.position + self.rotation @ other.position,
                    self.rotation @ other.rotation)

    def origin(self) -> str:
        """The ``<origin>`` element (none where it is the identity)."""
        if not self.position.any() and np.array_equal(self.rotation, np.eye(3)):
            return ''
        rpy = rotation_to_rpy(self.rotation)
        return f'<origin xyz="{numbers(self.position)}" rpy="{numbers(rpy)}"/>'


def _name(model: 'mujoco.MjModel', kind: 'mujoco.mjtObj', index: int) -> str:
    import mujoco
    return mujoco.mj_id2name(model, kind, index) or ''


class _Writer:
    """One pass over the compiled model, element by element."""

    def __init__(self, model: 'mujoco.MjModel', description: 'RobotDescription | None') -> None:
        import mujoco
        self.mujoco = mujoco
        self.model = model
        self.obj = mujoco.mjtObj
        self.robot_name = description.name if description is not None else \
            model.names[:model.names.find(b'\0')].decode() or 'robot'
        self.motors = self._motors(description)
        self.links: set[str] = set()

    # -- what the motors give ---------------------------------------------------------------
    def _motors(self, description: 'RobotDescription | None'
                ) -> list[tuple[str, str, 'MotorParams | None']]:
        """(actuator, joint, its MotorParams or None for another kind of actuator)."""
        from sim_bridge.motors import motor_params_from_model
        model, mujoco = self.model, self.mujoco
        given: dict[int, MotorParams] = {}
        if description is not None and len(description.motors) == model.nu:
            given = dict(enumerate(description.motors))
        out = []
        for actuator in range(model.nu):
            if model.actuator_trntype[actuator] != mujoco.mjtTrn.mjTRN_JOINT:
                continue
            joint = _name(model, self.obj.mjOBJ_JOINT, int(model.actuator_trnid[actuator, 0]))
            params = given.get(actuator)
            if params is None and model.actuator_dyntype[actuator] == mujoco.mjtDyn.mjDYN_DCMOTOR:
                params = motor_params_from_model(model, actuator)
            out.append((_name(model, self.obj.mjOBJ_ACTUATOR, actuator), joint, params))
        return out

    def _drive_limits(self, joint: str) -> tuple[float, float]:
        """(effort [N.m or N], velocity [rad/s or m/s]) the joint's motors allow; 0, 0: none."""
        effort, velocities = 0.0, []
        for actuator, name, params in self.motors:
            if name != joint:
                continue
            index = self.mujoco.mj_name2id(self.model, self.obj.mjOBJ_ACTUATOR, actuator)
            gear = abs(float(self.model.actuator_gear[index, 0]))
            if params is not None:
                current = params.stall_current(params.voltage_limit)
                if params.current_limit > 0.0:
                    current = min(current, params.current_limit)
                effort += gear * params.torque_constant * current
                velocities.append(params.no_load_speed(params.voltage_limit) / gear)
            elif self.model.actuator_forcelimited[index]:
                effort += gear * float(np.abs(self.model.actuator_forcerange[index]).max())
        return effort, min(velocities) if velocities else 0.0

    # -- the document -----------------------------------------------------------------------
    def lines(self) -> Iterator[str]:
        model = self.model
        yield '<?xml version="1.0"?>'
        yield (f'<!-- Generated by robot_control (sim_bridge/urdf.py) from the MJCF of '
               f'{_comment(self.robot_name)} as MuJoCo compiled it; do not edit: '
               '`robot-control urdf` writes it again. -->')
        yield f'<robot name={quoteattr(self.robot_name)}>'
        yield f'{INDENT}<link name="{WORLD}"/>'
        self.links.add(WORLD)
        ignored = [self._geom_label(g) for g in self._geoms(0)]
        if ignored:
            yield (f'{INDENT}<!-- the world body geoms ({_comment(", ".join(ignored))}) are '
                   'the environment, not the robot: left out -->')
        for body in range(1, model.nbody):
            yield from self._body(body)
        yield from self._transmissions()
        yield from self._notes()
        yield '</robot>'

    def _body(self, body: int) -> Iterator[str]:
        model, mujoco = self.model, self.mujoco
        name = self._link_name(_name(model, self.obj.mjOBJ_BODY, body), 'body', body)
        parent_body = int(model.body_parentid[body])
        parent = WORLD if parent_body == 0 else _name(model, self.obj.mjOBJ_BODY, parent_body)
        yield from self._link(name, body)
        origin = Pose.of(model.body_pos[body], model.body_quat[body])
        joints = range(int(model.body_jntadr[body]),
                       int(model.body_jntadr[body]) + int(model.body_jntnum[body]))
        anchor = np.zeros(3)
        for count, joint in enumerate(joints):
            joint_name = _name(model, self.obj.mjOBJ_JOINT, joint)
            if not joint_name:
                raise ConfigError(f'body {name!r}: its joint {joint} has no name (URDF joints '
                                  'are named)')
            kind = int(model.jnt_type[joint])
            if kind not in (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE)):
                raise ConfigError(f'joint {joint_name!r}: a {mujoco.mjtJoint(kind).name} joint '
                                  'has no URDF counterpart (hinge and slide only)')
            if float(model.qpos0[model.jnt_qposadr[joint]]) != 0.0:
                raise ConfigError(f'joint {joint_name!r}: ref != 0 (a URDF angle starts at '
                                  "the body's pose in the MJCF, MuJoCo's at the ref)")
            position = np.asarray(model.jnt_pos[joint], dtype=float)
            origin = origin.then(Pose.of(position - anchor))
            anchor = position
            last = count == len(joints) - 1 and not position.any()
            child = name if last else self._link_name(f'{name}__{joint_name}', 'link', body)
            if not last:
                yield f'{INDENT}<link name={quoteattr(child)}/>'
            yield from self._joint(joint, joint_name, parent, child, origin)
            parent, origin = child, Pose.of(np.zeros(3))
        if parent != name:  # no joint (welded), or the last joint anchored off the origin
            fixed = f'{parent}_to_{name}'
            yield from self._fixed(fixed, parent, name, origin.then(Pose.of(-anchor)))
        for site in range(model.nsite):
            if int(model.site_bodyid[site]) == body:
                site_name = self._link_name(_name(model, self.obj.mjOBJ_SITE, site), 'site',
                                            site)
                yield f'{INDENT}<link name={quoteattr(site_name)}/>'
                yield from self._fixed(f'{name}_to_{site_name}', name, site_name,
                                       Pose.of(model.site_pos[site], model.site_quat[site]))

    def _link_name(self, name: str, kind: str, index: int) -> str:
        if not name:
            raise ConfigError(f'{kind} {index} has no name (URDF links are named)')
        if name in self.links:
            raise ConfigError(f'{kind} {name!r}: a link of that name exists already (link '
                              "names are the bodies' and sites' names: make them distinct)")
        self.links.add(name)
        return name

    def _link(self, name: str, body: int) -> Iterator[str]:
        model = self.model
        geoms = list(self._geoms(body))
        mass = float(model.body_mass[body])
        if mass <= 0.0 and not geoms:
            yield f'{INDENT}<link name={quoteattr(name)}/>'
            return
        yield f'{INDENT}<link name={quoteattr(name)}>'
        if mass > 0.0:
            rotation = quat_to_matrix(model.body_iquat[body])
            inertia = rotation @ np.diag(model.body_inertia[body]) @ rotation.T
            inertia = 0.5 * (inertia + inertia.T)
            yield f'{INDENT * 2}<inertial>'
            yield f'{INDENT * 3}<origin xyz="{numbers(model.body_ipos[body])}" rpy="0 0 0"/>'
            yield f'{INDENT * 3}<mass value="{number(mass)}"/>'
            yield (f'{INDENT * 3}<inertia ixx="{number(inertia[0, 0])}" '
                   f'ixy="{number(inertia[0, 1])}" ixz="{number(inertia[0, 2])}" '
                   f'iyy="{number(inertia[1, 1])}" iyz="{number(inertia[1, 2])}" '
                   f'izz="{number(inertia[2, 2])}"/>')
            yield f'{INDENT * 2}</inertial>'
        for geom in geoms:
            yield from self._geom(geom)
        yield f'{INDENT}</link>'

    def _joint(self, joint: int, name: str, parent: str, child: str,
               origin: Pose) -> Iterator[str]:
        model, mujoco = self.model, self.mujoco
        limited = bool(model.jnt_limited[joint])
        hinge = int(model.jnt_type[joint]) == int(mujoco.mjtJoint.mjJNT_HINGE)
        if hinge:
            kind = 'revolute' if limited else 'continuous'
        elif limited:
            kind = 'prismatic'
        else:
            raise ConfigError(f'joint {name!r}: an unlimited slide has no URDF counterpart '
                              '(a prismatic joint needs limits): give it a range')
        yield f'{INDENT}<joint name={quoteattr(name)} type="{kind}">'
        if origin.origin():
            yield f'{INDENT * 2}{origin.origin()}'
        yield f'{INDENT * 2}<parent link={quoteattr(parent)}/>'
        yield f'{INDENT * 2}<child link={quoteattr(child)}/>'
        yield f'{INDENT * 2}<axis xyz="{numbers(model.jnt_axis[joint])}"/>'
        effort, velocity = self._drive_limits(name)
        bounds = ''
        if limited:
            low, high = (float(v) for v in model.jnt_range[joint])
            bounds = f'lower="{number(low)}" upper="{number(high)}" '
        if limited or effort or velocity:  # (a continuous joint no motor drives: none)
            yield (f'{INDENT * 2}<limit {bounds}effort="{number(effort)}" '
                   f'velocity="{number(velocity)}"/>')
        dof = int(model.jnt_dofadr[joint])
        damping, friction = float(model.dof_damping[dof]), float(model.dof_frictionloss[dof])
        if damping or friction:
            yield (f'{INDENT * 2}<dynamics damping="{number(damping)}" '
                   f'friction="{number(friction)}"/>')
        yield f'{INDENT}</joint>'

    def _fixed(self, name: str, parent: str, child: str, origin: Pose) -> Iterator[str]:
        yield f'{INDENT}<joint name={quoteattr(name)} type="fixed">'
        if origin.origin():
            yield f'{INDENT * 2}{origin.origin()}'
        yield f'{INDENT * 2}<parent link={quoteattr(parent)}/>'
        yield f'{INDENT * 2}<child link={quoteattr(child)}/>'
        yield f'{INDENT}</joint>'

    # -- geometry ---------------------------------------------------------------------------
    def _geoms(self, body: int) -> range:
        start = int(self.model.body_geomadr[body])
        return range(start, start + int(self.model.body_geomnum[body])) if start >= 0 \
            else range(0)

    def _geom_label(self, geom: int) -> str:
        return _name(self.model, self.obj.mjOBJ_GEOM, geom) or f'geom {geom}'

    def _shapes(self, geom: int) -> list[tuple[str, Pose, str]]:
        """(name, pose in the body, URDF <geometry> content) of a geom; [] if URDF has none."""
        model, types = self.model, self.mujoco.mjtGeom
        kind, size = int(model.geom_type[geom]), model.geom_size[geom]
        label = _name(model, self.obj.mjOBJ_GEOM, geom) or \
            f'{_name(model, self.obj.mjOBJ_BODY, int(model.geom_bodyid[geom]))}_geom{geom}'
        pose = Pose.of(model.geom_pos[geom], model.geom_quat[geom])
        if kind == types.mjGEOM_BOX:
            return [(label, pose, f'<box size="{numbers(2.0 * size)}"/>')]
        if kind == types.mjGEOM_SPHERE:
            return [(label, pose, f'<sphere radius="{number(size[0])}"/>')]
        if kind == types.mjGEOM_CYLINDER:
            return [(label, pose, f'<cylinder radius="{number(size[0])}" '
                     f'length="{number(2.0 * size[1])}"/>')]
        if kind == types.mjGEOM_CAPSULE:
            radius, half = number(size[0]), float(size[1])
            return [(label, pose, f'<cylinder radius="{radius}" length="{number(2.0 * half)}"/>'),
                    (f'{label}_end0', pose.then(Pose.of([0.0, 0.0, -half])),
                     f'<sphere radius="{radius}"/>'),
                    (f'{label}_end1', pose.then(Pose.of([0.0, 0.0, half])),
                     f'<sphere radius="{radius}"/>')]
        return []

    def _geom(self, geom: int) -> Iterator[str]:
        model = self.model
        shapes = self._shapes(geom)
        if not shapes:
            kind = self.mujoco.mjtGeom(model.geom_type[geom]).name[len('mjGEOM_'):].lower()
            yield (f'{INDENT * 2}<!-- geom {_comment(self._geom_label(geom))} ({kind}): URDF '
                   'has no such shape; left out -->')
            return
        material = int(model.geom_matid[geom])
        rgba = model.mat_rgba[material] if material >= 0 else model.geom_rgba[geom]
        for label, pose, geometry in shapes:
            for element in ('visual', 'collision'):
                yield f'{INDENT * 2}<{element} name={quoteattr(label)}>'
                if pose.origin():
                    yield f'{INDENT * 3}{pose.origin()}'
                yield f'{INDENT * 3}<geometry>{geometry}</geometry>'
                if element == 'visual':
                    yield (f'{INDENT * 3}<material name={quoteattr(label + "_color")}>'
                           f'<color rgba="{numbers(rgba)}"/></material>')
                yield f'{INDENT * 2}</{element}>'

    # -- what URDF cannot say ---------------------------------------------------------------
    def _transmissions(self) -> Iterator[str]:
        model = self.model
        for actuator, joint, _ in self.motors:
            index = self.mujoco.mj_name2id(model, self.obj.mjOBJ_ACTUATOR, actuator)
            gear = float(model.actuator_gear[index, 0])
            yield f'{INDENT}<transmission name={quoteattr(actuator + "_transmission")}>'
            yield f'{INDENT * 2}<type>transmission_interface/SimpleTransmission</type>'
            yield f'{INDENT * 2}<joint name={quoteattr(joint)}>'
            yield (f'{INDENT * 3}<hardwareInterface>hardware_interface/EffortJointInterface'
                   '</hardwareInterface>')
            yield f'{INDENT * 2}</joint>'
            yield f'{INDENT * 2}<actuator name={quoteattr(actuator)}>'
            yield f'{INDENT * 3}<mechanicalReduction>{number(gear)}</mechanicalReduction>'
            yield f'{INDENT * 2}</actuator>'
            yield f'{INDENT}</transmission>'

    def _notes(self) -> Iterator[str]:
        model = self.model
        for actuator, joint, _ in self.motors:
            index = self.mujoco.mj_name2id(model, self.obj.mjOBJ_ACTUATOR, actuator)
            armature = float(model.actuator_armature[index])
            gear = float(model.actuator_gear[index, 0])
            if armature:
                yield (f'{INDENT}<!-- motor {_comment(actuator)}: rotor inertia J_m = '
                       f'{armature:g} kg.m^2, r^2 J_m = {gear**2 * armature:g} at joint '
                       f'{_comment(joint)} (the actuator armature in MuJoCo; URDF has no '
                       'armature) -->')
        for tendon in range(model.ntendon):
            name = _name(model, self.obj.mjOBJ_TENDON, tendon) or f'tendon {tendon}'
            start, count = int(model.tendon_adr[tendon]), int(model.tendon_num[tendon])
            terms = ' '.join(
                f'{float(model.wrap_prm[w]):+g} '
                f'{_name(model, self.obj.mjOBJ_JOINT, int(model.wrap_objid[w]))}'
                for w in range(start, start + count)
                if model.wrap_type[w] == self.mujoco.mjtWrap.mjWRAP_JOINT)
            low, high = (float(v) for v in model.tendon_lengthspring[tendon])
            yield (f'{INDENT}<!-- tendon {_comment(name)}: length {_comment(terms)}, '
                   f'stiffness {float(model.tendon_stiffness[tendon]):g}, damping '
                   f'{float(model.tendon_damping[tendon]):g}, spring free in [{low + 0.0:g}, '
                   f'{high + 0.0:g}]: '
                   'a spring between the joints that URDF cannot express (the joints move '
                   'independently here) -->')


def _comment(text: str) -> str:
    """Text safe inside an XML comment."""
    return text.replace('--', '- -')
