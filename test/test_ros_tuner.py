"""The tuner node over a live lockstep graph: the controller's own node refuses, the same
proposals give the embedded tune's objectives (marker ``ros``)."""

from __future__ import annotations

import importlib.util
import json

import pytest

from conftest import HAVE_RCLPY
from test_tune import trials_of, tune, tune_file

HAVE_OPTUNA = importlib.util.find_spec('optuna') is not None
pytestmark = [pytest.mark.ros, pytest.mark.skipif(not HAVE_OPTUNA, reason='optuna not '
                                                  'installed (pip install .[tune])')]

if HAVE_RCLPY:
    from std_msgs.msg import String


def test_the_tuner_node_gives_the_embedded_objectives_for_the_same_proposals(ros_graph,
                                                                             tmp_path):
    from ros_harness import Collector
    path = tune_file(tmp_path, trials=4, seed=3)  # trial 1 is refused (k_i past eq 30)
    embedded = tmp_path / 'embedded'
    summary = tune(path, embedded)
    assert summary['counts']['refused'] >= 1 and summary['counts']['ok'] >= 2
    best = embedded / 'best.yaml'  # the written file starts the graph, as ros2 run takes it
    ros_graph.start('sim_bridge.node', '--params-file', str(best))
    ros_graph.start('robot_control.nodes.joint_pid_controller', '--params-file', str(best))
    reports = Collector(ros_graph, String, '/tuner/trials')
    over_ros = tmp_path / 'ros'
    tuner = ros_graph.start('robot_control.nodes.tuner', '-p', f'tune_file:={path}',
                            '-p', f'out:={over_ros}', '-p', f'proposals_from:={embedded}')
    ros_graph.spin_until(lambda: tuner.poll() is not None, 180, 'the tuner to finish')
    assert tuner.returncode == 0, ros_graph.log('tuner')
    ros_graph.spin_for(0.2)
    first, second = trials_of(embedded), trials_of(over_ros)
    assert len(second) == len(first) == 4
    for a, b in zip(first, second):
        assert b.params == a.params
        assert b.user_attrs['outcome'] == a.user_attrs['outcome']
        if a.user_attrs['outcome'] == 'refused':  # the node's own on-set callback said so
            assert b.user_attrs['reason'] == a.user_attrs['reason']
            assert 'runs' not in b.user_attrs
        else:
            assert b.values == pytest.approx(a.values, abs=1e-9, rel=0)
            assert b.user_attrs['constraint'] == a.user_attrs['constraint']
    assert [json.loads(m.data)['trial'] for m in reports.messages] == [0, 1, 2, 3]
    assert (over_ros / 'best.yaml').is_file()
