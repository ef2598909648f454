"""The ROS user's path: colcon build, ros2 run, ros2 launch (marker ``ros``)."""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from conftest import HAVE_ROSBAG2, REPO

pytestmark = pytest.mark.ros


@pytest.fixture(scope='module')
def workspace(tmp_path_factory):
    """The package built with colcon into a temporary install space."""
    # colcon of the interpreter running the tests, so the installed node scripts run on a
    # Python that has mujoco and pinocchio (a system colcon would give them the system python)
    own = Path(sys.executable).with_name('colcon')
    colcon = str(own) if own.exists() else shutil.which('colcon')
    assert colcon, 'colcon not found (pip install colcon-common-extensions)'
    root = tmp_path_factory.mktemp('ws')
    result = subprocess.run([colcon, 'build', '--base-paths', str(REPO), '--build-base',
                             str(root / 'build'), '--install-base', str(root / 'install'),
                             '--event-handlers', 'console_direct-'], cwd=root,
                            capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stdout + result.stderr
    return root


def ros_shell(workspace, command: str, domain: int) -> subprocess.Popen:
    from ros_harness import ROS_ENV
    env = {**os.environ, **ROS_ENV, 'ROS_DOMAIN_ID': str(domain),
           'ROS_LOG_DIR': str(workspace / 'log'),
           # `ros2` runs on the first python3 of PATH: the test's own (with ROS's PyPI needs)
           'PATH': f'{Path(sys.executable).parent}{os.pathsep}{os.environ["PATH"]}'}
    script = f'source {workspace}/install/setup.bash && exec {command}'
    return subprocess.Popen(['bash', '-c', script], cwd=workspace, env=env, text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            start_new_session=True)


def test_colcon_installs_executables_config_and_launch_files(workspace):
    install = workspace / 'install' / 'robot_control'
    for executable in ('sim_bridge', 'recorder', 'joint_pd_controller', 'joint_pid_controller',
                       'state_feedback_controller', 'player', 'robot-control'):
        assert (install / 'lib' / 'robot_control' / executable).exists(), executable
    share = install / 'share' / 'robot_control'
    assert (share / 'config' / 'pid_step.yaml').exists()
    assert (share / 'launch' / 'sim.launch.py').exists()
    assert (share / 'package.xml').exists()


def test_ros2_launch_runs_a_scenario_and_records_a_bag_that_replays_exactly(workspace):
    from ros_harness import next_domain

    from robot_control.bag import read_bag
    from robot_control.errors import BagError
    from robot_control.replay import replay
    bag = workspace / 'launch.mcap'
    launch = ros_shell(workspace, f'ros2 launch robot_control sim.launch.py scenario:=pid_step '
                       f'record:=true bag:={bag} rsp:=true', next_domain())
    deadline = time.monotonic() + 120
    recorded = 0.0  # the bag is complete after every chunk: wait for sim time, not wall time
    try:
        while recorded < 1.0 and time.monotonic() < deadline and launch.poll() is None:
            time.sleep(0.5)
            # a live bag: complete chunks only, no summary until the recorder closes; written
            # as launch.mcap.partial-PID until then (the recorder renames it once complete)
            live = next(iter(sorted(workspace.glob(f'{bag.name}.partial-*'))), bag)
            try:
                states = read_bag(live).topic('/joint_states')
            except (BagError, FileNotFoundError):  # not there yet, or no chunk finished yet
                continue
            recorded = states[-1].stamp_ns * 1e-9 if states else 0.0
    finally:  # whatever happens, the launch and its nodes go
        os.killpg(launch.pid, signal.SIGINT)
        try:
            output, _ = launch.communicate(timeout=30)
        except subprocess.TimeoutExpired:
            os.killpg(launch.pid, signal.SIGKILL)
            output, _ = launch.communicate(timeout=30)
    assert recorded >= 1.0, output[-3000:]
    assert 'controlling single_link' in output, output[-3000:]
    assert 'process has died' not in output, output[-3000:]
    contents = read_bag(bag)
    assert contents.summary and not contents.truncated, contents.problem  # closed on SIGINT
    assert contents.topic('/joint_states')[0].stamp_ns == 0  # recorded from the first step on
    report = replay(bag, REPO / 'config' / 'pid_step.yaml')
    assert report.ok and report.ticks >= 1000, report.lines()
    # rsp:=true: robot_state_publisher draws the robot from joint_states (at its 20 Hz of
    # stamps), sim_bridge's own /tf (every tick) is off; the URDF is in the bag
    from scene_checks import read_topics
    scene = read_topics(bag, {'/tf', '/robot_description'})
    assert scene['/robot_description'] and scene['/robot_description'][0].data.startswith(
        '<?xml'), output[-3000:]
    assert 0 < len(scene['/tf']) < report.ticks / 10, len(scene['/tf'])
    assert {t.child_frame_id for m in scene['/tf'] for t in m.transforms} == {'link1'}
    assert (report.skipped, report.duplicates, report.unpaired, report.repeats,
            report.missing_topics) == ({}, {}, {}, {}, ()), report.lines()
    if HAVE_ROSBAG2:  # the recorder node's bag, as ros2 bag sees it
        info = ros_shell(workspace, f'ros2 bag info {bag}', next_domain())
        output, _ = info.communicate(timeout=60)
        assert info.returncode == 0 and 'ROS Distro: jazzy' in ' '.join(output.split()), output


@pytest.mark.rosbag2
def test_ros2_bag_info_and_play_accept_the_embedded_bag(workspace, tmp_path):
    """The embedded runner's bag is a ROS 2 bag: ros2 bag info lists it, play publishes it."""
    from ros_harness import next_domain

    from robot_control.runner import run
    from robot_control.scenario import load_scenario
    bag = tmp_path / 'embedded.mcap'
    run(load_scenario(REPO / 'config' / 'two_link_wall.yaml'), 0.2, record=bag)
    info = ros_shell(workspace, f'ros2 bag info {bag}', next_domain())
    output, _ = info.communicate(timeout=60)
    assert info.returncode == 0, output
    text = ' '.join(output.split())  # whitespace-insensitive
    assert 'Messages: 1604' in text, output  # 8 topics x 200 ticks, 4 latched once
    assert 'ROS Distro: jazzy' in text, output  # (the rosbag2 metadata record)
    for line in ('/joint_states | Type: sensor_msgs/msg/JointState | Count: 200',
                 '/wrench | Type: geometry_msgs/msg/WrenchStamped | Count: 200',
                 '/tf | Type: tf2_msgs/msg/TFMessage | Count: 200',
                 '/robot_description | Type: std_msgs/msg/String | Count: 1'):
        assert line in text, output
    play = ros_shell(workspace, f'ros2 bag play {bag}', next_domain())
    output, _ = play.communicate(timeout=60)
    assert play.returncode == 0, output


@pytest.mark.rosbag2
def test_ros2_bag_info_opens_a_bag_recovered_after_a_crash(workspace, tmp_path):
    from ros_harness import next_domain

    from robot_control.bag import recover_bag
    from robot_control.runner import run
    from robot_control.scenario import load_scenario
    bag = tmp_path / 'whole.mcap'
    run(load_scenario(REPO / 'config' / 'pid_step.yaml'), 0.3, record=bag)
    crashed = tmp_path / 'crashed.mcap'  # what kill -9 leaves: the chunks, no summary
    crashed.write_bytes(bag.read_bytes()[:int(bag.stat().st_size * 0.7)])
    written, _ = recover_bag(crashed, tmp_path / 'recovered.mcap')
    info = ros_shell(workspace, f'ros2 bag info {tmp_path / "recovered.mcap"}', next_domain())
    output, _ = info.communicate(timeout=60)
    assert info.returncode == 0, output
    assert f'Messages: {written}' in ' '.join(output.split()), output
    assert 'ROS Distro: jazzy' in ' '.join(output.split()), output
