"""Running a study: one embedded lockstep run per Task, on a process pool or a Ray cluster.

``execute`` is the unit of work every engine calls, in a worker that stays alive for the
whole study (the imports, the scenario files read once, the MuJoCo and Pinocchio models of each
robot built once: ``sim_bridge.robots`` and ``robot_control.dynamics`` keep them per process):
the run, its metrics, its row. The
row depends only on the Task, never on the worker or the engine, so one study gives the same
rows (bit-identical metrics) with 1 or N workers, on the pool or on Ray.

A worker that dies mid-run (killed, out of memory) costs the runs it held a retry, never a
lost or a duplicated row: a row exists only once its run returned, and it is written once.
"""

from __future__ import annotations

import math
import os
import socket
import sys
import time
from collections import deque
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from typing import Any, Callable, Iterable, Iterator, TextIO

import numpy as np

from robot_control.errors import ConfigError, GainError
from robot_control.study.spec import Task

ENGINES = ('pool', 'ray')
RETRIES = 2  # a run whose worker died is tried this many more times, then ``failed``
OUTCOMES = ('ok', 'refused', 'diverged', 'failed')

_SCENARIOS: dict[str, Any] = {}  # per worker: scenario files read once


def _scenario(path: str) -> Any:
    from robot_control.scenario import load_scenario
    if path not in _SCENARIOS:
        _SCENARIOS[path] = load_scenario(path)
    return _SCENARIOS[path]


def base_row(task: Task) -> dict[str, Any]:
    """The columns every row has before its run: id, place, scenario, values, seed."""
    row: dict[str, Any] = {'run_id': task.run_id, 'index': task.index,
                           'scenario': task.scenario}
    row.update(task.values)
    row.update({'seed': task.seed, 'outcome': 'ok', 'reason': '', 'diverged_at': None,
                'ticks': 0})
    return row


def failed_row(task: Task, reason: str, wall_time: float = 0.0) -> dict[str, Any]:
    """The row of a run that could not give one."""
    row = base_row(task)
    row.update(outcome='failed', reason=reason, wall_time=wall_time)
    return row


def execute(task: Task) -> dict[str, Any]:
    """Run one Task and measure it: its row (outcome ok, refused, diverged or failed)."""
    from robot_control.runner import run, run_parameters
    from robot_control.study import metrics
    start = time.perf_counter()
    row = base_row(task)
    plant: list[Any] = []  # the plant, once its first tick began (none: never simulated)

    def on_tick(plant_now: Any, controller: Any, k: int) -> None:
        if k == 0:
            plant.append(plant_now)
    try:
        metrics.load_modules(task.modules)
        scenario = run_parameters(_scenario(task.scenario_path), sim=task.sim,
                                  controller=task.controller)
        try:
            # the law's state fields the metrics read: kept by the runner's own loop
            log = run(scenario, task.duration, on_tick=on_tick, keep_state=metrics.COLLECTED)
        except (GainError, ConfigError) as error:
            if plant:
                raise
            row.update(outcome='refused', reason=str(error))  # built, refused, never run
            row['wall_time'] = time.perf_counter() - start
            return row
        row['ticks'] = log.ticks
        sim = plant[0]
        dt = float(sim.parameters['control_period'])
        if log.fault:
            row.update(outcome='diverged', reason=log.fault, diverged_at=float(sim.time))
        states = {name: np.asarray(rows) for name, rows in log.states.items()}
        runrecord = metrics.record(log, states, sim.description, dt, task.window,
                                   task.options)
        try:
            row.update(metrics.compute(runrecord, task.metrics))
            if task.traces:
                row.update(metrics.traces(runrecord, task.traces, task.trace_points))
        except Exception:
            if not log.fault:
                raise
            # a diverged run's arrays may defeat a metric: its columns stay null
    except Exception as error:  # noqa: BLE001 - any exception is this run's failure
        row.update(outcome='failed', reason=f'{type(error).__name__}: {error}')
    row['wall_time'] = time.perf_counter() - start
    return row


def worker_cache_info() -> dict[str, tuple[int, int]]:
    """(hits, misses) of this process's model caches: the compiled MuJoCo models and the
    Pinocchio models it keeps per robot (a worker builds each once; tests ask a worker)."""
    from robot_control.dynamics import model_cache_info as pinocchio_info
    from sim_bridge.robots import model_cache_info as mujoco_info
    return {name: (info.hits, info.misses) for name, info in
            (('mujoco', mujoco_info()), ('pinocchio', pinocchio_info()))}


def _warm() -> None:
    """A pool worker's start: import what every run needs, once."""
    import robot_control.runner  # noqa: F401
    import robot_control.study.metrics  # noqa: F401


class PoolEngine:
    """A local process pool (forkserver; workers stay alive for the study)."""

    name = 'pool'

    def __init__(self, workers: int | None = None) -> None:
        """``workers``: processes (default: the cores)."""
        self.workers = workers or os.cpu_count() or 1
        self._executor: ProcessPoolExecutor | None = None

    def _start(self) -> ProcessPoolExecutor:
        import multiprocessing
        context = multiprocessing.get_context('forkserver')
        context.set_forkserver_preload(['robot_control.study.engine', 'robot_control.runner'])
        return ProcessPoolExecutor(self.workers, mp_context=context, initializer=_warm)

    def run(self, tasks: Iterable[Task], on_row: Callable[[dict[str, Any]], None],
            retries: int = RETRIES) -> None:
        """Run every task, calling ``on_row`` with each row as it finishes."""
        source: Iterator[Task] = iter(tasks)
        again: deque[tuple[Task, int]] = deque()
        inflight: dict[Future, tuple[Task, int]] = {}
        limit = 2 * self.workers
        if self._executor is None:  # (kept between calls: the workers stay warm)
            self._executor = self._start()
        executor = self._executor

        def refill() -> None:
            while len(inflight) < limit:
                if again:
                    task, tries = again.popleft()
                else:
                    nxt = next(source, None)
                    if nxt is None:
                        return
                    task, tries = nxt, 0
                inflight[executor.submit(execute, task)] = (task, tries)

        def settle(future: Future) -> bool:
            task, tries = inflight.pop(future)
            try:
                on_row(future.result())
            except BrokenProcessPool:
                if tries >= retries:
                    on_row(failed_row(task, f'the worker process died {tries + 1} times '
                                            'running it'))
                else:
                    again.append((task, tries + 1))
                return True
            except Exception as error:  # noqa: BLE001 - e.g. a row that cannot be pickled
                on_row(failed_row(task, f'{type(error).__name__}: {error}'))
            return False
        try:
            refill()
            while inflight:
                done, _ = wait(list(inflight), return_when=FIRST_COMPLETED)
                broken = any([settle(f) for f in done])
                if broken:  # every run the pool held is lost with it: each gets a retry
                    wait(list(inflight))
                    for future in list(inflight):
                        settle(future)
                    executor.shutdown(wait=True, cancel_futures=True)
                    executor = self._executor = self._start()
                refill()
        except BaseException:  # Ctrl-C, or on_row raised: no run goes on without a row
            self.close()
            raise

    def worker_pids(self) -> list[int]:
        """The pool's worker processes (tests kill one)."""
        executor = self._executor
        processes = getattr(executor, '_processes', None) or {}
        return list(processes)

    def close(self) -> None:
        """Stop the workers (runs not finished are cancelled: no row)."""
        if self._executor is not None:
            self._executor.shutdown(wait=True, cancel_futures=True)
            self._executor = None


def import_ray() -> Any:
    """Ray, or one line saying how to install it."""
    try:
        import ray
    except ImportError:
        raise ConfigError("--engine ray: ray is not installed (pip install 'robot_control[ray]'"
                          ' or pip install ray)') from None
    return ray


def check_reachable(address: str, timeout: float = 3.0) -> None:
    """Refuse a Ray address ``host:port`` that nothing listens on, before anything runs."""
    if address in ('auto', 'local'):
        return
    host, _, port = address.removeprefix('ray://').rpartition(':')
    try:
        number = int(port)
    except ValueError:
        raise ConfigError(f'--address {address}: expected host:port') from None
    try:
        with socket.create_connection((host or '127.0.0.1', number), timeout=timeout):
            pass
    except OSError as error:
        raise ConfigError(f'--address {address}: no Ray cluster reachable there '
                          f'({error.strerror or error})') from None


class RayEngine:
    """A Ray cluster: ``address`` (or RAY_ADDRESS), else a local one started here."""

    name = 'ray'

    def __init__(self, workers: int | None = None, address: str | None = None) -> None:
        """Connect now (an unreachable cluster is refused before any run)."""
        ray = self.ray = import_ray()
        address = address or os.environ.get('RAY_ADDRESS') or None
        self.started_here = address is None
        if address is not None:
            check_reachable(address)
        try:
            if address is None:  # a local cluster on loopback, stopped at close
                ray.init(address='local', num_cpus=workers or os.cpu_count(),
                         include_dashboard=False, _node_ip_address='127.0.0.1',
                         log_to_driver=False, configure_logging=False)
            else:  # (a cluster on a loopback address: this driver joins it there too)
                host = address.removeprefix('ray://').rpartition(':')[0]
                loopback = {'_node_ip_address': host} if host.startswith('127.') else {}
                ray.init(address=address, log_to_driver=False, configure_logging=False,
                         **loopback)
        except (ConnectionError, RuntimeError, ValueError) as error:
            raise ConfigError(f'--engine ray: cannot connect to {address or "a local cluster"}'
                              f': {str(error).splitlines()[0] if str(error) else error}'
                              ) from None
        cpus = int(ray.cluster_resources().get('CPU', 1))
        self.workers = min(workers, cpus) if workers else cpus

    def run(self, tasks: Iterable[Task], on_row: Callable[[dict[str, Any]], None],
            retries: int = RETRIES) -> None:
        """Run every task on the cluster (a dead worker: Ray retries the run)."""
        ray = self.ray
        remote = ray.remote(num_cpus=1, max_retries=retries)(execute)
        source = iter(tasks)
        inflight: dict[Any, Task] = {}
        limit = 2 * self.workers
        while True:
            while len(inflight) < limit:
                task = next(source, None)
                if task is None:
                    break
                inflight[remote.remote(task)] = task
            if not inflight:
                return
            ready, _ = ray.wait(list(inflight), num_returns=1)
            for ref in ready:
                task = inflight.pop(ref)
                try:
                    on_row(ray.get(ref))
                except ray.exceptions.RayError as error:
                    on_row(failed_row(task, f'ray: {type(error).__name__}: '
                                            f'{str(error).splitlines()[0]}'))

    def close(self) -> None:
        """Disconnect (and stop the local cluster this started)."""
        self.ray.shutdown()


def engine(name: str, workers: int | None = None, address: str | None = None) -> Any:
    """The engine by name (checked: one line for an unknown one)."""
    if name not in ENGINES:
        raise ConfigError(f'--engine {name!r}: unknown engine (known: {", ".join(ENGINES)})')
    if workers is not None and workers < 1:
        raise ConfigError(f'--workers {workers}: give at least 1')
    if name == 'ray':
        return RayEngine(workers, address)
    if address:
        raise ConfigError('--address is for --engine ray')
    return PoolEngine(workers)


@dataclass
class Progress:
    """Runs done / total, failures, ETA: one line redrawn on a terminal, plain lines else."""

    total: int
    stream: TextIO = field(default_factory=lambda: sys.stderr)
    done: int = 0
    counts: dict[str, int] = field(default_factory=lambda: dict.fromkeys(OUTCOMES, 0))
    _start: float = field(default_factory=time.monotonic)
    _last: float = 0.0

    def update(self, row: dict[str, Any]) -> None:
        """Count one finished row and report when due."""
        self.done += 1
        self.counts[row['outcome']] = self.counts.get(row['outcome'], 0) + 1
        now = time.monotonic()
        tty = getattr(self.stream, 'isatty', lambda: False)()
        if self.done == self.total or now - self._last >= (0.2 if tty else 10.0):
            self._last = now
            end = '\r' if tty and self.done < self.total else '\n'
            print(self.line(now), end=end, file=self.stream, flush=True)

    def line(self, now: float | None = None) -> str:
        """'study: 12/400 runs, 1 failed, 0 diverged, 2 refused, ETA 3m20s'."""
        elapsed = (now or time.monotonic()) - self._start
        left = self.total - self.done
        eta = elapsed / self.done * left if self.done else math.nan
        text = (f'study: {self.done}/{self.total} runs, {self.counts["failed"]} failed, '
                f'{self.counts["diverged"]} diverged, {self.counts["refused"]} refused')
        if left and math.isfinite(eta):
            text += f', ETA {int(eta // 60)}m{int(eta % 60):02d}s'
        elif not left:
            text += f', {elapsed:.1f} s'
        return text
