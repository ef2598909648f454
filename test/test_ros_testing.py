"""The example user package under colcon, and the live recipe (marker ``ros``).

robot_control and a copy of test/example_user_package are built with colcon into a temporary
workspace; ``colcon test`` runs the package's bag replay tests (and fails them on a changed
gain); ``launch_test`` runs docs/examples/live_replay_launch_test.py against the package's
controller node: record on the graph, assert on the bag.
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import REPO

pytestmark = pytest.mark.ros

EXAMPLE = REPO / 'test' / 'example_user_package'
RECIPE = REPO / 'docs' / 'examples' / 'live_replay_launch_test.py'


def example_controller() -> type:
    """The example package's controller class, imported from its source."""
    sys.path.insert(0, str(EXAMPLE))
    try:
        from my_lab_controllers.friction_pd import FrictionCompensatedPD
    finally:
        sys.path.remove(str(EXAMPLE))
    return FrictionCompensatedPD


def colcon() -> str:
    """colcon of the interpreter running the tests (its node scripts then run on a Python
    with mujoco and pinocchio)."""
    own = Path(sys.executable).with_name('colcon')
    found = str(own) if own.exists() else shutil.which('colcon')
    assert found, 'colcon not found (pip install colcon-common-extensions)'
    return found


def in_workspace(root: Path, command: str, timeout: float = 300.0,
                 env: dict[str, str] | None = None) -> subprocess.CompletedProcess:
    """``command`` in bash with the workspace sourced, on a private loopback DDS domain;
    the whole process group is killed if it outlives ``timeout``."""
    from ros_harness import ROS_ENV, next_domain
    environment = {**os.environ, **ROS_ENV, 'ROS_DOMAIN_ID': str(next_domain()),
                   'ROS_LOG_DIR': str(root / 'log'),
                   'PATH': f'{Path(sys.executable).parent}{os.pathsep}{os.environ["PATH"]}',
                   **(env or {})}
    setup = root / 'install' / 'setup.bash'
    script = (f'source {setup} && ' if setup.exists() else '') + command
    process = subprocess.Popen(['bash', '-c', script], cwd=root, env=environment, text=True,
                               stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                               start_new_session=True)
    try:
        output, _ = process.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.killpg(process.pid, signal.SIGKILL)
        output, _ = process.communicate(timeout=30)
        raise AssertionError(f'{command} still running after {timeout:g} s:\n{output[-3000:]}')
    return subprocess.CompletedProcess(command, process.returncode, output)


@pytest.fixture(scope='module')
def workspace(tmp_path_factory):
    """robot_control and my_lab_controllers (a copy, as a lab's src/ holds it), built."""
    root = tmp_path_factory.mktemp('lab_ws')
    shutil.copytree(EXAMPLE, root / 'src' / 'my_lab_controllers',
                    ignore=shutil.ignore_patterns('__pycache__'))
    result = in_workspace(root, f'{colcon()} build --base-paths {REPO} src --build-base build '
                          '--install-base install --event-handlers console_direct-')
    assert result.returncode == 0, result.stdout[-3000:]
    return root


def colcon_test(root: Path) -> subprocess.CompletedProcess:
    """``colcon test`` of the example package (exit 1 on a failed test)."""
    return in_workspace(root, f'{colcon()} test --base-paths {REPO} src --build-base build '
                        '--install-base install --packages-select my_lab_controllers '
                        '--event-handlers console_direct+ --return-code-on-test-failure')


def test_colcon_test_runs_the_replay_tests_and_a_changed_gain_fails_them(workspace):
    test = colcon_test(workspace)
    assert test.returncode == 0, test.stdout[-3000:]
    assert 'test/test_replays.py ..' in test.stdout and '2 passed' in test.stdout, \
        test.stdout[-3000:]
    params = workspace / 'src' / 'my_lab_controllers' / 'config' / 'sine.yaml'
    original = params.read_text()
    params.write_text(original.replace('kd: [0.05]', 'kd: [0.06]'))
    try:
        test = colcon_test(workspace)
        result = in_workspace(workspace, f'{colcon()} test-result --test-result-base build')
    finally:
        params.write_text(original)
    assert 'FAILED test/test_replays.py::test_bag_replays_through_our_controller[sine]' in \
        test.stdout, test.stdout[-3000:]
    bag = workspace / 'src' / 'my_lab_controllers' / 'test' / 'bags' / 'sine.mcap'
    assert (f'{bag} does not replay through FrictionCompensatedPD (as joint_pd_controller) '
            f'with {params} (150 ticks replayed):') in test.stdout, test.stdout[-3000:]
    # kd acts once the link moves: from the second tick after t = 0
    assert ('first difference on /motor_voltage at tick 2 (t=0.002000 s), joint1: recorded '
            '0.631855885, replayed 0.631702486') in test.stdout, test.stdout[-3000:]
    assert test.returncode != 0
    assert result.returncode != 0 and '2 tests, 0 errors, 1 failure' in result.stdout, \
        result.stdout


def test_the_live_recipe_records_on_the_graph_and_asserts_on_the_bag(workspace, tmp_path):
    run = in_workspace(workspace, f'{sys.executable} -m launch_testing.launch_test {RECIPE}',
                       timeout=240, env={'LIVE_REPLAY_BAG_DIR': str(tmp_path)})
    assert run.returncode == 0, run.stdout[-4000:]
    for test in ('test_the_recorder_takes_the_run', 'test_every_node_exited_cleanly',
                 'test_the_bag_replays_through_the_controller'):  # (ran; exit 0: passed)
        assert f'{test} (live_replay_launch_test.' in run.stdout, run.stdout[-4000:]
    assert 'Ran 1 test' in run.stdout and 'Ran 2 tests' in run.stdout, run.stdout[-4000:]
    assert 'process started' in run.stdout and 'friction_pd_controller' in run.stdout
    # the assertion has teeth: the graph's bag does not replay through other gains
    from robot_control.runner import run_parameters
    from robot_control.scenario import load_scenario
    from robot_control.testing import BagReplayError, assert_bag_replays
    bag = tmp_path / 'live.mcap'
    params = load_scenario(workspace / 'install' / 'my_lab_controllers' / 'share' /
                           'my_lab_controllers' / 'config' / 'step.yaml')
    law = example_controller()
    assert_bag_replays(bag, params, controller=law)  # (the recipe's own check, again)
    with pytest.raises(BagReplayError, match='first difference on /motor_voltage at tick'):
        assert_bag_replays(bag, run_parameters(params, controller={'kp': [24.0]}),
                           controller=law, output_dir=tmp_path)
