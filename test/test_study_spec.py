"""Study files: the format, the plan, and every bad file refused in one line, nothing run."""

from __future__ import annotations

import importlib.util
import socket

import pytest
import yaml

from conftest import CONFIG
from robot_control.cli import main
from robot_control.errors import ConfigError
from robot_control.study.spec import load_study

HAVE_RAY = importlib.util.find_spec('ray') is not None


def study_file(tmp_path, **body):
    """A study of config/pid_step.yaml with ``body``'s keys (None: leave the key out)."""
    document = {'scenario': str(CONFIG / 'pid_step.yaml'), 'duration': 0.3,
                'grid': {'k_p': {'values': [0.01, 0.02]}}, 'metrics': ['rms_error']}
    document.update(body)
    document = {k: v for k, v in document.items() if v is not None}
    path = tmp_path / 'study.yaml'
    path.write_text(yaml.safe_dump(document, sort_keys=False))
    return path


def refused(tmp_path, capsys, *extra, **body):
    """Run the CLI on a bad study: exit 2, one line on stderr, no --out written."""
    out = tmp_path / 'out.parquet'
    code = main(['study', str(study_file(tmp_path, **body)), '--out', str(out), *extra])
    err = capsys.readouterr().err
    assert code == 2
    assert len(err.strip().splitlines()) == 1, err
    assert err.startswith('robot-control: error: ')
    assert not out.exists()
    return err


def test_grid_random_replicates_and_ids(tmp_path):
    path = study_file(tmp_path, grid={'k_p': {'linspace': [0.01, 0.02, 3]},
                                      'joint_pid_controller.k_i': [0.1, 0.2]},
                      random={'draws': 4, 'seed': 3,
                              'parameters': {'sim_bridge.coulomb_friction':
                                             {'uniform': [0.0, 0.001]}}},
                      replicates=2, seed=5)
    study = load_study(path)
    tasks = list(study.tasks())
    assert study.total == len(tasks) == 3 * 2 * 4 * 2
    assert study.varied == ('k_p', 'joint_pid_controller.k_i', 'sim_bridge.coulomb_friction')
    assert [t.seed for t in tasks[:4]] == [5, 6, 5, 6]
    assert tasks[0].controller == {'k_p': 0.01, 'k_i': 0.1}
    assert set(tasks[0].sim) == {'coulomb_friction', 'seed'}
    assert len({t.run_id for t in tasks}) == len(tasks)
    # the same file gives the same plan (ids and draws), another seed other draws
    again = list(load_study(path).tasks())
    assert [t.run_id for t in again] == [t.run_id for t in tasks]
    assert [t.values for t in again] == [t.values for t in tasks]


def test_logspace_and_categorical(tmp_path):
    path = study_file(tmp_path, scenario=None,
                      scenarios=[str(CONFIG / 'two_link_payload_computed_torque.yaml'),
                                 str(CONFIG / 'two_link_payload_robust.yaml')],
                      grid={'payload': {'logspace': [0.01, 1.0, 3]}})
    study = load_study(path)
    assert study.grid['payload'] == pytest.approx((0.01, 0.1, 1.0))
    tasks = list(study.tasks())
    assert [t.values['scenario'] for t in tasks] == [str(CONFIG / n) for n in (
        'two_link_payload_computed_torque.yaml',) * 3 + ('two_link_payload_robust.yaml',) * 3]
    assert tasks[0].sim['payload'] == pytest.approx(0.01)


@pytest.mark.parametrize('body, message', [
    ({'grid': {'k_pp': [0.01]}}, "unknown parameter 'k_pp'"),
    ({'grid': {'k_p': [-1.0]}}, 'below the minimum'),
    ({'grid': {'sim_bridge.payload': [500.0]}}, 'above the maximum'),
    ({'grid': {'k_p': {'values': []}}}, 'values is empty'),
    ({'grid': {'k_p': {'linspace': [0.01, 0.02, 0]}}}, 'the grid is empty'),
    ({'metrics': ['rms_eror']}, "unknown metric 'rms_eror' (did you mean rms_error?)"),
    ({'grid': {'robust_controller.epsilon': [0.01]}}, 'runs joint_pid_controller, not '
     'robust_controller'),
    ({'random': {'draws': 3, 'parameters': {'payload': {'normal': [0.5, 300.0]}}}},
     'payload'),
    ({'grid': {'k_p': [0.01, 0.01]}}, 'the same run'),
    ({'grdi': {}}, "unknown key 'grdi'"),
    ({'scenario': 'nowhere.yaml'}, "scenario 'nowhere.yaml': no such file"),
    ({'traces': {'signals': ['eror']}}, "unknown signal 'eror' (did you mean error?)"),
    ({'traces': {'signals': []}}, 'traces.signals: expected a non-empty list'),
    ({'traces': {'signals': ['error'], 'points': 1}}, 'traces.points: expected an integer >= 2'),
    ({'traces': {'signals': ['error'], 'points': 10**6}}, 'at most 10000'),
    ({'traces': {'signals': ['error'], 'every': 3}}, 'traces: expected signals'),
])
def test_bad_study_files_one_line_nothing_run(tmp_path, capsys, body, message):
    assert message in refused(tmp_path, capsys, **body)


def test_unknown_engine_one_line(tmp_path, capsys):
    err = refused(tmp_path, capsys, '--engine', 'dask')
    assert "--engine 'dask': unknown engine (known: pool, ray)" in err


def test_existing_out_is_never_overwritten(tmp_path, capsys):
    out = tmp_path / 'mine.parquet'
    out.write_text('a user file')
    code = main(['study', str(study_file(tmp_path)), '--out', str(out)])
    assert code == 2
    assert 'exists; --resume to finish that study, --force to replace it' in \
        capsys.readouterr().err
    assert out.read_text() == 'a user file'


@pytest.mark.skipif(not HAVE_RAY, reason='ray not installed (pip install .[ray])')
def test_unreachable_ray_address_one_line(tmp_path, capsys):
    with socket.socket() as probe:  # a port nothing listens on
        probe.bind(('127.0.0.1', 0))
        port = probe.getsockname()[1]
    err = refused(tmp_path, capsys, '--engine', 'ray', '--address', f'127.0.0.1:{port}')
    assert f'--address 127.0.0.1:{port}: no Ray cluster reachable there' in err


def test_load_study_raises_config_error(tmp_path):
    with pytest.raises(ConfigError, match='metrics: expected a non-empty list'):
        load_study(study_file(tmp_path, metrics=[]))


def test_study_help(capsys):
    assert main(['study', '-h']) == 0
    assert 'robot-control study show' in capsys.readouterr().out
