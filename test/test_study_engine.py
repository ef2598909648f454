"""Running studies: outcomes, the same rows on any worker count and engine, crash safety."""

from __future__ import annotations

import importlib.util
import os
import signal
import subprocess
import sys
import time

import pytest
import yaml

from conftest import CONFIG, REPO
from robot_control.cli import main
from robot_control.study.cli import run_study
from robot_control.study.engine import PoolEngine, execute
from robot_control.study.spec import load_study
from robot_control.study.store import JOURNAL, read_results

HAVE_RAY = importlib.util.find_spec('ray') is not None
needs_ray = pytest.mark.skipif(not HAVE_RAY, reason='ray not installed (pip install .[ray])')
VOLATILE = ('wall_time',)  # the one column that differs from run to run


def write_study(path, **body):
    """A small PID study on config/pid_step.yaml: 2 x 2 gains x 2 noise seeds, 0.3 s runs."""
    document = {'scenario': str(CONFIG / 'pid_step.yaml'), 'duration': 0.3,
                'set': {'sim_bridge.encoder_noise_counts': 1.0},
                'grid': {'k_p': [0.003, 0.01], 'k_i': [0.05, 0.2]}, 'replicates': 2,
                'metrics': ['rms_error', 'max_error', 'overshoot', 'settling_time',
                            'peak_voltage', 'rms_current', 'saturation', 'energy']}
    document.update(body)
    path.write_text(yaml.safe_dump(document, sort_keys=False))
    return path


def rows(path):
    """The rows without their wall time, in plan order."""
    return [{k: v for k, v in r.items() if k not in VOLATILE}
            for r in read_results(path).to_pylist()]


@pytest.fixture(scope='module')
def reference(tmp_path_factory):
    """The small study with one pool worker."""
    base = tmp_path_factory.mktemp('reference')
    study = write_study(base / 'study.yaml')
    run_study(study, base / 'one.parquet', workers=1)
    return study, rows(base / 'one.parquet')


def test_rows_are_complete_and_measured(reference):
    study, table = reference
    assert len(table) == load_study(study).total == 8
    assert [r['index'] for r in table] == list(range(8))
    assert {r['outcome'] for r in table} == {'ok'}
    assert [r['seed'] for r in table[:2]] == [0, 1]
    assert table[0]['rms_error'] != table[1]['rms_error']  # the noise seed matters
    assert all(r['ticks'] == 300 and r['rms_error'] > 0 for r in table)


def test_same_rows_with_two_workers(reference, tmp_path):
    study, table = reference
    run_study(study, tmp_path / 'two.parquet', workers=2)
    assert rows(tmp_path / 'two.parquet') == table


def test_refused_gain_set_is_a_refused_row_never_simulated(tmp_path):
    study = write_study(tmp_path / 'study.yaml', grid={'k_i': [0.1, 2.0]}, replicates=1)
    out = tmp_path / 'out.parquet'
    run_study(study, out, workers=1)
    ok, bad = rows(out)
    assert ok['outcome'] == 'ok'
    assert bad['outcome'] == 'refused' and bad['ticks'] == 0
    assert 'k_i=2' in bad['reason'] and 'set allow_unstable to override' in bad['reason']
    assert bad['rms_error'] is None


def test_a_run_that_raises_is_failed_and_the_study_goes_on(tmp_path):
    plugin = tmp_path / 'picky.py'
    plugin.write_text(
        'from robot_control.study.metrics import metric\n\n\n'
        "@metric('picky')\n"
        'def picky(run):\n'
        '    if run.command.max() > 8.0:\n'
        "        raise ValueError('too many volts')\n"
        '    return 1.0\n')
    study = write_study(tmp_path / 'study.yaml', metrics=['picky', 'rms_error'],
                        metric_modules=['picky.py'], replicates=1)
    out = tmp_path / 'out.parquet'
    run_study(study, out, workers=1)
    table = rows(out)
    outcomes = [r['outcome'] for r in table]
    assert 'failed' in outcomes and 'ok' in outcomes and len(table) == 4
    failed = next(r for r in table if r['outcome'] == 'failed')
    assert failed['reason'] == 'ValueError: too many volts'
    assert next(r for r in table if r['outcome'] == 'ok')['picky'] == 1.0


def test_diverged_run_keeps_its_time(tmp_path):
    from robot_control.study.spec import Task
    # unstable sampled loop (k_p far beyond what 1 ms sampling holds), allowed to run
    task = Task(0, 'x', str(CONFIG / 'pid_step.yaml'), 'pid_step', {}, {'seed': 0},
                {'k_p': [50.0], 'k_d': [5.0], 'allow_unstable': True}, 0, 0.5, (0.0, None),
                ('rms_error',), {}, ())
    row = execute(task)
    assert row['outcome'] in ('diverged', 'ok')
    if row['outcome'] == 'diverged':
        assert 'diverged at t=' in row['reason'] and 0.0 < row['diverged_at'] <= 0.5


def test_a_killed_worker_costs_a_retry_not_a_row(reference, tmp_path):
    study_file, table = reference
    from robot_control.study.store import ResultStore
    study = load_study(study_file)
    engine = PoolEngine(2)
    store = ResultStore(tmp_path / 'killed.parquet', {'measure': study.measure()})
    killed = []

    def on_row(row):
        store.add(row)
        if not killed:  # one worker dies while the others run
            pid = engine.worker_pids()[0]
            os.kill(pid, signal.SIGKILL)
            killed.append(pid)
    try:
        engine.run(study.tasks(), on_row)
    finally:
        engine.close()
        store.close()
    assert killed
    assert rows(tmp_path / 'killed.parquet') == table


def test_kill_9_then_resume_gives_the_full_table(reference, tmp_path):
    study, table = reference
    out = tmp_path / 'crash.parquet'
    command = [sys.executable, '-m', 'robot_control.cli', 'study', str(study), '--out',
               str(out), '--workers', '1', '--quiet']
    process = subprocess.Popen(command, cwd=REPO, start_new_session=True,
                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and process.poll() is None:
            journal = out / JOURNAL
            if journal.is_file() and journal.read_text().count('\n') >= 2:
                break
            time.sleep(0.05)
    finally:
        os.killpg(process.pid, signal.SIGKILL)  # the study and its workers
        process.wait()
    partial = rows(out)
    assert 2 <= len(partial) and partial == [r for r in table if r in partial]
    assert main(['study', str(study), '--out', str(out), '--resume', '--workers', '2',
                 '--quiet']) == 0
    assert rows(out) == table  # every run once, the same numbers


@needs_ray
def test_ray_local_and_two_node_cluster_give_the_same_rows(reference, tmp_path):
    import ray
    from ray.cluster_utils import Cluster
    study, table = reference
    run_study(study, tmp_path / 'ray.parquet', engine_name='ray', workers=2)
    assert not ray.is_initialized()
    assert rows(tmp_path / 'ray.parquet') == table
    # loopback only; 127.0.0.2, as Ray rewrites a 127.0.0.1 it is asked to connect to into
    # the machine's own address (where nothing listens)
    node = {'num_cpus': 1, 'node_ip_address': '127.0.0.2', 'include_dashboard': False}
    cluster = Cluster(initialize_head=True, head_node_args=node)
    try:
        cluster.add_node(**{k: v for k, v in node.items() if k != 'include_dashboard'})
        cluster.wait_for_nodes()
        run_study(study, tmp_path / 'cluster.parquet', engine_name='ray',
                  address=cluster.address)
        assert rows(tmp_path / 'cluster.parquet') == table
    finally:
        cluster.shutdown()
