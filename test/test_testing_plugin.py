"""The robot_control_bags pytest plugin: inert unless enabled; the example user package's
replay tests pass, fail with the message on a changed gain, and --update-goldens rewrites.

Each case runs pytest in a subprocess, in a folder with its own configuration, as a user's
package runs it.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import REPO

EXAMPLE = REPO / 'test' / 'example_user_package'
DOCS = REPO / 'docs' / 'examples'
UNRELATED = '''
import pytest


@pytest.fixture
def answer():
    return 42


@pytest.mark.parametrize('n', [1, 2])
def test_unrelated(answer, n):
    assert answer * n > 0
'''


def pytest_in(folder: Path, *args: str) -> subprocess.CompletedProcess:
    """``python -m pytest ARGS`` in ``folder`` (no cache written there)."""
    env = {k: v for k, v in os.environ.items() if not k.startswith('PYTEST_')}
    return subprocess.run([sys.executable, '-m', 'pytest', '-p', 'no:cacheprovider', *args],
                          cwd=folder, env=env, capture_output=True, text=True, timeout=300)


def comparable(output: str) -> str:
    """pytest's output without what differs between two runs anyway: the list of installed
    plugins in its header (a blocked plugin is not listed), times and temporary paths."""
    lines = [line for line in output.splitlines() if not line.startswith('plugins:')]
    return re.sub(r'in \d+\.\d+s', 'in T', '\n'.join(lines))


@pytest.fixture
def unrelated(tmp_path):
    """A project that knows nothing of robot_control. (With ROS sourced, ROS's launch_testing
    plugin breaks any pytest >= 8 run: blocked, as in this repository's setup.cfg.)"""
    (tmp_path / 'pytest.ini').write_text('[pytest]\naddopts = -p no:launch_testing '
                                         '-p no:launch_ros\n')
    (tmp_path / 'test_unrelated.py').write_text(UNRELATED)
    return tmp_path


def test_the_plugin_adds_nothing_to_an_unrelated_run_unless_enabled(unrelated):
    # (--fixtures collects the tests: the run's collection, its fixtures, its output)
    outputs = {}
    for args in (['--help'], ['--fixtures', '-v'], ['--markers']):
        installed = pytest_in(unrelated, *args)
        outputs[args[0]] = installed.stdout
        blocked = pytest_in(unrelated, '-p', 'no:robot_control_bags', *args)
        assert installed.returncode == blocked.returncode == 0, installed.stdout[-2000:]
        assert comparable(installed.stdout) == comparable(blocked.stdout), args
        assert installed.stderr == blocked.stderr
        for word in ('update-goldens', 'bag_case', 'robot_control_bags', 'robot_control '):
            assert word not in comparable(installed.stdout), (args, word)
    assert 'answer -- test_unrelated.py' in outputs['--fixtures']  # its own fixture, found


def test_enabled_it_adds_the_option_the_fixture_and_the_marker(unrelated):
    enabled = ['-p', 'robot_control_bags']
    assert '--update-goldens' in pytest_in(unrelated, *enabled, '--help').stdout
    assert 'bag_case' in pytest_in(unrelated, *enabled, '--fixtures').stdout
    assert '@pytest.mark.robot_control_bags(folder, params=None)' in \
        pytest_in(unrelated, *enabled, '--markers').stdout
    (unrelated / 'test_bags.py').write_text(
        'import pytest\n\n\ndef test_no_marker(bag_case):\n    pass\n\n\n'
        "@pytest.mark.robot_control_bags('nowhere')\ndef test_no_folder(bag_case):\n    pass\n")
    result = pytest_in(unrelated, *enabled, 'test_bags.py')
    assert result.returncode == 1
    assert 'bag_case needs @pytest.mark.robot_control_bags("folder") on the test' in \
        result.stdout
    assert f'@pytest.mark.robot_control_bags: no folder {unrelated / "nowhere"}' in \
        result.stdout
    off = pytest_in(unrelated, 'test_bags.py')  # not enabled: no such fixture
    assert off.returncode == 1 and "fixture 'bag_case' not found" in off.stdout


def files(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob('*'))
            if p.is_file() and '__pycache__' not in p.parts}


def test_the_example_package_replays_its_bags_and_writes_nothing_there():
    before = files(EXAMPLE)
    result = pytest_in(EXAMPLE)
    assert result.returncode == 0, result.stdout[-3000:]
    assert '2 passed' in result.stdout
    assert files(EXAMPLE) == before


def test_a_changed_gain_fails_the_example_package_naming_the_first_differing_tick(tmp_path):
    package = tmp_path / 'my_lab_controllers'
    shutil.copytree(EXAMPLE, package, ignore=shutil.ignore_patterns('__pycache__'))
    params = package / 'config' / 'step.yaml'
    params.write_text(params.read_text().replace('kp: [25.0]', 'kp: [26.0]'))
    bags = files(package / 'test' / 'bags')
    result = pytest_in(package, '--basetemp', str(tmp_path / 'out'))
    assert result.returncode == 1, result.stdout[-3000:]
    out = result.stdout
    assert 'FAILED test/test_replays.py::test_bag_replays_through_our_controller[step]' in out
    assert '1 failed, 1 passed' in out
    bag = package / 'test' / 'bags' / 'step.mcap'
    assert (f'E       robot_control.testing.BagReplayError: {bag} does not replay through '
            f'FrictionCompensatedPD (as joint_pd_controller) with {params} (150 ticks '
            'replayed):') in out
    # the step comes at t = 0.02 s while q = 0: 0.3 rad x 26 V/rad, not 25 V/rad (+ 0.4 V)
    assert ('E         first difference on /motor_voltage at tick 20 (t=0.020000 s), joint1: '
            'recorded 7.9, replayed 8.2 (|difference| 0.3 V > tolerance 1e-09)') in out
    plot = re.search(r'plot of the recorded and replayed values: (\S+)', out)
    assert plot and Path(plot.group(1)).is_file()
    assert Path(plot.group(1)).is_relative_to(tmp_path / 'out')  # beside the test's output
    assert files(package / 'test' / 'bags') == bags  # never rewritten without the flag

    update = pytest_in(package, '--update-goldens', '--basetemp', str(tmp_path / 'update'))
    assert update.returncode == 0, update.stdout[-3000:]
    assert (f'rewrote {bag} (0.15 s of sim), changed: first difference on /motor_voltage '
            'at tick 20 (t=0.020000 s), joint1: recorded 7.9, replayed 8.2') in update.stdout
    sine = package / 'test' / 'bags' / 'sine.mcap'
    assert f'rewrote {sine} (0.15 s of sim), its commands unchanged' in update.stdout
    assert '2 bag(s) rewritten' in update.stdout
    rewritten = files(package / 'test' / 'bags')
    assert rewritten['sine.mcap'] == bags['sine.mcap']  # the runner is deterministic
    assert rewritten['step.mcap'] != bags['step.mcap']
    again = pytest_in(package, '--basetemp', str(tmp_path / 'again'))
    assert again.returncode == 0 and '2 passed' in again.stdout, again.stdout[-3000:]


def test_the_docs_examples_of_patterns_one_and_two_pass(tmp_path):
    api = pytest_in(DOCS, 'test_replay_api.py', '--basetemp', str(tmp_path / 'api'))
    assert api.returncode == 0 and '5 passed' in api.stdout, api.stdout[-3000:]
    before = files(DOCS / 'bag_folder')
    folder = pytest_in(DOCS / 'bag_folder', '-v', '--basetemp', str(tmp_path / 'folder'))
    assert folder.returncode == 0, folder.stdout[-3000:]
    assert 'test_bags.py::test_every_bag_replays[single_link_step] PASSED' in folder.stdout
    assert files(DOCS / 'bag_folder') == before
