"""Shared fixtures; the ``ros`` marker skips cleanly where rclpy is absent."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
CONFIG = REPO / 'config'
DATA = Path(__file__).resolve().parent / 'data'

# a user's package with its own pytest configuration (it enables robot_control's bag plugin):
# run on its own, by test/test_testing_example_package.py, never collected with this suite
collect_ignore = ['example_user_package']

HAVE_RCLPY = importlib.util.find_spec('rclpy') is not None
# `ros2 bag` (rosbag2 with its Python front end); a minimal ROS install may lack it
HAVE_ROSBAG2 = HAVE_RCLPY and all(importlib.util.find_spec(m) is not None
                                  for m in ('ros2bag', 'rosbag2_py'))
if HAVE_RCLPY:  # any rclpy this test process starts stays on loopback (see ros_harness)
    import os

    from ros_harness import ROS_ENV
    os.environ.update(ROS_ENV)


def cli_error(capsys, argv, code: int = 2) -> str:
    """Run ``robot-control argv``: it must exit ``code`` with exactly one line on stderr,
    ``robot-control: error: ...``, and no traceback; the line."""
    from robot_control.cli import main
    assert main(argv) == code
    captured = capsys.readouterr()
    assert 'Traceback' not in captured.err
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith('robot-control: error: '), captured.err
    return lines[0]


def pytest_configure(config: pytest.Config) -> None:
    config.addinivalue_line('markers', 'ros: needs rclpy and a ROS 2 Jazzy environment')
    config.addinivalue_line('markers', 'rosbag2: needs `ros2 bag` (rosbag2) as well')
    config.addinivalue_line('markers', 'gl: renders with MuJoCo offscreen (EGL or OSMesa); '
                            'skips, saying what to install, where none works')


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    no_ros = pytest.mark.skip(reason='rclpy not importable: source /opt/ros/jazzy/setup.bash')
    no_bag = pytest.mark.skip(reason='rosbag2 (ros2 bag) not installed in this ROS 2')
    for item in items:
        if 'ros' in item.keywords and not HAVE_RCLPY:
            item.add_marker(no_ros)
        elif 'rosbag2' in item.keywords and not HAVE_ROSBAG2:
            item.add_marker(no_bag)


def pytest_terminal_summary(terminalreporter, exitstatus, config) -> None:
    """Say how many ROS tests were skipped for want of rclpy (CI prints this)."""
    skipped = terminalreporter.stats.get('skipped', [])
    ros = [r for r in skipped if 'ros' in getattr(r, 'keywords', {})]
    if HAVE_RCLPY:
        terminalreporter.write_line('ROS tests: rclpy available, none skipped for want of it')
        bags = [r for r in ros if 'rosbag2' in getattr(r, 'keywords', {})]
        terminalreporter.write_line(f'rosbag2 tests skipped (no ros2 bag): {len(bags)}'
                                    if not HAVE_ROSBAG2 else
                                    'rosbag2 tests: ros2 bag available, none skipped')
    else:
        terminalreporter.write_line(f'ROS tests skipped (no rclpy): {len(ros)}')
    tune = [r for r in skipped if 'optuna not installed' in str(getattr(r, 'longrepr', ''))]
    if tune:
        terminalreporter.write_line(f'tune tests skipped (no optuna): {len(tune)}')
    gl = [r for r in skipped if 'gl' in getattr(r, 'keywords', {})]
    if gl:
        terminalreporter.write_line(f'video tests skipped (no offscreen OpenGL): {len(gl)}')


@pytest.fixture
def ros_graph(tmp_path):
    """A private ROS 2 domain for one test, cleaned up whatever happens."""
    from ros_harness import RosGraph
    graph = RosGraph(tmp_path)
    try:
        yield graph
    finally:
        graph.close()
