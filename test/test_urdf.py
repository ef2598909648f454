"""The URDF generated from the MJCF, read back by an independent parser (Pinocchio's URDF
reader, urdfdom underneath): frame poses at random configurations, masses, inertias, limits and
shapes equal MuJoCo's."""

import subprocess
import sys

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from robot_control.errors import ConfigError
from sim_bridge.robots import ROBOTS, build_robot
from sim_bridge.urdf import robot_urdf, rotation_to_rpy, urdf_from_model

TOLERANCE = 1e-9
CONFIGURATIONS = 100

# a model that uses what the robots do not: a joint anchored off its body's origin, two joints in
# one body, a limited slide, rotated bodies, inertias and sites, a box and a cylinder, an
# ellipsoid (URDF has none), a world geom
ODD_MJCF = '''
<mujoco model="odd">
  <compiler angle="radian"/>
  <worldbody>
    <geom name="floor" type="plane" size="1 1 0.1"/>
    <body name="a" pos="0.1 0.2 0.3" euler="0.3 -0.2 0.5">
      <joint name="ja" type="hinge" axis="1 2 3" pos="0.05 -0.02 0.01" range="-1 2"/>
      <inertial pos="0.01 0.02 0.03" mass="0.7" fullinertia="0.02 0.025 0.03 0.001 0.002 0.003"/>
      <geom name="block" type="box" size="0.03 0.02 0.01" pos="0 0 0.1" euler="0.1 0.2 0.3"/>
      <body name="b" pos="0 0 0.2" quat="0.9 0.1 0.3 0.2">
        <joint name="jb1" type="slide" axis="0 1 1" range="-0.1 0.2"/>
        <joint name="jb2" type="hinge" axis="0 0 1" pos="0.03 0 0"/>
        <geom name="can" type="cylinder" size="0.02 0.05" euler="1 0 0" mass="0.3"/>
        <geom name="egg" type="ellipsoid" size="0.02 0.03 0.04" mass="0.1"/>
        <site name="tip" pos="0.1 0 0" euler="0 1.2 0"/>
        <body name="c" pos="0 0.1 0" euler="0 1.5707963267948966 0">
          <geom type="capsule" fromto="0 0 0 0.1 0.05 0" size="0.01" mass="0.2"/>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>
'''


def models():
    """(label, MuJoCo model, URDF) of every robot and of the odd model."""
    out = []
    for name in ROBOTS:
        model, description = build_robot(name)
        out.append((name, model, robot_urdf(name)))
    odd = mujoco.MjModel.from_xml_string(ODD_MJCF)
    out.append(('odd', odd, urdf_from_model(odd)))
    return out


MODELS = models()
IDS = [label for label, _, _ in MODELS]


def pinocchio_model(urdf: str) -> pin.Model:
    return pin.buildModelFromXML(urdf)


def random_configuration(model: mujoco.MjModel, rng: np.random.Generator) -> np.ndarray:
    """MuJoCo qpos: each joint uniform within its range, [-2 pi, 2 pi] where unlimited."""
    qpos = np.zeros(model.nq)
    for joint in range(model.njnt):
        low, high = model.jnt_range[joint] if model.jnt_limited[joint] else (-2 * np.pi,
                                                                              2 * np.pi)
        qpos[model.jnt_qposadr[joint]] = rng.uniform(low, high)
    return qpos


def pinocchio_configuration(pmodel: pin.Model, mjmodel: mujoco.MjModel,
                            qpos: np.ndarray) -> np.ndarray:
    """The same configuration for Pinocchio (a continuous joint is (cos, sin))."""
    q = pin.neutral(pmodel)
    for index in range(1, pmodel.njoints):
        joint = pmodel.joints[index]
        angle = qpos[mjmodel.jnt_qposadr[mjmodel.joint(pmodel.names[index]).id]]
        if joint.nq == 2:
            q[joint.idx_q:joint.idx_q + 2] = np.cos(angle), np.sin(angle)
        else:
            q[joint.idx_q] = angle
    return q


def frame_id(pmodel: pin.Model, name: str) -> int:
    index = pmodel.getFrameId(name)
    assert index < len(pmodel.frames), f'no frame {name!r} in the URDF model'
    return index


@pytest.mark.parametrize('label,model,urdf', MODELS, ids=IDS)
def test_the_urdf_names_what_the_mjcf_names(label, model, urdf):
    pmodel = pinocchio_model(urdf)
    joints = {model.joint(j).name for j in range(model.njnt)}
    assert set(pmodel.names[1:]) == joints  # every moving joint, by its MJCF name
    assert pmodel.nv == model.nv
    frames = {f.name for f in pmodel.frames}
    for body in range(model.nbody):
        assert model.body(body).name in frames
    for site in range(model.nsite):
        assert model.site(site).name in frames
    if label in ('two_link_arm', 'arm7'):
        assert {'ft_site', 'tool'} <= frames


@pytest.mark.parametrize('label,model,urdf', MODELS, ids=IDS)
def test_every_frame_pose_equals_mujocos_at_random_configurations(label, model, urdf):
    pmodel = pinocchio_model(urdf)
    pdata = pmodel.createData()
    data = mujoco.MjData(model)
    rng = np.random.default_rng(24)
    bodies = [(frame_id(pmodel, model.body(b).name), b) for b in range(1, model.nbody)]
    sites = [(frame_id(pmodel, model.site(s).name), s) for s in range(model.nsite)]
    worst = 0.0
    for _ in range(CONFIGURATIONS):
        data.qpos[:] = random_configuration(model, rng)
        mujoco.mj_kinematics(model, data)
        pin.framesForwardKinematics(pmodel, pdata,
                                    pinocchio_configuration(pmodel, model, data.qpos))
        for frame, body in bodies:
            placement = pdata.oMf[frame]
            worst = max(worst, np.abs(placement.translation - data.xpos[body]).max(),
                        np.abs(placement.rotation - data.xmat[body].reshape(3, 3)).max())
        for frame, site in sites:
            placement = pdata.oMf[frame]
            worst = max(worst, np.abs(placement.translation - data.site_xpos[site]).max(),
                        np.abs(placement.rotation - data.site_xmat[site].reshape(3, 3)).max())
    assert worst < TOLERANCE, f'{label}: frame poses differ by {worst:.3g}'


def mujoco_inertia(model: mujoco.MjModel, data: mujoco.MjData, bodies) -> pin.Inertia:
    """The bodies' mass, COM and inertia about it, in the world, as one rigid body."""
    mass = sum(float(model.body_mass[b]) for b in bodies)
    if mass == 0.0:
        return pin.Inertia.Zero()
    com = sum(model.body_mass[b] * data.xipos[b] for b in bodies) / mass
    inertia = np.zeros((3, 3))
    for b in bodies:
        rotation = data.ximat[b].reshape(3, 3)
        offset = data.xipos[b] - com
        inertia += rotation @ np.diag(model.body_inertia[b]) @ rotation.T + \
            model.body_mass[b] * (offset @ offset * np.eye(3) - np.outer(offset, offset))
    return pin.Inertia(mass, com, inertia)


@pytest.mark.parametrize('label,model,urdf', MODELS, ids=IDS)
def test_masses_and_inertias_equal_mujocos(label, model, urdf):
    """At q = 0, in the world: each Pinocchio joint's body (its link and the links welded to
    it by fixed joints, which Pinocchio merges) against the MuJoCo bodies welded together."""
    pmodel = pinocchio_model(urdf)
    pdata = pmodel.createData()
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    pin.forwardKinematics(pmodel, pdata, pinocchio_configuration(pmodel, model, data.qpos))
    total = 0.0
    for index in range(pmodel.njoints):
        if index == 0:
            weld = 0
        else:  # the body the joint moves (the last of a body's joints)
            weld = int(model.jnt_bodyid[model.joint(pmodel.names[index]).id])
            if any(pmodel.parents[k] == index and model.joint(pmodel.names[k]).id >= 0 and
                   int(model.jnt_bodyid[model.joint(pmodel.names[k]).id]) == weld
                   for k in range(index + 1, pmodel.njoints)):
                weld = -1  # an intermediate link of a body with several joints: massless
        bodies = [b for b in range(model.nbody) if weld >= 0 and model.body_weldid[b] == weld]
        expected = mujoco_inertia(model, data, bodies)
        got = pdata.oMi[index].act(pmodel.inertias[index])
        total += got.mass
        assert got.mass == pytest.approx(expected.mass, abs=1e-12), (label, index)
        if expected.mass > 0.0:
            assert np.abs(got.lever - expected.lever).max() < TOLERANCE, (label, index)
            assert np.abs(got.inertia - expected.inertia).max() < TOLERANCE, (label, index)
    assert total == pytest.approx(float(model.body_mass.sum()), abs=1e-12)


@pytest.mark.parametrize('label,model,urdf', MODELS, ids=IDS)
def test_joint_limits_damping_and_friction_equal_mujocos(label, model, urdf):
    pmodel = pinocchio_model(urdf)
    for index in range(1, pmodel.njoints):
        joint, name = pmodel.joints[index], pmodel.names[index]
        mjoint = model.joint(name)
        dof = mjoint.dofadr[0]
        assert pmodel.damping[joint.idx_v] == model.dof_damping[dof]
        assert pmodel.friction[joint.idx_v] == model.dof_frictionloss[dof]
        if model.jnt_limited[mjoint.id]:
            assert joint.nq == 1
            low, high = model.jnt_range[mjoint.id]
            assert pmodel.lowerPositionLimit[joint.idx_q] == low
            assert pmodel.upperPositionLimit[joint.idx_q] == high
        else:  # continuous: no limit (Pinocchio's cos/sin joint)
            assert joint.nq == 2 and joint.nv == 1, (label, name)


@pytest.mark.parametrize('name', ['two_link_arm', 'arm7', 'flexible_joint'])
def test_effort_and_velocity_limits_are_the_motors(name):
    overrides = {'current_limit': 2.5} if name == 'two_link_arm' else {}
    _, robot = build_robot(name, overrides)
    pmodel = pinocchio_model(robot_urdf(name, overrides))
    for motor, joint in zip(robot.motors, robot.motor_joint_names):
        v = pmodel.joints[pmodel.getJointId(joint)].idx_v
        current = min(motor.stall_current(motor.voltage_limit), motor.current_limit or np.inf)
        expected = motor.gear_ratio * motor.torque_constant * current
        assert pmodel.effortLimit[v] == pytest.approx(expected, rel=1e-15)
        assert pmodel.velocityLimit[v] == pytest.approx(
            motor.no_load_speed(motor.voltage_limit) / motor.gear_ratio, rel=1e-15)
    if name == 'two_link_arm':  # the drive's 2.5 A, not the stall current (39 A)
        assert pmodel.effortLimit[0] == pytest.approx(100 * robot.motors[0].torque_constant * 2.5)
        assert pmodel.effortLimit[0] < 7.0


def shape_poses(model: mujoco.MjModel, data: mujoco.MjData, geom: int):
    """(pose, kind, dimensions) of the URDF shapes a MuJoCo geom should become."""
    position, rotation = data.geom_xpos[geom], data.geom_xmat[geom].reshape(3, 3)
    size = model.geom_size[geom]
    kind = model.geom_type[geom]
    if kind == mujoco.mjtGeom.mjGEOM_BOX:
        return [(position, rotation, 'Box', tuple(size))]
    if kind == mujoco.mjtGeom.mjGEOM_SPHERE:
        return [(position, rotation, 'Sphere', (size[0],))]
    if kind == mujoco.mjtGeom.mjGEOM_CYLINDER:
        return [(position, rotation, 'Cylinder', (size[0], size[1]))]
    if kind == mujoco.mjtGeom.mjGEOM_CAPSULE:  # a cylinder and a sphere at each end
        axis = rotation[:, 2] * size[1]
        return [(position, rotation, 'Cylinder', (size[0], size[1])),
                (position - axis, rotation, 'Sphere', (size[0],)),
                (position + axis, rotation, 'Sphere', (size[0],))]
    return []


def coal_dimensions(geometry) -> tuple[str, tuple[float, ...]]:
    kind = type(geometry).__name__
    if kind == 'Box':
        return kind, tuple(geometry.halfSide)
    if kind == 'Sphere':
        return kind, (geometry.radius,)
    if kind == 'Cylinder':
        return kind, (geometry.radius, geometry.halfLength)
    raise AssertionError(f'unexpected shape {kind}')


@pytest.mark.parametrize('label,model,urdf', MODELS, ids=IDS)
@pytest.mark.parametrize('kind', ['VISUAL', 'COLLISION'])
def test_visual_and_collision_shapes_sit_on_mujocos_geoms(label, model, urdf, kind):
    pmodel = pinocchio_model(urdf)
    geometry = pin.buildGeomFromUrdfString(pmodel, urdf, getattr(pin.GeometryType, kind))
    pdata, gdata = pmodel.createData(), geometry.createData()
    data = mujoco.MjData(model)
    rng = np.random.default_rng(7)
    data.qpos[:] = random_configuration(model, rng)
    mujoco.mj_kinematics(model, data)
    pin.updateGeometryPlacements(pmodel, pdata, geometry, gdata,
                                 pinocchio_configuration(pmodel, model, data.qpos))
    expected = [shape for g in range(model.ngeom) if model.geom_bodyid[g] != 0
                for shape in shape_poses(model, data, g)]
    got = [(gdata.oMg[i].translation, gdata.oMg[i].rotation,
            *coal_dimensions(obj.geometry)) for i, obj in enumerate(geometry.geometryObjects)]
    assert len(got) == len(expected), label
    for (p, r, shape, dims), (p2, r2, shape2, dims2) in zip(expected, got):
        assert shape == shape2
        assert np.allclose(dims, dims2, rtol=0, atol=1e-15)
        assert np.abs(p - p2).max() < TOLERANCE and np.abs(r - r2).max() < TOLERANCE


def test_what_urdf_cannot_say_is_said_in_comments():
    flexible = robot_urdf('flexible_joint')
    assert 'tendon joint1_spring: length +1 joint1 -1 joint1_motor, stiffness 5000' in flexible
    assert '<joint name="joint1_motor" type="continuous">' in flexible
    assert 'r^2 J_m = 0.0103 at joint joint1_motor' in flexible
    odd = urdf_from_model(mujoco.MjModel.from_xml_string(ODD_MJCF))
    assert 'geom egg (ellipsoid): URDF has no such shape; left out' in odd
    assert 'the world body geoms (floor) are the environment' in odd
    two_link = robot_urdf('two_link_arm')
    assert 'name="wall"' not in two_link  # the drawn wall is the environment's
    assert '<mechanicalReduction>100.0</mechanicalReduction>' in two_link


def test_a_payload_lands_on_the_tool():
    pmodel = pinocchio_model(robot_urdf('two_link_arm', {'payload': 0.5}))
    # link2 and the tool welded to it: 0.6 kg + 0.001 kg + the payload
    assert pmodel.inertias[pmodel.getJointId('joint2')].mass == pytest.approx(1.101, abs=1e-12)


@pytest.mark.parametrize('mjcf,message', [
    ('<body name="b"><joint name="j" type="ball"/><geom size="0.1"/></body>',
     "joint 'j': a mjJNT_BALL joint has no URDF counterpart"),
    ('<body name="b"><joint name="j" type="slide"/><geom size="0.1"/></body>',
     "joint 'j': an unlimited slide has no URDF counterpart"),
    ('<body name="b"><joint name="j" ref="0.1"/><geom size="0.1"/></body>',
     "joint 'j': ref != 0"),
    ('<body name="b"><joint name="j"/><geom size="0.1"/><site name="b"/></body>',
     "site 'b': a link of that name exists already"),
    ('<body name="b"><joint/><geom size="0.1"/></body>', "body 'b': its joint 0 has no name"),
])
def test_what_urdf_cannot_hold_is_refused_with_the_reason(mjcf, message):
    model = mujoco.MjModel.from_xml_string(f'<mujoco><worldbody>{mjcf}</worldbody></mujoco>')
    with pytest.raises(ConfigError, match=message.replace('(', r'\(').replace('^', r'\^')):
        urdf_from_model(model)


def test_rpy_round_trips_near_gimbal_lock():
    rng = np.random.default_rng(3)
    for pitch in (np.pi / 2, -np.pi / 2, np.pi / 2 - 1e-9, 0.3):
        for _ in range(5):
            roll, yaw = rng.uniform(-np.pi, np.pi, 2)
            rotation = pin.rpy.rpyToMatrix(roll, pitch, yaw)
            again = pin.rpy.rpyToMatrix(*rotation_to_rpy(rotation))
            assert np.abs(again - rotation).max() < 1e-12


def test_the_command_line_prints_it(tmp_path):
    output = tmp_path / 'arm7.urdf'
    result = subprocess.run([sys.executable, '-m', 'robot_control.cli', 'urdf', 'arm7', '-o',
                             str(output)], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    assert output.read_text() == robot_urdf('arm7')
    printed = subprocess.run([sys.executable, '-m', 'robot_control.cli', 'urdf', 'two_link_arm'],
                             capture_output=True, text=True)
    assert printed.stdout == robot_urdf('two_link_arm')
    unknown = subprocess.run([sys.executable, '-m', 'robot_control.cli', 'urdf', 'r2d2'],
                             capture_output=True, text=True)
    assert unknown.returncode == 2 and "unknown robot 'r2d2'" in unknown.stderr
