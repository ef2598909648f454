"""What a study draws: traces as quantile bands over time, random draws as histograms and
ECDFs, and the theory the package knows on the data -- the robust laws' ultimate bound on a
payload sweep, the springs-in-series force on a wall sweep -- computed by the package's own
analysis (robot-control analyze says the same numbers), never re-derived in the plot."""

from __future__ import annotations

import matplotlib
import matplotlib.pyplot as plt
import numpy as np
import pytest
import yaml

from conftest import CONFIG
from robot_control.cli import main
from robot_control.scenario import load_scenario
from robot_control.study import plots, theory
from robot_control.study.cli import run_study
from robot_control.study.engine import execute
from robot_control.study.spec import load_study
from robot_control.study.store import read_results
from robot_control.tuning import analyze

matplotlib.use('Agg')  # noqa: E402 - (before any figure)


def write(path, document):
    path.write_text(yaml.safe_dump(document, sort_keys=False))
    return path


def test_traces_are_the_run_decimated_and_drawn_as_bands(tmp_path, capsys):
    study = write(tmp_path / 'traced.yaml', {
        'scenario': str(CONFIG / 'pid_step.yaml'), 'duration': 0.4, 'window': [0.1, 0.4],
        'grid': {'k_p': [0.003, 0.005]}, 'replicates': 3,
        'set': {'sim_bridge.encoder_noise_counts': 1.0},
        'traces': {'signals': ['error', 'command'], 'points': 40},
        'metrics': ['rms_error', 'max_error']})
    out = tmp_path / 'traced.parquet'
    run_study(study, out, workers=2)
    rows = read_results(out).to_pylist()
    assert len(rows) == 6
    for row in rows:
        time = row['trace.time']
        assert len(time) == len(row['trace.error']) == len(row['trace.command']) == 40
        assert time[0] == pytest.approx(0.1) and time[-1] == pytest.approx(0.4, abs=1.5e-3)
        assert max(abs(e) for e in row['trace.error']) <= row['max_error']
    # the samples are the run's own ticks: the largest |error| of every tick bounds them, and
    # a trace with every tick gives back the metric exactly
    task = next(load_study(study).tasks())
    full = execute(type(task)(**{**task.__dict__, 'trace_points': 10_000}))
    assert len(full['trace.error']) == 300  # the window 0.1-0.4 s: ticks 100..399
    assert np.sqrt(np.mean(np.square(full['trace.error']))) == pytest.approx(
        full['rms_error'], rel=1e-12)
    assert full['rms_error'] == rows[0]['rms_error']  # the traces change no metric
    # drawn: one panel, one median line per k_p (a varied value of <= 6), bands around it
    figure = plots._traces(plt, rows, 'error', {'varied': ['k_p']}, out)
    lines = figure.axes[0].get_lines()
    assert [line.get_label() for line in lines] == ['k_p = 0.003 (3 runs)',
                                                    'k_p = 0.005 (3 runs)']
    assert np.allclose(lines[0].get_ydata(), np.median(
        [r['trace.error'] for r in rows if r['k_p'] == 0.003], axis=0))
    assert main(['study', 'plot', str(out), '-o', str(tmp_path / 'bands.png'),
                 '--trace', 'command']) == 0
    assert (tmp_path / 'bands.png').stat().st_size > 10_000
    capsys.readouterr()
    assert main(['study', 'plot', str(out), '-o', str(tmp_path / 'x.png'),
                 '--trace', 'force']) == 2
    err = capsys.readouterr().err
    assert 'has no trace of it (traced: command, error)' in err
    assert len(err.strip().splitlines()) == 1
    assert not (tmp_path / 'x.png').exists()
    # show: per cell (replicates pooled) the count, median, 10 and 90 % of each metric, and
    # leaves the trace lists out
    lines = plots.summary(out)
    assert not any('trace.' in line for line in lines)
    table = lines[lines.index('rms_error: median [10 %, 90 %] of the ok runs') + 4:][:2]
    for line, k_p in zip(table, (0.003, 0.005)):
        values = [r['rms_error'] for r in rows if r['k_p'] == k_p]
        p10, p50, p90 = np.quantile(values, [0.1, 0.5, 0.9])
        assert line == f'| {k_p:.4g} | 3 | {p50:.4g} | {p10:.4g} | {p90:.4g} |'



def test_random_draws_get_histograms_and_ecdfs(tmp_path):
    study = write(tmp_path / 'drawn.yaml', {
        'scenario': str(CONFIG / 'pid_step.yaml'), 'duration': 0.2,
        'random': {'draws': 6, 'seed': 2,
                   'parameters': {'k_p': {'uniform': [0.003, 0.006]}}},
        'metrics': ['rms_error', 'peak_voltage']})
    out = tmp_path / 'drawn.parquet'
    run_study(study, out, workers=1)
    rows, meta, metrics = plots._load(out)
    figure = plots._histograms(plt, rows, metrics, [rows[0]['scenario']])
    ecdf = figure.axes[2].get_lines()[0]  # row 2: the ECDF of the first metric
    values = sorted(r['rms_error'] for r in rows)
    assert list(ecdf.get_xdata()) == values
    assert list(ecdf.get_ydata()) == pytest.approx([(i + 1) / 6 for i in range(6)])
    assert plots.plot_results(out, tmp_path / 'drawn.png').stat().st_size > 10_000


def _analyzed(path, text):
    """The number ``robot-control analyze`` prints after ``text``."""
    line = next(line for line in analyze(load_scenario(path)) if text in line)
    return float(line.split(text)[1].split()[0].rstrip(',;'))


def test_the_robust_laws_bound_is_drawn_on_the_payload_sweep(tmp_path):
    robust = CONFIG / 'two_link_payload_robust.yaml'
    passivity = CONFIG / 'two_link_payload_passivity_robust.yaml'
    # the theory module says what analyze says (both ask the package's analysis)
    assert theory.ultimate_bound(robust)[0] == pytest.approx(
        _analyzed(robust, 'predicted ultimate radius of |e| = '), rel=1e-3)
    assert theory.ultimate_bound(passivity)[0] == pytest.approx(
        _analyzed(passivity, 'predicted ultimate radius of |e| = '), rel=1e-3)
    assert theory.ultimate_bound(CONFIG / 'two_link_payload_computed_torque.yaml') is None
    assert theory.ultimate_bound(robust, controller={'law': 'discontinuous'}) is None
    study = write(tmp_path / 'payload.yaml', {
        'scenarios': [str(CONFIG / 'two_link_payload_computed_torque.yaml'), str(robust)],
        'duration': 0.3, 'set': {'sim_bridge.payload': 1.0},
        'grid': {'model.payload_error': [-1.0, 0.0]}, 'metrics': ['rms_error']})
    out = tmp_path / 'payload.parquet'
    run_study(study, out, workers=2)
    rows, meta, _ = plots._load(out)
    labels = list(dict.fromkeys(r['scenario'] for r in rows))
    figure = plots._line(plt, rows, 'model.payload_error', 'rms_error', labels,
                         meta)
    bound = [line for line in figure.axes[0].get_lines() if 'ultimate' in line.get_label()]
    assert len(bound) == 1 and 'eq 73' in bound[0].get_label()  # computed torque: no bound
    assert list(bound[0].get_xdata()) == [-1.0, 0.0]
    assert bound[0].get_ydata() == pytest.approx([theory.ultimate_bound(
        robust, {'payload': 1.0}, {'model.payload_error': e})[0] for e in (-1.0, 0.0)])
    errors = [r['rms_error'] for r in rows if r['scenario'] == str(robust)]
    assert max(errors) < min(bound[0].get_ydata())  # the bound holds (loosely: log axis)
    assert figure.axes[0].get_yscale() == 'log'


def test_the_springs_in_series_force_is_drawn_on_the_wall_sweep(tmp_path):
    wall = CONFIG / 'two_link_wall_impedance.yaml'
    assert theory.contact_force(wall) == pytest.approx(
        _analyzed(wall, 'steady force '), rel=1e-3)
    assert theory.contact_force(CONFIG / 'pid_step.yaml') is None
    shipped = yaml.safe_load((CONFIG / 'studies' / 'wall_impedance.yaml').read_text())
    shipped.update(scenario=str(wall), duration=0.9, window=[0.75, 0.9],
                   grid={'impedance.stiffness': [[400.0] * 3 + [20.0] * 3],
                         'wall.stiffness': [2000.0, 20000.0]})
    out = tmp_path / 'wall.parquet'
    run_study(write(tmp_path / 'wall.yaml', shipped), out, workers=2)
    rows, meta, _ = plots._load(out)
    predicted = plots._contact_predictions(rows, 'mean_force', meta)
    for row in rows:  # the steady force is the springs in series', within 2 %
        k_e = row['wall.stiffness']
        assert predicted[row['run_id']] == pytest.approx(400.0 * k_e / (400.0 + k_e) * 0.02)
        assert row['mean_force'] == pytest.approx(predicted[row['run_id']], rel=0.02)
    figure = plots._heat_map(plt, rows, 'impedance.stiffness', 'wall.stiffness',
                             'mean_force', meta)
    side = figure.axes[1]
    points, identity = side.get_lines()[0], side.get_lines()[-1]
    assert sorted(points.get_xdata()) == pytest.approx(sorted(predicted.values()))
    assert 'springs in series' in identity.get_label()
    assert plots._contact_predictions(rows, 'rms_error', meta) == {}  # a force metric only
