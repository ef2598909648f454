"""A study's rows summarised (``study show``) and drawn (``study plot``), theory on the data.

- one varied number: the metric's median against it with the 10-90 % band of its replicates,
  one line per scenario of a categorical study; for the robust laws of chapter 5 their
  predicted ultimate bound on |e| (``theory.ultimate_bound``, dashed, per law);
- two: a heat map of the median per cell with each cell's outcome (x diverged, R refused,
  ! failed); on a PID k_p x k_i map the Routh bound k_i < k_p (B + k_d) / J (eq 30) and the
  sampled-loop bound the controller checks (``theory.PidTheory``); for a contact force under
  impedance control, beside it the measured force against the springs in series
  (``theory.contact_force``) cell by cell;
- random draws: a histogram and an ECDF of each metric (per scenario);
- traces (``--trace SIGNAL``, a study with ``traces:``): the median over time with the
  10-90 % and 25-75 % bands of the runs, per scenario (or per value of a varied parameter of
  at most six values).

Quantiles are over the rows whose outcome is ``ok``. The theory is the package's own
(``robot_control.study.theory``, which asks the analysis code and the controllers), never
derived here.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Iterable, Sequence

import numpy as np

from robot_control.errors import ConfigError
from robot_control.study.engine import OUTCOMES
from robot_control.study.metrics import TRACE_PREFIX
from robot_control.study.store import finite, read_meta, read_results

BOOKKEEPING = ('run_id', 'index', 'scenario', 'seed', 'outcome', 'reason', 'diverged_at',
               'ticks', 'wall_time')


def _load(results: str | Path, traces: bool = False
          ) -> tuple[list[dict[str, Any]], dict[str, Any], list[str]]:
    table = read_results(results)
    if not traces:  # (the trace lists are read only to draw them)
        table = table.select([c for c in table.column_names if not c.startswith(TRACE_PREFIX)])
    rows = table.to_pylist()
    if not rows:
        raise ConfigError(f'{results}: no rows yet')
    meta = read_meta(results)
    varied = list(meta.get('varied', []))
    columns = list(rows[0])
    for row in rows[1:]:
        columns += [c for c in row if c not in columns]
    metrics = [c for c in columns if c not in BOOKKEEPING and c not in varied and
               not c.startswith(TRACE_PREFIX) and any(finite(r.get(c)) for r in rows)]
    return rows, meta, metrics


def _quantiles(values: Sequence[float]) -> tuple[float, float, float]:
    if not values:
        return math.nan, math.nan, math.nan
    p10, p50, p90 = np.quantile(np.asarray(values, dtype=float), [0.1, 0.5, 0.9])
    return float(p50), float(p10), float(p90)


def _cells(rows: list[dict[str, Any]], varied: list[str]
           ) -> dict[tuple[Any, ...], list[dict[str, Any]]]:
    cells: dict[tuple[Any, ...], list[dict[str, Any]]] = {}
    for row in rows:
        key = tuple(_hashable(row.get(v)) for v in varied)
        cells.setdefault(key, []).append(row)
    return cells


def _axis(value: Any) -> Any:
    """A value as a plot axis reads it: a list (per joint, per axis) by its first entry."""
    return value[0] if isinstance(value, (list, tuple)) and value else value


def _hashable(value: Any) -> Any:
    return tuple(value) if isinstance(value, list) else value


def _text(value: Any) -> str:
    if isinstance(value, float):
        return f'{value:.4g}'
    if isinstance(value, tuple):
        return '[' + ', '.join(_text(v) for v in value) + ']'
    return str(value)


def summary(results: str | Path, only: Iterable[str] | None = None) -> list[str]:
    """Per varied cell (replicates pooled): the count, the outcomes, each metric's median and
    10 / 90 % quantiles (over ok rows), as Markdown tables."""
    rows, meta, metrics = _load(results)
    if only:
        wanted = list(only)
        unknown = [m for m in wanted if not any(c == m or c.startswith(f'{m}.')
                                                for c in metrics)]
        if unknown:
            raise ConfigError(f'--metric {unknown[0]}: not in {results} (there: '
                              f'{", ".join(metrics)})')
        metrics = [c for c in metrics if any(c == m or c.startswith(f'{m}.') for m in wanted)]
    varied = list(meta.get('varied', []))
    cells = _cells(rows, varied)
    counts = {o: sum(r['outcome'] == o for r in rows) for o in OUTCOMES}
    lines = [f'{results}: {len(rows)} rows of {meta.get("total", "?")} ('
             + ', '.join(f'{n} {o}' for o, n in counts.items()) + ')'
             + (f'; varied: {", ".join(varied)}' if varied else '')]
    head = ' | '.join(varied) + (' | ' if varied else '')
    lines += ['', '| ' + head + 'runs | ' + ' | '.join(OUTCOMES) + ' |',
              '|' + '---|' * (len(varied) + 1 + len(OUTCOMES))]
    for key, members in cells.items():
        lines.append('| ' + ''.join(f'{_text(k)} | ' for k in key) + f'{len(members)} | '
                     + ' | '.join(str(sum(r['outcome'] == o for r in members))
                                  for o in OUTCOMES) + ' |')
    for name in metrics:
        lines += ['', f'{name}: median [10 %, 90 %] of the ok runs', '',
                  '| ' + head + 'n | median | 10 % | 90 % |',
                  '|' + '---|' * (len(varied) + 4)]
        for key, members in cells.items():
            values = [r[name] for r in members if r['outcome'] == 'ok' and finite(r.get(name))]
            p50, p10, p90 = _quantiles(values)
            lines.append('| ' + ''.join(f'{_text(k)} | ' for k in key) + f'{len(values)} | '
                         f'{p50:.4g} | {p10:.4g} | {p90:.4g} |')
    return lines


def plot_results(results: str | Path, output: str | Path, metric: str | None = None,
                 trace: str | None = None) -> Path:
    """Draw a study (see the module's docstring); ``trace``: the quantile bands of that traced
    signal over time instead. Returns ``output``."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    rows, meta, metrics = _load(results, traces=trace is not None)
    if trace is not None:
        figure = _traces(plt, rows, trace, meta, results)
        figure.savefig(output, dpi=110)
        plt.close(figure)
        return Path(output)
    if metric is not None and metric not in metrics:
        raise ConfigError(f'--metric {metric}: not in {results} (there: {", ".join(metrics)})')
    if not metrics:
        raise ConfigError(f'{results}: no metric has a finite value to draw')
    name = metric or metrics[0]
    kinds = dict(meta.get('kinds', {}))
    numbers = [v for v, k in kinds.items() if k == 'grid']
    labels = sorted({str(r['scenario']) for r in rows}, key=[str(r['scenario'])
                                                             for r in rows].index)
    output = Path(output)
    if any(k == 'random' for k in kinds.values()) or not numbers:
        figure = _histograms(plt, rows, metrics if metric is None else [name], labels)
    elif len(numbers) == 1:
        figure = _line(plt, rows, numbers[0], name, labels, meta)
    else:
        figure = _heat_map(plt, rows, numbers[0], numbers[1], name, meta)
    figure.savefig(output, dpi=110)
    plt.close(figure)
    return output


def _ok_values(rows: list[dict[str, Any]], name: str) -> list[float]:
    return [r[name] for r in rows if r['outcome'] == 'ok' and finite(r.get(name))]


def _histograms(plt: Any, rows: list[dict[str, Any]], metrics: list[str], labels: list[str]
                ) -> Any:
    """Per metric (four at most): a histogram over an ECDF of the ok runs, per scenario."""
    shown = metrics[:4]
    figure, axes = plt.subplots(2, len(shown), figsize=(4.2 * len(shown), 6.2), squeeze=False)
    for column, name in enumerate(shown):
        above, below = axes[0][column], axes[1][column]
        for label in labels:
            values = np.sort(_ok_values([r for r in rows if str(r['scenario']) == label], name))
            if not len(values):
                continue
            above.hist(values, bins=min(30, max(5, len(values) // 5)), alpha=0.6,
                       label=Path(label).stem)
            below.step(values, np.arange(1, len(values) + 1) / len(values), where='post',
                       label=Path(label).stem)
        above.set_ylabel('runs')
        below.set_xlabel(name)
        below.set_ylabel('share of runs <= x (ECDF)')
        below.set_ylim(0.0, 1.02)
        below.grid(alpha=0.3)
    if len(labels) > 1:
        axes[0][0].legend(fontsize=7)
    figure.tight_layout()
    return figure


def _line(plt: Any, rows: list[dict[str, Any]], parameter: str, name: str,
          labels: list[str], meta: dict[str, Any] | None = None) -> Any:
    figure, axis = plt.subplots(figsize=(6.4, 4.0))
    bounds = _ultimate_bounds(rows, parameter, name, labels, meta or {})
    top = 0.0
    for label in labels:
        mine = [r for r in rows if str(r['scenario']) == label]
        xs = sorted({_axis(r[parameter]) for r in mine if finite(_axis(r.get(parameter)))})
        stats = [_quantiles(_ok_values([r for r in mine if _axis(r[parameter]) == x], name))
                 for x in xs]
        median = [s[0] for s in stats]
        line, = axis.plot(xs, median, marker='o', label=Path(label).stem)
        axis.fill_between(xs, [s[1] for s in stats], [s[2] for s in stats], alpha=0.25,
                          color=line.get_color())
        top = max([top, *(s[2] for s in stats if math.isfinite(s[2]))])
        if label in bounds:
            at, radius, what = bounds[label]
            axis.plot(at, radius, ls='--', color=line.get_color(), lw=1.4,
                      label=f'{what}: predicted ultimate |e|')
        bad = [(_axis(r[parameter]), r['outcome']) for r in mine if r['outcome'] != 'ok']
        for x, outcome in bad:
            axis.annotate(outcome[0].upper(), (x, 0), xycoords=('data', 'axes fraction'),
                          color=line.get_color(), fontsize=7)
    axis.set_xlabel(parameter)
    axis.set_ylabel(f'{name} (median, 10-90 % band)')
    if bounds and top > 0.0 and max(max(r) for _, r, _ in bounds.values()) > 10.0 * top:
        axis.set_yscale('log')  # (the bound far above the data: both in sight)
    if len(labels) > 1 or bounds:
        axis.legend(fontsize=7)
    axis.grid(alpha=0.3)
    figure.tight_layout()
    return figure


def _geometric(centers: list[float]) -> bool:
    """An axis better read in log: positive values in a geometric progression (a logspace
    grid), or two spanning more than a decade."""
    c = np.sort(np.asarray(centers, dtype=float))
    if c.size < 2 or not np.all(c > 0) or c[-1] <= 10.0 * c[0]:
        return False
    return c.size == 2 or bool(np.allclose(np.diff(np.log(c)), np.log(c[1] / c[0]),
                                           rtol=1e-6))


def _edges(centers: list[float]) -> np.ndarray:
    c = np.asarray(centers, dtype=float)
    if _geometric(centers):  # (cells whose edges are the geometric means)
        return np.exp(_edges(np.log(c).tolist()))
    if c.size == 1:
        return np.array([c[0] - 0.5, c[0] + 0.5])
    middle = 0.5 * (c[1:] + c[:-1])
    return np.concatenate([[2 * c[0] - middle[0]], middle, [2 * c[-1] - middle[-1]]])


def _heat_map(plt: Any, rows: list[dict[str, Any]], x_name: str, y_name: str, name: str,
              meta: dict[str, Any]) -> Any:
    xs = sorted({_axis(r[x_name]) for r in rows})
    ys = sorted({_axis(r[y_name]) for r in rows})
    grid = np.full((len(ys), len(xs)), np.nan)
    predicted = _contact_predictions(rows, name, meta)
    if predicted:
        figure, (axis, side) = plt.subplots(1, 2, figsize=(11.5, 5.0),
                                            gridspec_kw={'width_ratios': [1.25, 1.0]})
        _measured_against(side, rows, name, predicted, x_name, xs)
    else:
        figure, axis = plt.subplots(figsize=(7.0, 5.4))
    for j, y in enumerate(ys):
        for i, x in enumerate(xs):
            cell = [r for r in rows if _axis(r[x_name]) == x and _axis(r[y_name]) == y]
            grid[j, i] = _quantiles(_ok_values(cell, name))[0]
            worst = [r['outcome'] for r in cell if r['outcome'] != 'ok']
            if worst:
                mark = {'diverged': 'x', 'refused': 'R', 'failed': '!'}[worst[0]]
                axis.text(x, y, mark, ha='center', va='center', fontsize=7, color='k')
    mesh = axis.pcolormesh(_edges(xs), _edges(ys), grid, shading='flat', cmap='viridis')
    figure.colorbar(mesh, ax=axis, label=f'{name} (median)')
    _pid_bounds(axis, x_name, y_name, xs, meta)
    axis.set_xlabel(x_name + (' (first entry)' if isinstance(rows[0][x_name], list) else ''))
    axis.set_ylabel(y_name + (' (first entry)' if isinstance(rows[0][y_name], list) else ''))
    for values, scale in ((xs, axis.set_xscale), (ys, axis.set_yscale)):
        if _geometric(values):
            scale('log')
    axis.set_xlim(_edges(xs)[0], _edges(xs)[-1])
    axis.set_ylim(_edges(ys)[0], _edges(ys)[-1])
    figure.tight_layout()
    return figure


def _pid_bounds(axis: Any, x_name: str, y_name: str, xs: list[float], meta: dict[str, Any]
                ) -> None:
    """On a single-link PID k_p x k_i map: eq 30's bound and the sampled-loop bound."""
    if (x_name.rsplit('.', 1)[-1], y_name.rsplit('.', 1)[-1]) != ('k_p', 'k_i') or \
            len(meta.get('scenarios', [])) != 1:
        return
    from robot_control.study.spec import load_study
    from robot_control.study.theory import pid_theory
    try:
        study = load_study(meta['study'])
        fixed = {name: study.fixed[c] for c, (section, name) in
                 study.targets[study.scenarios[0][0]].items() if c in study.fixed
                 and section != 'sim_bridge'}
        theory = pid_theory(meta['scenarios'][0], fixed)
    except (ConfigError, OSError, KeyError):
        return
    if theory is None:
        return
    k_p = np.linspace(_edges(xs)[0], _edges(xs)[-1], 60)
    axis.plot(k_p, [theory.routh_bound(k) for k in k_p], 'w--', lw=1.6,
              label='Routh: k_i = k_p (B + k_d) / J (eq 30)')
    axis.plot(k_p, [theory.sampled_bound(k) for k in k_p], 'r-', lw=1.6,
              label=f'sampled loop |z| = 1 (T = {theory.period:g} s)')
    axis.legend(fontsize=7, loc='upper left')


def _study_of(meta: dict[str, Any]) -> Any:
    """The study that wrote the rows (None when its file is gone or no longer valid)."""
    from robot_control.study.spec import load_study
    try:
        return load_study(meta['study'])
    except (ConfigError, OSError, KeyError):
        return None


def _tasks_by_id(meta: dict[str, Any], rows: list[dict[str, Any]]) -> dict[str, Any]:
    """The Task of each row (its overrides), from the study file, by run_id."""
    study = _study_of(meta)
    if study is None:
        return {}
    wanted = {r['run_id'] for r in rows}
    return {t.run_id: t for t in study.tasks() if t.run_id in wanted}


ERROR_METRICS = ('rms_error', 'max_error', 'final_error')


def _ultimate_bounds(rows: list[dict[str, Any]], parameter: str, name: str, labels: list[str],
                     meta: dict[str, Any]) -> dict[str, tuple[list[float], list[float], str]]:
    """Per scenario running a robust law: (x, predicted radius of |e| there, which law) along
    the varied parameter (``theory.ultimate_bound`` with each point's overrides)."""
    from robot_control.study import theory
    if name.split('.')[0] not in ERROR_METRICS:
        return {}
    tasks = _tasks_by_id(meta, rows)
    out: dict[str, tuple[list[float], list[float], str]] = {}
    for label in labels:
        points: dict[float, Any] = {}
        for row in rows:
            task = tasks.get(row['run_id'])
            if str(row['scenario']) == label and task is not None and \
                    finite(_axis(row.get(parameter))):
                points.setdefault(_axis(row[parameter]), task)
        xs, radii, what = [], [], ''
        for x in sorted(points):
            task = points[x]
            found = theory.ultimate_bound(task.scenario_path, task.sim, task.controller)
            if found is None:
                break
            xs.append(x)
            radii.append(found[0])
            what = found[1]
        if xs and len(xs) == len(points):
            out[label] = (xs, radii, what)
    return out


FORCE_METRICS = ('mean_force',)


def _contact_predictions(rows: list[dict[str, Any]], name: str, meta: dict[str, Any]
                         ) -> dict[str, float]:
    """The springs-in-series force of each row's run (by run_id) where the theory knows it."""
    from robot_control.study import theory
    if name not in FORCE_METRICS:
        return {}
    out = {}
    for run_id, task in _tasks_by_id(meta, rows).items():
        force = theory.contact_force(task.scenario_path, task.sim, task.controller)
        if force is None:
            return {}
        out[run_id] = force
    return out


def _measured_against(axis: Any, rows: list[dict[str, Any]], name: str,
                      predicted: dict[str, float], x_name: str, xs: list[Any]) -> None:
    """Measured (median of the ok runs per prediction) against predicted, one colour per x."""
    colours = dict(zip(xs, [f'C{i % 10}' for i in range(len(xs))]))
    for x in xs:
        mine = [r for r in rows if _axis(r[x_name]) == x and r['run_id'] in predicted]
        pairs: dict[float, list[float]] = {}
        for row in mine:
            if row['outcome'] == 'ok' and finite(row.get(name)):
                pairs.setdefault(predicted[row['run_id']], []).append(row[name])
        if pairs:
            axis.plot(list(pairs), [float(np.median(v)) for v in pairs.values()], 'o',
                      color=colours[x], label=f'{x_name} = {_text(x)}')
    values = list(predicted.values())
    span = [0.0, 1.05 * max(values)] if values else [0.0, 1.0]
    axis.plot(span, span, 'k--', lw=1.0, label='springs in series: K_d k_e / (K_d + k_e) p')
    axis.set_xlabel(f'predicted {name} (N)')
    axis.set_ylabel(f'measured {name} (N, median)')
    axis.grid(alpha=0.3)
    axis.legend(fontsize=7)


def _trace_groups(rows: list[dict[str, Any]], meta: dict[str, Any]
                  ) -> list[tuple[str, list[dict[str, Any]]]]:
    """Runs grouped by scenario (a categorical study), else by the first varied parameter of
    at most six values, else all together."""
    labels = list(dict.fromkeys(str(r['scenario']) for r in rows))
    if len(labels) > 1:
        return [(Path(label).stem, [r for r in rows if str(r['scenario']) == label])
                for label in labels]
    for column in meta.get('varied', []):
        values = list(dict.fromkeys(_hashable(r.get(column)) for r in rows))
        if 1 < len(values) <= 6:
            return [(f'{column} = {_text(v)}',
                     [r for r in rows if _hashable(r.get(column)) == v]) for v in values]
    return [('all runs', rows)]


def _traces(plt: Any, rows: list[dict[str, Any]], signal: str, meta: dict[str, Any],
            results: str | Path) -> Any:
    """The quantile bands over time of one traced signal (one panel per joint, four at most)."""
    from robot_control.study.metrics import TRACE_SIGNALS
    head = f'{TRACE_PREFIX}{signal}'
    columns = [c for c in dict.fromkeys(c for r in rows for c in r)
               if c == head or c.startswith(f'{head}.')]
    if signal not in TRACE_SIGNALS:
        raise ConfigError(f'--trace {signal}: unknown signal (known: '
                          f'{", ".join(TRACE_SIGNALS)})')
    if not columns:
        traced = sorted({c.split('.')[1] for r in rows for c in r
                         if c.startswith(TRACE_PREFIX) and c != f'{TRACE_PREFIX}time'})
        raise ConfigError(f'--trace {signal}: {results} has no trace of it (traced: '
                          f'{", ".join(traced) or "none: add traces: to the study file"})')
    shown = columns[:4]
    figure, axes = plt.subplots(len(shown), 1, figsize=(7.0, 2.8 * len(shown) + 0.6),
                                squeeze=False, sharex=True)
    for axis, column in zip(axes[:, 0], shown):
        for i, (label, members) in enumerate(_trace_groups(rows, meta)):
            ok = [r for r in members if r['outcome'] == 'ok' and r.get(column)]
            if not ok:
                continue
            length = max(len(r[column]) for r in ok)
            full = [r for r in ok if len(r[column]) == length]
            time = np.asarray(full[0][f'{TRACE_PREFIX}time'], dtype=float)
            values = np.asarray([r[column] for r in full], dtype=float)
            p10, p25, p50, p75, p90 = np.quantile(values, [0.1, 0.25, 0.5, 0.75, 0.9], axis=0)
            colour = f'C{i % 10}'
            axis.fill_between(time, p10, p90, color=colour, alpha=0.15, lw=0)
            axis.fill_between(time, p25, p75, color=colour, alpha=0.3, lw=0)
            axis.plot(time, p50, color=colour, lw=1.3, label=f'{label} ({len(full)} runs)')
        axis.set_ylabel(column.removeprefix(TRACE_PREFIX))
        axis.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=7)
    axes[0, 0].set_title(f'{signal}: median, 25-75 % and 10-90 % of the ok runs', fontsize=9)
    axes[-1, 0].set_xlabel('sim time (s)')
    figure.tight_layout()
    return figure
