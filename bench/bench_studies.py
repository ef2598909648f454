"""Studies: throughput of the pool and Ray engines against one process, the engine's own cost
per run, and the peak memory of a long study against a short one, same run.

    .venv/bin/python bench/bench_studies.py [--quick]

The runs are config/pid_step.yaml for 2 s of sim (the issue's unit). Ours: the study engine;
bare: the same runs one after the other in this process through ``execute`` (throughput) or
``robot_control.runner.run`` alone without the collector, the metrics and the row written
(the engine's cost).

A shared machine gives the pool less than its cores, which no engine can mend: next to the
wall-clock ratio the table says how many cores the pool's workers got (their CPU seconds from
/proc over the wall time) and the ratio of CPU seconds per run, single process over pool
worker -- 1.00 when the engine adds nothing to a run, which is what the wall ratio becomes on
an idle machine. The engine's cost is measured in CPU seconds too, for the same reason, and
where valgrind is installed in instructions (callgrind, as bench_instructions counts them: a
fresh process, the counted call inside ``functools.reduce``), which no load moves.

Memory: ``robot-control study`` in a fresh process on N very short runs (0.01 s), the largest
resident set of the study, its forkserver and its workers together (their RSS from /proc,
sampled every 50 ms), and the largest single process's ru_maxrss.
"""

from __future__ import annotations

import functools
import importlib.util
import os
import re
import shutil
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
TICK = os.sysconf('SC_CLK_TCK') if hasattr(os, 'sysconf') else 100


def _study(directory: Path, runs: int, duration: float) -> Path:
    """A k_p sweep of ``runs`` points (distinct runs) on the PID step."""
    path = directory / f'study_{runs}.yaml'
    path.write_text(f'scenario: {SCENARIO}\nduration: {duration}\n'
                    f'grid:\n  k_p: {{linspace: [0.002, 0.004, {runs}]}}\n'
                    'metrics: [rms_error, max_error, overshoot, settling_time, peak_voltage, '
                    'rms_current, saturation, energy]\n')
    return path


def _cpu_seconds(pid: int) -> float:
    """utime + stime of a process (/proc; 0 where it is gone)."""
    try:
        with open(f'/proc/{pid}/stat') as stat:
            fields = stat.read().rsplit(')', 1)[1].split()
    except OSError:
        return 0.0
    return (int(fields[11]) + int(fields[12])) / TICK


def _timed(engine, tasks, pids=None) -> tuple[float, float]:
    """(wall s, the workers' CPU s) of the engine running ``tasks``."""
    rows = []
    before = sum(_cpu_seconds(p) for p in pids or ())
    start = time.perf_counter()
    engine.run(tasks, rows.append)
    wall = time.perf_counter() - start
    cpu = sum(_cpu_seconds(p) for p in pids or ()) - before
    assert len(rows) == len(tasks) and all(r['outcome'] == 'ok' for r in rows)
    return wall, cpu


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
        load = os.getloadavg()[0]
        engine = PoolEngine(2)
        ray_engine = None
        if importlib.util.find_spec('ray') is not None:
            from robot_control.study.engine import RayEngine
            ray_engine = RayEngine(2)
        singles, pools, rays = [], [], []
        try:
            engine.run(tasks[:2], lambda row: None)  # start the workers (once per study)
            if ray_engine is not None:
                ray_engine.run(tasks[:2], lambda row: None)  # and Ray's
            for _ in range(2 if quick else 3):  # rounds: a slower spell hits every engine
                start, cpu_start = time.perf_counter(), time.process_time()
                for task in tasks:
                    execute(task)
                singles.append((time.perf_counter() - start, time.process_time() - cpu_start))
                pools.append(_timed(engine, tasks, engine.worker_pids()))
                if ray_engine is not None:
                    rays.append(_timed(ray_engine, tasks)[0])
        finally:
            engine.close()
            if ray_engine is not None:
                ray_engine.close()
        # each engine's best round: what it does when the machine lets it
        single, single_cpu = min(singles)
        pool, pool_cpu = min(pools)
        cores = f'; its workers got {pool_cpu / pool:.2f} cores of 2' if pool_cpu else ''
        out.append(Row('study throughput', f'pool P=2 vs 2 x one process ({runs} runs of 2 s, '
                       f'warm workers, best of {len(pools)} rounds; load average {load:.1f} on '
                       f'{os.cpu_count()} cores{cores})', f'{runs / pool:.2f} runs/s',
                       f'{2 * runs / single:.2f} runs/s', single / (2 * pool), '>= 0.85'))
        if pool_cpu:
            out.append(Row('study throughput', 'CPU s per run: one process vs a pool worker '
                           '(what the wall ratio is on an idle machine)',
                           f'{1e3 * pool_cpu / runs:.0f} ms', f'{1e3 * single_cpu / runs:.0f} ms',
                           single_cpu / pool_cpu, '>= 0.85'))
        if rays:
            ray_wall = min(rays)
            out.append(Row('study throughput', f'Ray local cluster (2 CPUs) vs pool P=2 '
                           f'({runs} runs of 2 s, best of {len(rays)} rounds each)',
                           f'{runs / ray_wall:.2f} runs/s', f'{runs / pool:.2f} runs/s pool',
                           pool / ray_wall, '>= 0.8'))
        else:
            out.append(Row('study throughput', 'Ray: not installed (pip install .[ray])', '',
                           '', None, '>= 0.8'))
        # the engine's own cost: collector + metrics + the row written, against the bare run
        scenario = run_parameters(load_scenario(SCENARIO), controller=dict(tasks[1].controller),
                                  sim=dict(tasks[1].sim))
        repeats = 5 if quick else 15
        store = ResultStore(directory / 'cost.parquet', {'measure': study.measure()})
        bares, ours = [], []
        for i in range(repeats):  # interleaved, so a slower spell of the machine hits both
            bares.append(_cpu(lambda: run(scenario, 2.0)))
            begin = time.process_time()
            row = execute(tasks[1])
            store.add({**row, 'run_id': f'{row["run_id"]}-{i}'})
            ours.append(time.process_time() - begin)
        store.close()
        bare = statistics.median(bares)
        cost = statistics.median(ours) - bare
        out.append(Row('study engine cost per run', 'collector + metrics + row, 2 s PID run '
                       '(CPU s, medians)', f'{1e3 * cost:.1f} ms ({100 * cost / bare:.1f} %)',
                       f'{1e3 * bare:.0f} ms bare run', bare / (bare + cost),
                       '<= 5 % of a run'))
        if shutil.which('valgrind') is not None:
            bare_count, ours_count = _count('bare'), _count('ours')
            cost = ours_count - bare_count
            out.append(Row('study engine cost per run', 'collector + metrics + row, 2 s PID run '
                           '(instructions, callgrind)',
                           f'{cost / 1e6:.1f} M ({100 * cost / bare_count:.1f} %)',
                           f'{bare_count / 1e6:.0f} M bare run', bare_count / ours_count,
                           '<= 5 % of a run'))
        small, large = (100, 1000) if quick else (100, 5000)
        peaks = {n: _peak(directory, n) for n in (small, large)}
        out.append(Row('study peak memory', f'{large} runs vs {small} (0.01 s runs, pool P=2): '
                       'the study, forkserver and workers together',
                       f'{peaks[large][0] / 2**20:.0f} MiB', f'{peaks[small][0] / 2**20:.0f} MiB',
                       peaks[small][0] / peaks[large][0], 'within 20 %'))
        out.append(Row('study peak memory', f'{large} runs vs {small}: the largest process '
                       '(ru_maxrss)', f'{peaks[large][1] / 1024:.0f} MiB',
                       f'{peaks[small][1] / 1024:.0f} MiB', peaks[small][1] / peaks[large][1],
                       'within 20 %'))
    return out


def _count(case: str) -> int:
    """Instructions of one 2 s PID run, bare (``run``) or as the engine runs it (``execute``
    and the row written), counted by callgrind in a fresh process."""
    environment = dict(os.environ, PYTHONHASHSEED='0', OPENBLAS_NUM_THREADS='1')
    command = ['valgrind', '--tool=callgrind', '--callgrind-out-file=/dev/null',
               '--toggle-collect=functools_reduce', sys.executable, __file__, '--count', case]
    done = subprocess.run(command, cwd=REPO / 'bench', env=environment, capture_output=True,
                          text=True, check=True)
    counted = re.search(r'Collected : (\d+)', done.stderr)
    if counted is None:
        raise RuntimeError(f'callgrind counted nothing for {case}: {done.stderr[-500:]}')
    return int(counted.group(1))


def _serve_count(case: str) -> None:
    """The counted process: one warm-up, then the case inside one reduce call. (The row goes
    to the journal; the part the store writes every 256 rows -- or 30 s, which callgrind's
    slowness would make every row -- is left out: 1/256 of a part's write per row.)"""
    from robot_control.study import store as store_module
    store_module.PART_SECONDS = float('inf')
    from robot_control.runner import run, run_parameters
    from robot_control.scenario import load_scenario
    from robot_control.study.engine import execute
    from robot_control.study.spec import load_study
    from robot_control.study.store import ResultStore
    with tempfile.TemporaryDirectory() as tmp:
        study = load_study(_study(Path(tmp), 8, 2.0))
        task = list(study.tasks())[1]
        scenario = run_parameters(load_scenario(SCENARIO), controller=dict(task.controller),
                                  sim=dict(task.sim))
        store = ResultStore(Path(tmp) / 'counted.parquet', {'measure': study.measure()})
        done = []

        def ours() -> None:
            row = execute(task)
            store.add({**row, 'run_id': f'{row["run_id"]}-{len(done)}'})
            done.append(row)
        case_function = ours if case == 'ours' else (lambda: run(scenario, 2.0))
        import gc
        case_function()
        gc.collect()
        functools.reduce(lambda _, __: case_function(), range(1), None)
        store.close()


def _cpu(function) -> float:
    start = time.process_time()
    function()
    return time.process_time() - start


def _tree_rss(root: int) -> int:
    """Bytes resident in ``root`` and every process below it (/proc)."""
    parents: dict[int, int] = {}
    sizes: dict[int, int] = {}
    for entry in os.listdir('/proc'):
        if not entry.isdigit():
            continue
        try:
            with open(f'/proc/{entry}/stat') as stat:
                fields = stat.read().rsplit(')', 1)[1].split()
        except OSError:
            continue
        parents[int(entry)] = int(fields[1])
        sizes[int(entry)] = int(fields[21]) * os.sysconf('SC_PAGE_SIZE')
    total, below = 0, {root}
    changed = True
    while changed:
        changed = False
        for pid, parent in parents.items():
            if parent in below and pid not in below:
                below.add(pid)
                changed = True
    for pid in below:
        total += sizes.get(pid, 0)
    return total


def _peak(directory: Path, runs: int) -> tuple[int, int]:
    """(largest RSS of the process tree in bytes, largest ru_maxrss in KiB) of
    ``robot-control study`` on ``runs`` very short runs."""
    study = _study(directory, runs, 0.01)
    out = directory / f'memory_{runs}.parquet'
    process = subprocess.Popen([sys.executable, '-c', PROBE, 'study', str(study), '--out',
                                str(out), '--workers', '2', '--quiet'], stdout=subprocess.PIPE,
                               text=True, cwd=REPO)
    largest = 0
    while process.poll() is None:
        largest = max(largest, _tree_rss(process.pid))
        time.sleep(0.05)
    stdout = process.stdout.read() if process.stdout else ''
    assert process.returncode == 0, stdout
    return largest, int(stdout.split('maxrss')[-1])


if __name__ == '__main__':
    if '--count' in sys.argv:
        _serve_count(sys.argv[sys.argv.index('--count') + 1])
    else:
        from table import markdown
        print(markdown(rows('--quick' in sys.argv)))
