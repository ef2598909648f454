"""``robot-control study``: run a study, summarise its rows, draw them.

    robot-control study STUDY.yaml --out RESULTS.parquet [--engine pool|ray] [--workers N]
                        [--address HOST:PORT] [--resume | --force]
    robot-control study show RESULTS.parquet [--metric NAME ...]
    robot-control study plot RESULTS.parquet -o FILE.png [--metric NAME | --trace SIGNAL]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any, Sequence, TextIO

from robot_control.errors import ConfigError


class _Parser(argparse.ArgumentParser):
    """argparse whose errors are one line (ConfigError: exit 2 through robot-control's main)."""

    def error(self, message: str) -> Any:  # type: ignore[override]
        """Raise instead of printing the usage."""
        raise ConfigError(f'study: {message} (robot-control study -h)')


def _run_parser() -> argparse.ArgumentParser:
    p = _Parser(prog='robot-control study', description='Run a study: many embedded runs, '
                'one Parquet row each (docs/studies.md). Also: study show RESULTS, study plot '
                'RESULTS -o FILE.')
    p.add_argument('study', help='the study file (config/studies/*.yaml)')
    p.add_argument('--out', required=True, help='the results (a Parquet dataset directory)')
    p.add_argument('--engine', default='pool', help='pool (default: local processes) or ray')
    p.add_argument('--workers', type=int, help='processes (pool; default: the cores) or the '
                   'most runs at once (ray; default: the cluster CPUs)')
    p.add_argument('--address', help='--engine ray: the cluster (host:port; default '
                   'RAY_ADDRESS, else a local cluster)')
    p.add_argument('--resume', action='store_true', help='keep the rows in --out and run only '
                   'the missing ones')
    p.add_argument('--force', action='store_true', help='replace an existing --out')
    p.add_argument('--quiet', action='store_true', help='no progress lines')
    return p


def run_study(study_file: str | Path, out: str | Path, engine_name: str = 'pool',
              workers: int | None = None, address: str | None = None, resume: bool = False,
              force: bool = False, stream: TextIO | None = None) -> dict[str, int]:
    """Run the study's missing rows into ``out``; the outcome counts of this session."""
    from robot_control.study.engine import ENGINES, Progress, engine
    from robot_control.study.spec import load_study
    from robot_control.study.store import ResultStore
    if engine_name not in ENGINES:
        raise ConfigError(f'--engine {engine_name!r}: unknown engine (known: '
                          f'{", ".join(ENGINES)})')
    if resume and force:
        raise ConfigError('--resume and --force: give one')
    study = load_study(study_file)
    out = Path(out)
    from robot_control.outputs import same_file
    if any(same_file(out, p) for p in [study.path] + [p for _, p in study.scenarios]):
        raise ConfigError(f'--out {out}: is an input; an input is never overwritten')
    if out.exists() and not (resume or force):
        raise ConfigError(f'--out {out}: exists; --resume to finish that study, --force to '
                          'replace it')
    runner = engine(engine_name, workers, address)  # (connects: an unreachable cluster stops
    try:                                             # here, before anything is written)
        meta = {'study': str(study.path), 'scenarios': [str(p) for _, p in study.scenarios],
                'varied': list(study.varied), 'kinds': dict(study.kinds),
                'measure': study.measure(), 'total': study.total}
        store = ResultStore(out, meta, resume=resume, force=force)
        done = set(store.done)
        todo = (t for t in study.tasks() if t.run_id not in done)
        left = study.total - sum(1 for t in study.tasks() if t.run_id in done) if done \
            else study.total
        progress = Progress(left, stream) if stream is not None else None
        if progress is not None and done:
            print(f'study: resuming, {study.total - left} of {study.total} runs already in '
                  f'{out}', file=stream)

        def on_row(row: dict[str, Any]) -> None:
            store.add(row)
            if progress is not None:
                progress.update(row)
        try:
            runner.run(todo, on_row)
        finally:
            store.close()
    finally:
        runner.close()
    return progress.counts if progress is not None else {}


def _run(argv: Sequence[str]) -> int:
    args = _run_parser().parse_args(argv)
    stream = None if args.quiet else sys.stderr
    try:
        counts = run_study(args.study, args.out, args.engine, args.workers, args.address,
                           args.resume, args.force, stream)
    except KeyboardInterrupt:
        print(f'study: interrupted; every finished row is in {args.out} '
              f'(--resume runs the rest)', file=sys.stderr)
        return 130
    total = sum(counts.values())
    print(f'{total} runs: ' + ', '.join(f'{n} {k}' for k, n in counts.items())
          + f' -> {Path(args.out).resolve()}')
    return 0


def _show(argv: Sequence[str]) -> int:
    p = _Parser(prog='robot-control study show', description='summary per varied value/cell')
    p.add_argument('results')
    p.add_argument('--metric', action='append', help='only these metrics (repeat)')
    args = p.parse_args(argv)
    from robot_control.study.plots import summary
    for line in summary(args.results, args.metric):
        print(line)
    return 0


def _plot(argv: Sequence[str]) -> int:
    p = _Parser(prog='robot-control study plot', description='draw a study')
    p.add_argument('results')
    p.add_argument('-o', '--output', required=True, help='the picture (.png, .pdf, .svg)')
    p.add_argument('--metric', help='the metric to draw (default: the first)')
    p.add_argument('--trace', metavar='SIGNAL', help='draw the quantile bands over time of '
                   'this traced signal (a study with traces:) instead')
    args = p.parse_args(argv)
    from robot_control.cli import PLOT_FORMATS, _writable
    output = Path(args.output)
    if output.suffix.lower() not in PLOT_FORMATS:
        raise ConfigError(f'--output {output}: the name must end in one of '
                          f'{", ".join(PLOT_FORMATS)}')
    _writable(output, 'output')
    from robot_control.study.plots import plot_results
    print(f'plot: {plot_results(args.results, output, args.metric, args.trace).resolve()}')
    return 0


def main(argv: Sequence[str]) -> int:
    """``robot-control study ...`` (errors: ConfigError, one line, exit 2 in the caller)."""
    argv = list(argv)
    if argv and argv[0] == 'show':
        return _show(argv[1:])
    if argv and argv[0] == 'plot':
        return _plot(argv[1:])
    if not argv or argv[0] in ('-h', '--help'):
        _run_parser().print_help()
        print(__doc__)
        return 0 if argv else 2
    return _run(argv)
