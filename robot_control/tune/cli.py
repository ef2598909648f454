"""``robot-control tune``: search gains inside the theory's limits; evaluate a parameter file.

    robot-control tune TUNE.yaml --out DIR [--engine pool|ray] [--workers N]
                       [--address HOST:PORT] [--resume] [--quiet] [--no-plots]
    robot-control tune evaluate TUNE.yaml --params FILE.yaml [--workers N]
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path
from typing import Any, Sequence, TextIO

from robot_control.errors import ConfigError


class _Parser(argparse.ArgumentParser):
    """argparse whose errors are one line (ConfigError: exit 2 through robot-control's main)."""

    def error(self, message: str) -> Any:  # type: ignore[override]
        """Raise instead of printing the usage."""
        raise ConfigError(f'tune: {message} (robot-control tune -h)')


def _run_parser() -> argparse.ArgumentParser:
    p = _Parser(prog='robot-control tune', description="Search the gains of a scenario's "
                'controller with Optuna, every proposal checked by the controller first '
                '(docs/tuning.md). Also: tune evaluate TUNE --params FILE.')
    p.add_argument('tune', help='the tune file (config/tuning/*.yaml)')
    p.add_argument('--out', required=True, help='the directory: storage (tune.db), best.yaml, '
                   'report.md, plots')
    p.add_argument('--engine', default='pool', help='pool (default: local processes) or ray')
    p.add_argument('--workers', type=int, help='processes (pool; default: the cores) or the '
                   'most runs at once (ray); 1: one trial at a time (reproducible)')
    p.add_argument('--address', help='--engine ray: the cluster (host:port)')
    p.add_argument('--resume', action='store_true', help='go on with the tune in --out')
    p.add_argument('--quiet', action='store_true', help='no progress lines')
    p.add_argument('--no-plots', action='store_true', help='the report without its pictures')
    return p


def _check_out(out: Path, tune: Any, resume: bool) -> None:
    """A new, empty or absent DIR (or with --resume, a tune's DIR); never an input."""
    from robot_control.tune.search import STORAGE_FILE
    inputs = [tune.path] + [p for _, p in tune.study.scenarios]
    from robot_control.outputs import same_file
    if any(same_file(out, p) for p in inputs):
        raise ConfigError(f'--out {out}: is an input; an input is never overwritten')
    if resume:
        if not (out / STORAGE_FILE).is_file():
            raise ConfigError(f'--resume: {out} holds no tune ({STORAGE_FILE})')
        return
    if out.exists() and not out.is_dir():
        raise ConfigError(f'--out {out}: is a file; give a directory')
    if (out / STORAGE_FILE).exists():
        raise ConfigError(f'--out {out}: holds a tune already; --resume to go on with it, '
                          'or give another --out')
    if out.is_dir() and any(out.iterdir()):
        raise ConfigError(f'--out {out}: not empty; give a new or empty directory')
    parent = out.resolve().parent
    while not parent.exists():
        parent = parent.parent
    if not os.access(parent, os.W_OK):
        raise ConfigError(f'--out {out}: cannot write in {parent}')


def run_tune(tune_file: str | Path, out: str | Path, engine_name: str = 'pool',
             workers: int | None = None, address: str | None = None, resume: bool = False,
             stream: TextIO | None = None, command: str = '', plots: bool = True
             ) -> dict[str, Any]:
    """Run the tune's missing trials into ``out`` and write its report; the summary."""
    from robot_control.study.engine import ENGINES, engine
    from robot_control.tune.report import write_report
    from robot_control.tune.search import Progress, Search, import_optuna, run_search
    from robot_control.tune.spec import load_tune
    if engine_name not in ENGINES:
        raise ConfigError(f'--engine {engine_name!r}: unknown engine (known: '
                          f'{", ".join(ENGINES)})')
    tune = load_tune(tune_file)
    out = Path(out)
    _check_out(out, tune, resume)
    import_optuna()
    runner = engine(engine_name, workers, address)
    try:
        out.mkdir(parents=True, exist_ok=True)
        sequential = runner.workers == 1
        search = Search(tune, out, resume=resume, parallel=not sequential)
        done = len(search.finished())
        progress = Progress(tune.trials, stream) if stream is not None else None
        if progress is not None:
            progress.done = done
            if resume:
                print(f'tune: resuming, {done} of {tune.trials} trials already in {out}',
                      file=stream)
        run_search(search, runner, sequential, progress.update if progress else
                   (lambda told: None))
        return write_report(tune, search, out, runner, command, plots)
    finally:
        runner.close()


def _run(argv: Sequence[str]) -> int:
    args = _run_parser().parse_args(argv)
    stream = None if args.quiet else sys.stderr
    command = 'robot-control tune ' + ' '.join(argv)
    try:
        summary = run_tune(args.tune, args.out, args.engine, args.workers, args.address,
                           args.resume, stream, command, not args.no_plots)
    except KeyboardInterrupt:
        print(f'tune: interrupted; every finished trial is in {args.out} (--resume goes on)',
              file=sys.stderr)
        return 130
    tally = summary['counts']
    print(f'{tally["trials"]} trials: {tally["ok"]} run ({tally["infeasible"]} infeasible), '
          f'{tally["refused"]} refused ({tally["refused_simulated"]} of them simulated), '
          f'{tally["diverged"]} '
          f'diverged, {tally["failed"]} failed')
    if 'best' in summary:
        print(f'best trial {summary["best"]["trial"]}: ' + ', '.join(
            f'{name}={value:.6g}' for name, value in zip(summary['objectives'],
                                                          summary['best']['values']))
              + (f' ({summary["factor"]:.4g}x better than the scenario\'s gains)'
                 if 'factor' in summary else ''))
        print(f'best:   {(Path(args.out) / "best.yaml").resolve()}')
    print(f'report: {(Path(args.out) / "report.md").resolve()}')
    return 0


def evaluate_file(tune_file: str | Path, params: str | Path, workers: int | None = 1
                  ) -> Any:
    """The tune's objectives for the controller parameters of a parameter file."""
    from robot_control.scenario import load_scenario
    from robot_control.study.engine import engine
    from robot_control.tune.report import evaluate
    from robot_control.tune.spec import load_tune
    tune = load_tune(tune_file)
    scenario = load_scenario(params)
    if scenario.controller_name != tune.controller:
        raise ConfigError(f'--params {params}: configures {scenario.controller_name}; the tune '
                          f'searches {tune.controller}')
    runner = engine('pool', workers)
    try:
        return evaluate(tune, {Path(params).name: dict(scenario.controller)}, runner)[0]
    finally:
        runner.close()


def _evaluate(argv: Sequence[str]) -> int:
    p = _Parser(prog='robot-control tune evaluate', description="the tune's objectives for the "
                'controller section of a parameter file (e.g. DIR/best.yaml)')
    p.add_argument('tune')
    p.add_argument('--params', required=True, help='a ROS 2 parameter file')
    p.add_argument('--workers', type=int, default=1)
    args = p.parse_args(argv)
    from robot_control.tune.spec import load_tune
    tune = load_tune(args.tune)
    result = evaluate_file(args.tune, args.params, args.workers)
    if result.outcome != 'ok':
        print(f'{args.params}: {result.outcome}: {result.reason}')
        return 1
    print(', '.join(f'{o.name}={v!r}' for o, v in zip(tune.objectives, result.values or [])))
    if result.radius is not None:
        print(f'largest |z| of the sampled loop: {result.radius:.6g}')
    return 0


def main(argv: Sequence[str]) -> int:
    """``robot-control tune ...`` (errors: ConfigError, one line, exit 2 in the caller)."""
    argv = list(argv)
    if argv and argv[0] == 'evaluate':
        return _evaluate(argv[1:])
    if not argv or argv[0] in ('-h', '--help'):
        _run_parser().print_help()
        print(__doc__)
        return 0 if argv else 2
    return _run(argv)
