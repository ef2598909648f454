"""A study's rows summarised (``study show``) and drawn (``study plot``), theory on the data.

- one varied number: the metric's median against it with the 10-90 % band of its replicates,
  one line per scenario of a categorical study;
- two: a heat map of the median per cell with each cell's outcome (x diverged, R refused,
  ! failed); on a PID k_p x k_i map the Routh bound k_i < k_p (B + k_d) / J (eq 30) and the
  sampled-loop bound the controller checks (``theory.PidTheory``);
- random draws: a histogram of each metric (per scenario).

Quantiles are over the rows whose outcome is ``ok``.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Iterable, Sequence

import numpy as np

from robot_control.errors import ConfigError
from robot_control.study.engine import OUTCOMES
from robot_control.study.store import finite, read_meta, read_results

BOOKKEEPING = ('run_id', 'index', 'scenario', 'seed', 'outcome', 'reason', 'diverged_at',
               'ticks', 'wall_time')


def _load(results: str | Path) -> tuple[list[dict[str, Any]], dict[str, Any], list[str]]:
    rows = read_results(results).to_pylist()
    if not rows:
        raise ConfigError(f'{results}: no rows yet')
    meta = read_meta(results)
    varied = list(meta.get('varied', []))
    columns = list(rows[0])
    for row in rows[1:]:
        columns += [c for c in row if c not in columns]
    metrics = [c for c in columns if c not in BOOKKEEPING and c not in varied and
               any(finite(r.get(c)) for r in rows)]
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


def plot_results(results: str | Path, output: str | Path, metric: str | None = None) -> Path:
    """Draw a study (see the module's docstring); returns ``output``."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    rows, meta, metrics = _load(results)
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
        figure = _line(plt, rows, numbers[0], name, labels)
    else:
        figure = _heat_map(plt, rows, numbers[0], numbers[1], name, meta)
    figure.savefig(output, dpi=110)
    plt.close(figure)
    return output


def _ok_values(rows: list[dict[str, Any]], name: str) -> list[float]:
    return [r[name] for r in rows if r['outcome'] == 'ok' and finite(r.get(name))]


def _histograms(plt: Any, rows: list[dict[str, Any]], metrics: list[str], labels: list[str]
                ) -> Any:
    shown = metrics[:4]
    figure, axes = plt.subplots(1, len(shown), figsize=(4.2 * len(shown), 3.4), squeeze=False)
    for axis, name in zip(axes[0], shown):
        for label in labels:
            values = _ok_values([r for r in rows if str(r['scenario']) == label], name)
            if values:
                axis.hist(values, bins=min(30, max(5, len(values) // 5)), alpha=0.6,
                          label=Path(label).stem)
        axis.set_xlabel(name)
        axis.set_ylabel('runs')
    if len(labels) > 1:
        axes[0][0].legend(fontsize=7)
    figure.tight_layout()
    return figure


def _line(plt: Any, rows: list[dict[str, Any]], parameter: str, name: str,
          labels: list[str]) -> Any:
    figure, axis = plt.subplots(figsize=(6.4, 4.0))
    for label in labels:
        mine = [r for r in rows if str(r['scenario']) == label]
        xs = sorted({_axis(r[parameter]) for r in mine if finite(_axis(r.get(parameter)))})
        stats = [_quantiles(_ok_values([r for r in mine if _axis(r[parameter]) == x], name))
                 for x in xs]
        median = [s[0] for s in stats]
        line, = axis.plot(xs, median, marker='o', label=Path(label).stem)
        axis.fill_between(xs, [s[1] for s in stats], [s[2] for s in stats], alpha=0.25,
                          color=line.get_color())
        bad = [(_axis(r[parameter]), r['outcome']) for r in mine if r['outcome'] != 'ok']
        for x, outcome in bad:
            axis.annotate(outcome[0].upper(), (x, 0), xycoords=('data', 'axes fraction'),
                          color=line.get_color(), fontsize=7)
    axis.set_xlabel(parameter)
    axis.set_ylabel(f'{name} (median, 10-90 % band)')
    if len(labels) > 1:
        axis.legend(fontsize=8)
    axis.grid(alpha=0.3)
    figure.tight_layout()
    return figure


def _edges(centers: list[float]) -> np.ndarray:
    c = np.asarray(centers, dtype=float)
    if c.size == 1:
        return np.array([c[0] - 0.5, c[0] + 0.5])
    middle = 0.5 * (c[1:] + c[:-1])
    return np.concatenate([[2 * c[0] - middle[0]], middle, [2 * c[-1] - middle[-1]]])


def _heat_map(plt: Any, rows: list[dict[str, Any]], x_name: str, y_name: str, name: str,
              meta: dict[str, Any]) -> Any:
    xs = sorted({_axis(r[x_name]) for r in rows})
    ys = sorted({_axis(r[y_name]) for r in rows})
    grid = np.full((len(ys), len(xs)), np.nan)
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
