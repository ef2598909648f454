"""robot-control tune: the theory as a hard constraint, a resumable Optuna storage, the best
gains as a parameter file that reproduces the objective (docs/tuning.md)."""

from __future__ import annotations

import importlib.util
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from conftest import CONFIG, REPO, cli_error

HAVE_OPTUNA = importlib.util.find_spec('optuna') is not None
pytestmark = pytest.mark.skipif(not HAVE_OPTUNA, reason='optuna not installed (pip install '
                                '.[tune])')

SCENARIO = CONFIG / 'pid_disturbance.yaml'


def tune_file(tmp_path: Path, name: str = 'tiny.yaml', trials: int = 12, seed: int = 3,
              extra: str = '', objectives: str | None = None, search: str | None = None
              ) -> Path:
    """A short PID tune: the step at 0.1 s, the load at 0.25 s, 0.4 s of sim time."""
    objectives = objectives or '  - {name: itae, metrics: {itae.step: 1.0, itae.load: 1.0}}\n'
    search = search or ('  k_p: {low: 0.0003, high: 0.05, log: true}\n'
                        '  k_d: {low: 0.000001, high: 0.001, log: true}\n'
                        '  k_i: {low: 0.001, high: 30.0, log: true}\n')
    path = tmp_path / name
    path.write_text(f'scenario: {SCENARIO}\nduration: 0.4\nwindow: [0.05, 0.4]\n'
                    'set: {load_torque_step_time: 0.25}\n'
                    'options:\n  itae_segments: {step: [0.1, 0.25], load: [0.25, 0.4]}\n'
                    f'search:\n{search}objectives:\n{objectives}'
                    'constraints:\n  - {metric: saturation, max: 0.0}\n'
                    f'trials: {trials}\nsampler: {{seed: {seed}}}\n{extra}')
    return path


def trials_of(directory: Path) -> list:
    import optuna
    return optuna.load_study(study_name='tune',
                             storage=f'sqlite:///{directory / "tune.db"}').trials


def tune(path: Path, out: Path, workers: int = 1, plots: bool = False) -> dict:
    from robot_control.tune.cli import run_tune
    return run_tune(path, out, workers=workers, plots=plots)


@pytest.fixture(scope='module')
def tuned(tmp_path_factory):
    """One sequential tune of 12 trials (the others compare with it)."""
    base = tmp_path_factory.mktemp('tune')
    path = tune_file(base, trials=12)
    summary = tune(path, base / 'out', plots=True)
    return path, base / 'out', summary


def test_refused_sets_are_exactly_those_the_theory_refuses_and_never_run(tuned):
    from robot_control.study.theory import pid_theory
    path, out, summary = tuned
    trials = trials_of(out)
    assert len(trials) == 12 and summary['counts']['trials'] == 12
    refused = [t for t in trials if t.user_attrs['outcome'] == 'refused']
    ran = [t for t in trials if t.user_attrs['outcome'] == 'ok']
    assert refused and ran and len(refused) + len(ran) == 12
    for trial in trials:  # the oracle: Routh (eq 30) and the sampled loop's |z| < 1
        p = trial.params
        theory = pid_theory(SCENARIO, {'k_d': [p['k_d']]})
        stable = p['k_i'] < theory.routh_bound(p['k_p']) and \
            theory.radius(p['k_p'], p['k_i']) < 1.0
        assert stable == (trial.user_attrs['outcome'] == 'ok'), trial.params
    for trial in refused:  # never simulated: no run ids, PRUNED, the controller's reason
        assert trial.state.name == 'PRUNED' and 'runs' not in trial.user_attrs
        assert 'set allow_unstable to override' in trial.user_attrs['reason']
    assert summary['counts']['refused_simulated'] == 0
    for trial in ran:
        assert trial.state.name == 'COMPLETE' and len(trial.user_attrs['runs']) == 1
        assert trial.user_attrs['runs'][0]['outcome'] == 'ok'
    # the best is feasible: the law never saturated (|V| < 12 V)
    best = min((t for t in ran if t.user_attrs['constraint'] == [0.0]),
               key=lambda t: t.values[0])
    assert summary['best']['trial'] == best.number
    assert summary['sets']['tuned']['metrics']['saturation'] == 0.0
    assert summary['factor'] > 1.0
    assert summary['sets']['tuned']['radius'] < 1.0


def test_a_fixed_seed_sequential_tune_gives_the_same_trials_twice(tuned, tmp_path):
    path, out, _ = tuned
    tune(path, tmp_path / 'again')
    first, second = trials_of(out), trials_of(tmp_path / 'again')
    assert [(t.params, t.values, t.state, t.user_attrs['outcome']) for t in first] == \
        [(t.params, t.values, t.state, t.user_attrs['outcome']) for t in second]


def test_best_yaml_runs_and_reproduces_the_objective(tuned, capsys):
    from robot_control.cli import main
    from robot_control.tune.cli import evaluate_file
    path, out, summary = tuned
    result = evaluate_file(path, out / 'best.yaml')
    assert result.outcome == 'ok'
    assert result.values[0] == pytest.approx(summary['best']['values'][0], rel=1e-12, abs=0)
    assert main(['run', str(out / 'best.yaml'), '--duration', '0.4']) == 0
    assert 'ran joint_pid_controller' in capsys.readouterr().out
    for name in ('report.md', 'history.png', 'response.png', 'summary.json'):
        assert (out / name).stat().st_size > 0
    report = (out / 'report.md').read_text()
    assert 'refused by the controller' in report and 'largest' in report


def test_kill_9_then_resume_repeats_no_finished_trial(tmp_path):
    path = tune_file(tmp_path, trials=16, seed=5)
    out = tmp_path / 'out'
    command = [sys.executable, '-m', 'robot_control.cli', 'tune', str(path), '--out', str(out),
               '--workers', '1', '--quiet', '--no-plots']
    process = subprocess.Popen(command, cwd=REPO, start_new_session=True,
                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline:
            time.sleep(0.3)
            try:
                done = [t for t in trials_of(out) if t.state.is_finished()]
            except Exception:  # noqa: BLE001 - the storage is not made yet
                continue
            if len(done) >= 5:
                break
        os.killpg(process.pid, signal.SIGKILL)  # the tune and its workers
        process.wait(10)
    finally:
        if process.poll() is None:
            os.killpg(process.pid, signal.SIGKILL)
    before = {t.number: (t.params, t.values, t.user_attrs.get('outcome'))
              for t in trials_of(out) if t.state.is_finished()}
    assert 5 <= len(before) < 16 and not (out / 'best.yaml').exists()
    summary = tune_resume(path, out)
    after = trials_of(out)
    for number, kept in before.items():  # what had finished is there, untouched
        trial = after[number]
        assert (trial.params, trial.values, trial.user_attrs.get('outcome')) == kept
    finished = [t for t in after if t.user_attrs.get('outcome') in ('ok', 'refused')]
    assert len(finished) == 16 == summary['counts']['trials']
    proposals = [json.dumps(t.params, sort_keys=True) for t in finished]
    assert len(set(proposals)) == len(proposals)  # no finished proposal ran twice
    assert (out / 'best.yaml').is_file()


def tune_resume(path: Path, out: Path) -> dict:
    from robot_control.tune.cli import run_tune
    return run_tune(path, out, workers=1, resume=True, plots=False)


def test_two_objectives_give_a_pareto_front(tmp_path):
    path = tune_file(tmp_path, trials=8, objectives=(
        '  - {metric: itae.step}\n  - {metric: peak_voltage}\n'))
    summary = tune(path, tmp_path / 'out', plots=True)
    front = summary['pareto']
    assert len(front) >= 2 and summary['best']['trial'] == front[0]['trial']
    values = [f['values'] for f in front]
    for a in values:  # nobody on the front is dominated by another
        assert not any(b[0] <= a[0] and b[1] <= a[1] and b != a for b in values)
    assert len(list((tmp_path / 'out' / 'pareto').glob('trial-*.yaml'))) == len(front)
    assert (tmp_path / 'out' / 'pareto.png').is_file()


@pytest.mark.parametrize('search, objectives, expected', [
    ('  k_q: {low: 0.001, high: 0.01}\n', None, "unknown parameter 'k_q'"),
    ('  k_p: {low: 0.001, high: 2000.0}\n', None, 'is above the maximum 1000'),
    ('  k_p: {low: 0.01, high: 0.01}\n', None, 'is empty'),
    ('  k_p: {low: 0.0, high: 0.01, log: true}\n', None, 'log needs low > 0'),
    ('  wall.stiffness: {low: 100.0, high: 1000.0}\n', None, 'not a gain of'),
    (None, '  - {metric: itea.step}\n', "unknown objective metric 'itea.step'"),
])
def test_bad_tune_files_are_one_line_and_run_nothing(tmp_path, capsys, search, objectives,
                                                     expected):
    path = tune_file(tmp_path, search=search, objectives=objectives)
    out = tmp_path / 'out'
    line = cli_error(capsys, ['tune', str(path), '--out', str(out)])
    assert expected in line and str(path) in line
    assert not out.exists()


def test_an_existing_tune_is_never_overwritten(tuned, capsys):
    path, out, _ = tuned
    before = (out / 'tune.db').stat().st_mtime_ns
    line = cli_error(capsys, ['tune', str(path), '--out', str(out)])
    assert 'holds a tune already; --resume' in line
    assert (out / 'tune.db').stat().st_mtime_ns == before


@pytest.mark.parametrize('name', sorted(p.name for p in (CONFIG / 'tuning').glob('*.yaml')))
def test_the_shipped_tunes_are_valid(name):
    from robot_control.tune.spec import load_tune
    shipped = load_tune(CONFIG / 'tuning' / name)
    assert shipped.dimensions and shipped.objectives and shipped.constraints
    assert shipped.baselines  # the report compares with a design, not only the scenario


def test_a_kill_between_a_trials_outcome_and_its_tell_counts_it_once(tmp_path):
    """The race of the kill -9 test made deterministic: a trial left RUNNING with its outcome
    already stored (the kill came between the two writes) is interrupted on --resume, not a
    second finished copy of its proposal (it was: 15 distinct proposals in 16 finished)."""
    import optuna
    path = tune_file(tmp_path, trials=3, seed=5)
    out = tmp_path / 'out'
    tune(path, out)
    study = optuna.load_study(study_name='tune', storage=f'sqlite:///{out / "tune.db"}')
    study.enqueue_trial(study.trials[0].params)
    left = study.ask()  # what a kill leaves: asked, its outcome written, never told
    left.set_user_attr('outcome', 'ok')
    summary = tune_resume(path, out)
    trials = {t.number: t for t in trials_of(out)}
    assert trials[left.number].state == optuna.trial.TrialState.FAIL
    assert trials[left.number].user_attrs['outcome'] == 'interrupted'
    assert summary['counts']['trials'] == 3
