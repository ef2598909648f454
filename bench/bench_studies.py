"""Studies: throughput of the pool and Ray engines against one process, the engine's own cost
per run, and the peak memory of a long study against a short one, same run.

    .venv/bin/python bench/bench_studies.py [--quick]

The runs are config/pid_step.yaml for 2 s of sim (the issue's unit). Ours: the study engine;
bare: the same runs one after the other in this process through ``robot_control.runner.run``
(throughput) or ``run`` alone without the collector, the metrics and the row written (the
engine's cost). Memory: ``robot-control study`` in a fresh process on N very short runs, the
largest resident set of the study and its workers (ru_maxrss).
"""

from __future__ import annotations

import importlib.util
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from table import Row

REPO = Path(__file__).resolve().parents[1]
SCENARIO = REPO / 'config' / 'pid_step.yaml'
PROBE = '''
import resource, sys
from robot_control.cli import main
code = main(sys.argv[1:])
print('maxrss', max(resource.getrusage(who).ru_maxrss
                    for who in (resource.RUSAGE_SELF, resource.RUSAGE_CHILDREN)))
sys.exit(code)
'''


def _study(directory: Path, runs: int, duration: float) -> Path:
    """A k_p sweep of ``runs`` points (distinct runs) on the PID step."""
    path = directory / f'study_{runs}.yaml'
    path.write_text(f'scenario: {SCENARIO}\nduration: {duration}\n'
                    f'grid:\n  k_p: {{linspace: [0.002, 0.004, {runs}]}}\n'
                    'metrics: [rms_error, max_error, overshoot, settling_time, peak_voltage, '
                    'rms_current, saturation, energy]\n')
    return path


def _timed(engine, tasks) -> float:
    rows = []
    start = time.perf_counter()
    engine.run(tasks, rows.append)
    wall = time.perf_counter() - start
    assert len(rows) == len(tasks) and all(r['outcome'] == 'ok' for r in rows)
    return wall


def rows(quick: bool = False) -> list[Row]:
    """The table's rows."""
    from robot_control.runner import run, run_parameters
    from robot_control.scenario import load_scenario
    from robot_control.study.engine import PoolEngine, execute
    from robot_control.study.spec import load_study
    from robot_control.study.store import ResultStore
    runs = 8 if quick else 24
    out = []
    with tempfile.TemporaryDirectory() as tmp:
        directory = Path(tmp)
        study = load_study(_study(directory, runs, 2.0))
        tasks = list(study.tasks())
        execute(tasks[0])  # warm: imports, first build
        start = time.perf_counter()
        for task in tasks:
            execute(task)
        single = time.perf_counter() - start
        engine = PoolEngine(2)
        try:
            engine.run(tasks[:2], lambda row: None)  # start the workers (once per study)
            pool = _timed(engine, tasks)
        finally:
            engine.close()
        out.append(Row('study throughput', f'pool P=2 vs 2 x one process ({runs} runs of 2 s, '
                       'warm workers)', f'{runs / pool:.2f} runs/s',
                       f'{2 * runs / single:.2f} runs/s', single / (2 * pool), '>= 0.85'))
        # the engine's own cost: collector + metrics + the row written, against the bare run
        scenario = run_parameters(load_scenario(SCENARIO), controller=dict(tasks[1].controller),
                                  sim=dict(tasks[1].sim))
        repeats = 5 if quick else 15
        store = ResultStore(directory / 'cost.parquet', {'measure': study.measure()})
        bares, ours = [], []
        for i in range(repeats):  # interleaved, so a slower spell of the machine hits both
            bares.append(_time(lambda: run(scenario, 2.0)))
            begin = time.perf_counter()
            row = execute(tasks[1])
            store.add({**row, 'run_id': f'{row["run_id"]}-{i}'})
            ours.append(time.perf_counter() - begin)
        store.close()
        bare = statistics.median(bares)
        cost = statistics.median(ours) - bare
        out.append(Row('study engine cost per run', 'collector + metrics + row, 2 s PID run',
                       f'{1e3 * cost:.1f} ms ({100 * cost / bare:.1f} %)',
                       f'{1e3 * bare:.0f} ms bare run', bare / (bare + cost),
                       '<= 5 % of a run'))
        if importlib.util.find_spec('ray') is not None:
            from robot_control.study.engine import RayEngine
            engine = RayEngine(2)
            try:
                engine.run(tasks[:2], lambda row: None)  # warm the Ray workers
                ray_wall = _timed(engine, tasks)
            finally:
                engine.close()
            out.append(Row('study throughput', f'Ray local cluster (2 CPUs) vs pool P=2 '
                           f'({runs} runs of 2 s)', f'{runs / ray_wall:.2f} runs/s',
                           f'{runs / pool:.2f} runs/s pool', pool / ray_wall, '>= 0.8'))
        else:
            out.append(Row('study throughput', 'Ray: not installed (pip install .[ray])', '',
                           '', None, '>= 0.8'))
        small, large = (100, 1000) if quick else (100, 5000)
        peaks = {n: _peak(directory, n) for n in (small, large)}
        out.append(Row('study peak memory', f'{large} runs vs {small} (0.01 s runs, pool P=2)',
                       f'{peaks[large] / 1024:.0f} MiB', f'{peaks[small] / 1024:.0f} MiB',
                       peaks[small] / peaks[large], 'within 20 %'))
    return out


def _time(function) -> float:
    start = time.perf_counter()
    function()
    return time.perf_counter() - start


def _peak(directory: Path, runs: int) -> int:
    """ru_maxrss (KiB) of ``robot-control study`` on ``runs`` very short runs."""
    study = _study(directory, runs, 0.01)
    out = directory / f'memory_{runs}.parquet'
    result = subprocess.run([sys.executable, '-c', PROBE, 'study', str(study), '--out',
                             str(out), '--workers', '2', '--quiet'], capture_output=True,
                            text=True, check=True, cwd=REPO)
    return int(result.stdout.split('maxrss')[-1])


if __name__ == '__main__':
    from table import markdown
    print(markdown(rows('--quick' in sys.argv)))
