"""The robot as ROS's viewers see it: /tf from the true state, the fixed frames, the
environment's markers, and the embedded runner's bags that hold them (no ROS needed)."""

from __future__ import annotations

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from conftest import CONFIG, DATA
from robot_control import messages as msgs
from robot_control.bag_blocks import cdr
from robot_control.runner import run
from robot_control.scenario import load_scenario
from scene_checks import check_scene_bag
from sim_bridge.plant import Plant
from sim_bridge.robots import ROBOTS
from test_urdf import pinocchio_configuration, random_configuration


@pytest.mark.parametrize('robot', list(ROBOTS))
def test_tf_composes_to_mujocos_link_poses_and_equals_the_urdfs_kinematics(robot):
    """At 100 random configurations each moving transform is the URDF's joint transform
    (Pinocchio's reader, parent to child) to 1e-9, and chained from world every link lands
    on MuJoCo's own pose of its body."""
    plant = Plant({'robot': robot})
    urdf = plant.announcements()[msgs.TOPIC_ROBOT_DESCRIPTION][1]['data']
    model = pin.buildModelFromXML(urdf)
    data = model.createData()
    rng = np.random.default_rng(24)
    statics = {t.child: (t.parent, pin.SE3(pin.Quaternion(t.rotation[3], *t.rotation[:3])
                                           .toRotationMatrix(), np.array(t.translation)))
               for t in plant.frames.static}
    worst = 0.0
    for _ in range(100):
        qpos = random_configuration(plant.model, rng)
        plant.data.qpos[:] = qpos
        values = plant.link_transforms().reshape(-1, 7)
        mujoco.mj_kinematics(plant.model, plant.data)  # MuJoCo's own link poses
        pin.framesForwardKinematics(model, data, pinocchio_configuration(model, plant.model,
                                                                         qpos))
        world = {'world': pin.SE3.Identity()}
        for (parent, child), v in zip(plant.frames.moving, values):
            relative = pin.SE3(pin.Quaternion(v[6], *v[3:6]).toRotationMatrix(), v[:3])
            expected = data.oMf[model.getFrameId(parent)].inverse() * \
                data.oMf[model.getFrameId(child)]
            worst = max(worst, float(np.abs((expected.inverse() * relative).homogeneous
                                            - np.eye(4)).max()))
            if parent not in world:  # (a welded base: world -> base is static)
                above, pose = statics[parent]
                world[parent] = world[above] * pose
            world[child] = world[parent] * relative
            body = plant.model.body(child).id
            worst = max(worst, float(np.abs(world[child].translation
                                            - plant.data.xpos[body]).max()),
                        float(np.abs(world[child].rotation
                                     - plant.data.xmat[body].reshape(3, 3)).max()))
    assert worst <= 1e-9


@pytest.mark.parametrize('robot', ['two_link_arm', 'arm7', 'flexible_joint'])
def test_the_joint_angle_form_equals_mujocos_kinematics_form(robot):
    """The two ways Frames computes /tf (from the angles; from MuJoCo's xpos and xquat, for
    models whose joints are not one at each body's origin) agree to 1e-12."""
    plant = Plant({'robot': robot})
    rng = np.random.default_rng(7)
    assert plant.frames.from_angles
    for _ in range(20):
        plant.data.qpos[:] = random_configuration(plant.model, rng)
        fast = plant.link_transforms()
        plant.frames.from_angles = False
        read = plant.link_transforms()
        plant.frames.from_angles = True
        assert np.abs(fast - read).max() <= 1e-12


def test_recording_the_frames_changes_no_number_of_the_run(tmp_path):
    """Reading the links' poses (MuJoCo's kinematics run again between two steps) leaves the
    run bit for bit what it is unrecorded."""
    scenario = load_scenario(CONFIG / 'two_link_wall.yaml')
    plain = run(scenario, 0.2)
    recorded = run(scenario, 0.2, record=tmp_path / 'scene.mcap')
    assert np.array_equal(np.asarray(plain.position), np.asarray(recorded.position))
    assert np.array_equal(np.asarray(plain.wrench), np.asarray(recorded.wrench))


@pytest.mark.parametrize('config', ['two_link_wall.yaml', 'flexible_state_feedback.yaml',
                                    'two_link_planned.yaml'])
def test_the_embedded_runners_bag_opens_as_a_scene(tmp_path, config):
    from robot_control.replay import replay
    bag = tmp_path / 'scene.mcap'
    run(load_scenario(CONFIG / config), 0.05, record=bag)
    found = check_scene_bag(bag, CONFIG / config)
    assert len(found[msgs.TOPIC_TF]) == len(found[msgs.TOPIC_JOINT_STATES]) == 50
    report = replay(bag, CONFIG / config)  # the new topics are no obstacle to replay
    assert report.ok and report.ticks == 50, report.lines()


def test_publish_tf_false_leaves_the_frames_to_robot_state_publisher(tmp_path):
    from scene_checks import read_topics
    scenario = load_scenario(CONFIG / 'two_link_wall.yaml')
    scenario.sim['publish_tf'] = False
    bag = tmp_path / 'no_tf.mcap'
    run(scenario, 0.01, record=bag)
    found = read_topics(bag, {msgs.TOPIC_TF, msgs.TOPIC_TF_STATIC, msgs.TOPIC_JOINT_STATES,
                              msgs.TOPIC_ROBOT_DESCRIPTION})
    assert not found[msgs.TOPIC_TF] and not found[msgs.TOPIC_TF_STATIC]
    assert found[msgs.TOPIC_ROBOT_DESCRIPTION] and len(found[msgs.TOPIC_JOINT_STATES]) == 10


def test_the_per_tick_tf_and_arrow_bytes_are_the_ros2_encoders():
    """sim_bridge splices the stamp into each transform's header and the values into a
    template (robot_control.wire): the same bytes as the encoder writes."""
    from robot_control import wire
    from sim_bridge.markers import WRENCH_SCALE, wrench_marker
    plant = Plant({'robot': 'arm7'})
    plant.data.qpos[:] = np.linspace(-1.0, 1.0, plant.model.nq)
    values = plant.link_transforms()
    frames = plant.frames.moving
    encoder = wire.ShapedEncoder(msgs.TF_MESSAGE)
    for t in (0.0, 1.234567891, 12.5):
        stamp = msgs.nanoseconds(t)
        got = encoder.encode(None, stamp, (values,), lambda: msgs.tf_message(0.0, frames, values))
        assert got == cdr(msgs.TF_MESSAGE, msgs.tf_message(t, frames, values))
        wrench = np.array([1.5, -2.0, 3.25, 0.1, 0.2, 0.3])
        arrow = wire.ShapedEncoder(msgs.MARKER).encode(
            None, stamp, (WRENCH_SCALE * wrench[:3],), lambda: wrench_marker(0.0, 'ft_site',
                                                                            wrench))
        assert arrow == cdr(msgs.MARKER, wrench_marker(t, 'ft_site', wrench))


def test_the_environment_is_drawn_where_the_plant_puts_it():
    plant = Plant({'robot': 'two_link_arm', 'wall.enabled': True, 'wall.position': 0.4,
                   'table.enabled': True, 'table.height': -0.1, 'rail.enabled': True,
                   'push.force': [0.0, 0.0, -5.0], 'push.start_time': 0.2,
                   'scene': 'two_link_obstacles'})
    markers = plant.environment_markers()['markers']
    assert markers[0]['action'] == 3  # DELETEALL: nothing stale stays when re-published
    by_ns = {}
    for m in markers[1:]:
        by_ns.setdefault(m['ns'].split('/')[0], []).append(m)
    assert set(by_ns) == {'wall', 'table', 'rail', 'push', 'obstacle'}
    wall, = by_ns['wall']
    assert wall['pose']['position']['x'] - wall['scale']['x'] / 2 == pytest.approx(0.4)
    table, = by_ns['table']
    assert table['pose']['position']['z'] + table['scale']['z'] / 2 == pytest.approx(-0.1)
    arrow = by_ns['push'][0]
    tip = np.array([arrow['points'][1][k] - arrow['points'][0][k] for k in 'xyz'])
    assert tip / np.linalg.norm(tip) == pytest.approx([0.0, 0.0, -1.0])
    names = {o.name for o in plant.obstacles}
    assert {m['ns'].split('/', 1)[1] for m in by_ns['obstacle']} == names
    for message in markers:  # every marker encodes (a MarkerArray the bag holds)
        assert message['header']['frame_id'] == 'world'
    cdr(msgs.MARKER_ARRAY, {'markers': markers})


def test_the_foxglove_layout_names_what_the_two_link_wall_bag_holds(tmp_path):
    """docs/foxglove_layout.json: a 3D panel on the URDF topic and the markers, plots of the
    joint error, the voltages and the force -- every topic it names is in the bag."""
    import json
    import re

    from conftest import REPO
    from scene_checks import read_topics
    layout = json.loads((REPO / 'docs' / 'foxglove_layout.json').read_text())
    panels = layout['configById']
    assert {name.split('!')[0] for name in panels} == {'3D', 'Plot'}
    named = set(panels['3D!scene']['topics'])
    named |= {layer['topic'] for layer in panels['3D!scene']['layers'].values()
              if 'topic' in layer}
    for name, panel in panels.items():
        for path in panel.get('paths', ()):
            named.add(re.match(r'(/[\w/]+?)\.', path['value']).group(1))
    bag = tmp_path / 'wall.mcap'
    run(load_scenario(CONFIG / 'two_link_wall.yaml'), 0.01, record=bag)
    found = read_topics(bag, named)
    assert all(found[topic] for topic in named), [t for t in named if not found[t]]
    state = found['/joint_pd_controller/state'][0]
    assert list(state.name[:2]) == ['error.0', 'error.1']  # what the error plot shows


SLIDE_AND_HINGE = '''
<mujoco>
  <worldbody>
    <body name="cart" pos="0.1 0.2 0.3" quat="0.9 0.1 0.3 0.2">
      <joint name="rail" type="slide" axis="0.3 0.4 0.5" range="-1 1"/>
      <geom type="box" size="0.1 0.1 0.1" mass="1"/>
      <body name="pole" pos="0 0.1 0.2" quat="0.7 0.1 0 0.7">
        <joint name="swing" type="hinge" axis="1 0 0.5"/>
        <geom type="capsule" fromto="0 0 0 0 0 0.5" size="0.02" mass="0.5"/>
        <body name="wobbly">
          <joint name="twist" type="hinge" pos="0 0 0.1" axis="0 1 0"/>
          <geom type="sphere" size="0.05" mass="0.1"/>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>
'''


def test_a_slide_and_a_joint_off_the_bodys_origin_are_placed_as_mujoco_places_them():
    """A slide takes the joint-angle form; a joint anchored off its body's origin makes the
    model's frames come from MuJoCo's kinematics: either way the links land on MuJoCo's."""
    from sim_bridge.frames import Frames
    model = mujoco.MjModel.from_xml_string(SLIDE_AND_HINGE)
    data = mujoco.MjData(model)
    rng = np.random.default_rng(3)
    for drop in (False, True):  # with and without the off-origin joint
        frames = Frames(model)
        if drop:  # (only the first two bodies: slide and hinge at their origins)
            frames._children, frames._parents = frames._children[:2], frames._parents[:2]
            frames.moving = frames.moving[:2]
            assert frames._linear_in_the_angles(model, list(frames._children))
            frames.from_angles = True
        else:
            assert not frames.from_angles
        for _ in range(10):
            data.qpos[:] = rng.uniform(-1.0, 1.0, model.nq)
            values = frames.values(model, data).reshape(-1, 7)
            mujoco.mj_kinematics(model, data)
            for (parent, child), v in zip(frames.moving, values):
                p, c = model.body(parent).id, model.body(child).id
                rotation = data.xmat[p].reshape(3, 3)
                expected = rotation.T @ (data.xpos[c] - data.xpos[p])
                assert np.abs(v[:3] - expected).max() <= 1e-12
                got = np.zeros(9)
                mujoco.mju_quat2Mat(got, np.r_[v[6], v[3:6]])
                assert np.abs(rotation @ got.reshape(3, 3) - data.xmat[c].reshape(3, 3)
                              ).max() <= 1e-12


def test_the_plant_description_is_read_from_new_bags_and_from_old_ones(tmp_path):
    """A bag of ours names its plant on /sim_bridge/plant_description; one written before
    the URDF took /robot_description carries the JSON there: both are read."""
    from robot_control.bag import BagWriter, plant_description_of_bag
    from robot_control.model import description_to_json
    bag = tmp_path / 'new.mcap'
    run(load_scenario(CONFIG / 'two_link_wall.yaml'), 0.01, record=bag)
    plant = Plant(load_scenario(CONFIG / 'two_link_wall.yaml').sim)
    assert plant_description_of_bag(bag) == plant.description
    old = tmp_path / 'old.mcap'
    with BagWriter(old) as writer:
        writer.add_topic(msgs.TOPIC_ROBOT_DESCRIPTION, msgs.STRING)
        writer.write(msgs.TOPIC_ROBOT_DESCRIPTION,
                     msgs.string(description_to_json(plant.description)), 0)
    assert plant_description_of_bag(old) == plant.description
    legacy = DATA / 'legacy_single_link_pd_before_urdf.mcap'  # a golden made before issue 24
    assert plant_description_of_bag(legacy) is None  # neither topic
    assert plant_description_of_bag(DATA / 'golden_single_link_pd.mcap') == Plant(
        load_scenario(CONFIG / 'single_link_step.yaml').sim).description
