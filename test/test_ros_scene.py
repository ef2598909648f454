"""The robot as ROS's own tools see it, over real DDS (marker ``ros``): robot_state_publisher
takes our /robot_description and its TF equals sim_bridge's; the environment's markers are
published again when a parameter changes; the recorder's bag opens as a scene."""

from __future__ import annotations

import shutil
import subprocess

import numpy as np
import pytest
import yaml

from conftest import CONFIG, HAVE_RCLPY
from ros_harness import Collector, params, stamp_of
from scene_checks import check_scene_bag

pytestmark = pytest.mark.ros

if HAVE_RCLPY:
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState
    from std_msgs.msg import String
    from tf2_msgs.msg import TFMessage
    from visualization_msgs.msg import MarkerArray

    KEEP_ALL = QoSProfile(depth=10000, reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.VOLATILE)
    LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)

CONFIG_FILE = 'two_link_wall.yaml'
TICKS = 60  # compared: ticks 1..TICKS (robot_state_publisher ignores a zero stamp)


def _ns(stamp) -> int:
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def _transforms(messages) -> dict[tuple[int, str], object]:
    """(stamp, child frame) -> the transform."""
    return {(_ns(t.header.stamp), t.child_frame_id): t for m in messages for t in m.transforms}


def _difference(a, b) -> float:
    """The largest difference of translation and rotation (q and -q are one rotation)."""
    ta, tb = a.transform.translation, b.transform.translation
    qa = np.array([a.transform.rotation.x, a.transform.rotation.y, a.transform.rotation.z,
                   a.transform.rotation.w])
    qb = np.array([b.transform.rotation.x, b.transform.rotation.y, b.transform.rotation.z,
                   b.transform.rotation.w])
    assert a.header.frame_id == b.header.frame_id, (a, b)
    return max(abs(ta.x - tb.x), abs(ta.y - tb.y), abs(ta.z - tb.z),
               min(np.abs(qa - qb).max(), np.abs(qa + qb).max()))


@pytest.mark.skipif(shutil.which('ros2') is None, reason='no ros2 command')
def test_robot_state_publisher_takes_our_urdf_and_its_tf_equals_ours(ros_graph, tmp_path):
    """robot_state_publisher, given the URDF read from /robot_description and the true joint
    angles of ticks 1..TICKS (stamped, from the embedded run: the graph's own numbers),
    publishes the transforms sim_bridge published for those ticks to 1e-9, and the same
    static frames. Its topics are remapped beside ours. Then the environment's markers come
    again, moved, when wall.position is set."""
    from robot_control.runner import run
    from robot_control.scenario import load_scenario
    truth: dict[int, dict[str, float]] = {}

    def angles(plant, controller, k):
        truth[round(plant.time * 1e9)] = {
            j: float(plant.data.qpos[plant.model.jnt_qposadr[plant.model.joint(j).id]])
            for j in plant.description.joint_names}
    run(load_scenario(CONFIG / CONFIG_FILE), (TICKS + 1) * 0.001, on_tick=angles)
    urdf = Collector(ros_graph, String, '/robot_description', LATCHED)
    ours = Collector(ros_graph, TFMessage, '/tf', KEEP_ALL)
    ours_static = Collector(ros_graph, TFMessage, '/tf_static', LATCHED)
    environment = Collector(ros_graph, MarkerArray, '/sim_bridge/environment', LATCHED)
    ros_graph.start('sim_bridge.node', *params(CONFIG_FILE))
    ros_graph.start('robot_control.nodes.joint_pd_controller', *params(CONFIG_FILE))
    ros_graph.spin_until(lambda: urdf.last is not None and ours.messages and max(
        _ns(m.transforms[0].header.stamp) for m in ours.messages) >= TICKS * 1_000_000, 60,
        f'{TICKS} ticks of /tf')
    assert urdf.last.data.startswith('<?xml') and '<robot name="two_link_arm">' in urdf.last.data
    settings = tmp_path / 'rsp.yaml'
    settings.write_text(yaml.safe_dump({'robot_state_publisher': {'ros__parameters': {
        'robot_description': urdf.last.data, 'publish_frequency': 1000.0}}}))
    theirs = Collector(ros_graph, TFMessage, '/rsp/tf', KEEP_ALL)
    theirs_static = Collector(ros_graph, TFMessage, '/rsp/tf_static', LATCHED)
    log = open(ros_graph.logs / 'rsp-0.log', 'w')
    process = subprocess.Popen(
        ['ros2', 'run', 'robot_state_publisher', 'robot_state_publisher', '--ros-args',
         '--params-file', str(settings), '-r', 'joint_states:=/rsp/joint_states',
         '-r', '/tf:=/rsp/tf', '-r', '/tf_static:=/rsp/tf_static',
         '-r', 'robot_description:=/rsp/robot_description'],
        env=ros_graph.env, stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
    ros_graph.processes.append(('rsp', process))
    states = ros_graph.node.create_publisher(JointState, '/rsp/joint_states', KEEP_ALL)
    ros_graph.spin_until(lambda: states.get_subscription_count() > 0 and theirs_static.last,
                         30, 'robot_state_publisher to listen')
    stamps = sorted(truth)[1:TICKS + 1]
    for count, stamp in enumerate(stamps, 1):  # one at a time: its queue keeps only 10
        message = JointState(name=list(truth[stamp]), position=list(truth[stamp].values()))
        message.header.stamp.sec, message.header.stamp.nanosec = divmod(stamp, 1_000_000_000)
        states.publish(message)
        ros_graph.spin_until(lambda: len(theirs.messages) >= count, 10,
                             f"robot_state_publisher's /tf of t={stamp * 1e-9:.3f} s")
    expected, got = _transforms(ours.messages), _transforms(theirs.messages)
    assert {key[0] for key in got} == set(stamps)
    worst = max(_difference(got[key], expected[key]) for key in got)
    print(f'robot_state_publisher vs sim_bridge /tf: largest difference {worst:.3g}')
    assert worst <= 1e-9
    # (robot_state_publisher stamps its static frames with its clock, ours 0: by name)
    static_ours = {t.child_frame_id: t for t in ours_static.last.transforms}
    static_theirs = {t.child_frame_id: t for t in theirs_static.last.transforms}
    assert set(static_theirs) == set(static_ours) == {'tool', 'ft_site'}
    assert max(_difference(static_theirs[k], static_ours[k]) for k in static_ours) <= 1e-9
    # the environment: drawn again where the parameter puts the wall
    wall = next(m for m in environment.last.markers if m.ns == 'wall')
    assert wall.pose.position.x - wall.scale.x / 2 == pytest.approx(0.47)
    assert ros_graph.set_parameter('sim_bridge', 'wall.position', 0.5).successful
    ros_graph.spin_until(lambda: next(m for m in environment.last.markers if m.ns == 'wall')
                         .pose.position.x > 0.5, 10, 'the wall drawn at 0.5 m')
    assert stamp_of(environment.last.markers[1]) > 0.0  # stamped when it changed


def test_the_recorders_bag_opens_as_a_scene(ros_graph, tmp_path):
    """Our recorder with its default topics, started before the graph: the URDF, the plant
    description, /tf of every tick, /tf_static, the markers (scene_checks)."""
    bag = tmp_path / 'scene.mcap'
    recorder = ros_graph.start('robot_control.nodes.recorder', '-p', f'output:={bag}')
    ros_graph.wait_for_node('recorder')
    states = Collector(ros_graph, JointState, '/joint_states', KEEP_ALL)
    ros_graph.start('sim_bridge.node', *params(CONFIG_FILE))
    ros_graph.start('robot_control.nodes.joint_pd_controller', *params(CONFIG_FILE))
    ros_graph.spin_until(lambda: states.last_stamp() >= 0.2, 60, '0.2 s of sim time')
    ros_graph.pause(seen_by=states)  # every message of the last tick out
    ros_graph.spin_for(0.5)
    assert ros_graph.stop(recorder) in (0, -2), ros_graph.log('recorder')
    found = check_scene_bag(bag, CONFIG / CONFIG_FILE)
    assert len({_ns(m.header.stamp) for m in found['/joint_states']}) >= 200
