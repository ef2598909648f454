"""Shared fixtures; the ``ros`` marker skips cleanly where rclpy is absent."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
CONFIG = REPO / 'config'
DATA = Path(__file__).resolve().parent / 'data'

HAVE_RCLPY = importlib.util.find_spec('rclpy') is not None
if HAVE_RCLPY:  # any rclpy this test process starts stays on loopback (see ros_harness)
    import os

    from ros_harness import ROS_ENV
    os.environ.update(ROS_ENV)


def pytest_configure(config: pytest.Config) -> None:
    config.addinivalue_line('markers', 'ros: needs rclpy and a ROS 2 Jazzy environment')


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    if HAVE_RCLPY:
        return
    skip = pytest.mark.skip(reason='rclpy not importable: source /opt/ros/jazzy/setup.bash')
    for item in items:
        if 'ros' in item.keywords:
            item.add_marker(skip)


def pytest_terminal_summary(terminalreporter, exitstatus, config) -> None:
    """Say how many ROS tests were skipped for want of rclpy (CI prints this)."""
    skipped = terminalreporter.stats.get('skipped', [])
    ros = [r for r in skipped if 'ros' in getattr(r, 'keywords', {})]
    if HAVE_RCLPY:
        terminalreporter.write_line('ROS tests: rclpy available, none skipped for want of it')
    else:
        terminalreporter.write_line(f'ROS tests skipped (no rclpy): {len(ros)}')


@pytest.fixture
def ros_graph(tmp_path):
    """A private ROS 2 domain for one test, cleaned up whatever happens."""
    from ros_harness import RosGraph
    graph = RosGraph(tmp_path)
    try:
        yield graph
    finally:
        graph.close()
