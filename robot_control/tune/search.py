"""The search: an Optuna study in SQLite, proposals checked by the controller, runs on an engine.

Per trial: Optuna proposes the searched numbers (``Search.ask``); the controller's own check --
what its node's on-set callback runs, ``Controller.validated`` -- judges the whole gain set on
every plant of the plan (``Search.check``). A refused set is never simulated: the trial is told
PRUNED with ``outcome: refused`` and the reason in its user attrs (no ``runs``), and -- where
the tune has
constraints -- a violated constraint, so TPE counts it among the bad trials and learns where the
boundary is. An accepted set runs the plan's runs (robot_control.study.engine's Tasks, on the
studies' process pool or Ray); its rows give the objectives (combined over the runs) and the
constraints (Trial.set_constraint; every run must keep each one), and the trial is told
COMPLETE. A run the plant's fault latch stopped makes the trial PRUNED with ``outcome:
diverged``; a run that raised makes it FAIL (``outcome: failed``).

The storage is SQLite (``DIR/tune.db``, study ``tune``), so ``optuna-dashboard`` and
``optuna.load_study`` read it and a tune is resumable: ``--resume`` finds the finished trials
there and runs only the rest; the trials a kill left RUNNING are told FAIL (``outcome:
interrupted``) and their proposals queued again (Optuna's enqueue_trial). The sampler is seeded
(TPESampler(seed=seed + the trials already in the storage)), so one tune run sequentially
(``--workers 1``: a trial is asked only once the last one is told) gives the same trials and
values every time; in parallel TPE's constant liar keeps the workers apart.
"""

from __future__ import annotations

import json
import math
import time
import warnings
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterator, Mapping, Sequence

from robot_control.errors import ConfigError, GainError
from robot_control.study.spec import Task
from robot_control.tune.spec import POINT_COLUMN, TRIAL_COLUMN, Tune

STORAGE_FILE = 'tune.db'
STUDY_NAME = 'tune'
OUTCOMES = ('ok', 'refused', 'diverged', 'failed')
VIOLATED = 1e9  # a refused or diverged trial's constraint values (infeasible, finite)


def import_optuna() -> Any:
    """Optuna (quiet), or one line saying how to install it."""
    try:
        import optuna
    except ImportError:
        raise ConfigError("tune: optuna is not installed (pip install 'robot_control[tune]' "
                          'or pip install optuna)') from None
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    warnings.filterwarnings('ignore', category=optuna.exceptions.ExperimentalWarning)
    return optuna


def storage_url(directory: str | Path) -> str:
    """The SQLite URL of a tune's storage in ``directory``."""
    return f'sqlite:///{(Path(directory) / STORAGE_FILE).resolve()}'


def _own_constraints(optuna: Any) -> bool:
    return hasattr(optuna.trial.Trial, 'set_constraint')


def _set_constraints(trial: Any, tune: Tune, values: Sequence[float]) -> None:
    """The trial's constraint values (<= 0: kept), before it is told."""
    trial.set_user_attr('constraint', list(values))
    if hasattr(trial, 'set_constraint'):
        for constraint, value in zip(tune.constraints, values):
            trial.set_constraint(constraint.column, float(value))


def _constraints(trial: Any) -> Sequence[float]:
    """Optuna's constraints_func: the values the trial stored (<= 0: kept)."""
    return trial.user_attrs.get('constraint', [VIOLATED])


@dataclass
class Proposal:
    """One asked trial: Optuna's trial, the searched numbers, the gain values."""

    trial: Any
    numbers: dict[str, float]
    gains: dict[str, Any]  # by the tune's names

    @property
    def number(self) -> int:
        """The trial's number in the study."""
        return int(self.trial.number)


@dataclass
class Told:
    """What a trial came to."""

    number: int
    outcome: str
    values: list[float] | None
    reason: str = ''
    feasible: bool = True


class Checker:
    """The controller's own check of a gain set on each plant of the plan, as its node runs
    it: ``Controller.validated`` on the controller the plant's parameters build (its node's
    on-set callback), or building it where the scenario's own set is refused."""

    def __init__(self, tune: Tune) -> None:
        self.tune = tune
        self._robots: dict[str, Any] = {}
        self._controllers: dict[str, Any] = {}

    def _key(self, task: Task) -> str:
        return json.dumps([task.scenario_path, {k: v for k, v in task.sim.items()
                                                if k != 'seed'}], sort_keys=True, default=repr)

    def check(self, tasks: Sequence[Task], gains: Mapping[str, Any]) -> str:
        """'' when every plant accepts the gains, else the first refusal's reason."""
        from robot_control.controllers import CONTROLLERS
        from robot_control.replay import robot_description
        from robot_control.runner import run_parameters
        from robot_control.study.engine import _scenario
        changes = self.tune.parameters(gains)
        for task in tasks:
            key = self._key(task)
            scenario = run_parameters(_scenario(task.scenario_path), sim=task.sim)
            law = CONTROLLERS[scenario.controller_name]
            if key not in self._robots:
                self._robots[key] = robot_description(scenario)
                base = {**scenario.controller, **{k: v for k, v in task.controller.items()
                                                  if k not in changes}}
                try:
                    self._controllers[key] = law(self._robots[key], base)
                except (GainError, ConfigError):
                    self._controllers[key] = None
            controller = self._controllers[key]
            try:
                if controller is not None:
                    controller.validated(changes)
                else:
                    law(self._robots[key], {**scenario.controller, **task.controller})
            except (GainError, ConfigError) as error:
                label = f'{task.scenario}: ' if len(self.tune.study.scenarios) > 1 else ''
                return f'{label}{error}'
        return ''


class Search:
    """The Optuna study of one tune (created, or reopened with ``resume``)."""

    def __init__(self, tune: Tune, directory: str | Path, resume: bool = False,
                 parallel: bool = False, study_name: str = STUDY_NAME) -> None:
        """Open ``directory``'s storage: a new study, or with ``resume`` the study that is
        there (it must be this tune's: the same fingerprint)."""
        optuna = self.optuna = import_optuna()
        self.tune = tune
        self.directory = Path(directory)
        url = storage_url(directory)
        self.storage = optuna.storages.RDBStorage(
            url, engine_kwargs={'connect_args': {'timeout': 60}})
        names = [s.study_name for s in optuna.get_all_study_summaries(self.storage)]
        if resume and study_name not in names:
            raise ConfigError(f'--resume {directory}: no tune in {STORAGE_FILE} there')
        if not resume and study_name in names:
            raise ConfigError(f'--out {directory}: holds a tune already; --resume to go on '
                              'with it')
        if resume:
            stored = optuna.load_study(study_name=study_name, storage=self.storage)
            if stored.user_attrs.get('fingerprint') != tune.fingerprint:
                raise ConfigError(f'--resume {directory}: that tune searched or measured '
                                  f'something else ({stored.user_attrs.get("tune_file")}); '
                                  'give a new --out')
            self._requeue(stored)
            done = len(stored.get_trials(deepcopy=False))
        else:
            done = 0
        self.study = optuna.create_study(
            storage=self.storage, study_name=study_name, directions=tune.directions,
            sampler=self._sampler(tune.seed + done, parallel), load_if_exists=resume)
        if not resume:
            attrs = {'fingerprint': tune.fingerprint, 'tune_file': str(tune.path),
                     'controller': tune.controller, 'objectives': [o.name for o in
                                                                   tune.objectives],
                     'directions': tune.directions}
            for key, value in attrs.items():
                self.study.set_user_attr(key, value)
        self.checker = Checker(tune)

    def _sampler(self, seed: int, parallel: bool) -> Any:
        samplers = self.optuna.samplers
        # Optuna 5: the trial's own constraints (Trial.set_constraint); 4: constraints_func
        constraints = _constraints if self.tune.constraints and not _own_constraints(
            self.optuna) else None
        if self.tune.sampler == 'random':
            return samplers.RandomSampler(seed=seed)
        if self.tune.sampler == 'nsga2':
            return samplers.NSGAIISampler(seed=seed, constraints_func=constraints)
        return samplers.TPESampler(seed=seed, multivariate=True, constant_liar=parallel,
                                   constraints_func=constraints)

    def _requeue(self, study: Any) -> None:
        """Trials a kill left RUNNING: told FAIL (interrupted), their proposals queued again."""
        state = self.optuna.trial.TrialState
        for trial in study.get_trials(deepcopy=False, states=(state.RUNNING,)):
            # (a kill between the trial's outcome and its tell leaves outcome 'ok' on a
            # RUNNING trial: it is interrupted, its proposal runs again, counted once)
            self.optuna.trial.Trial(study, trial._trial_id).set_user_attr(
                'outcome', 'interrupted')
            study.tell(trial.number, state=state.FAIL, skip_if_finished=True)
            study.enqueue_trial(trial.params, user_attrs={'requeued_from': trial.number})

    # -- counting ---------------------------------------------------------------------------
    def finished(self) -> list[Any]:
        """The trials that count toward ``trials``: told with an outcome (a trial a kill or
        Ctrl-C interrupted has none, or ``interrupted``)."""
        state = self.optuna.trial.TrialState
        return [t for t in self.study.get_trials(deepcopy=False, states=(
            state.COMPLETE, state.PRUNED, state.FAIL))
            if t.user_attrs.get('outcome') in OUTCOMES]

    # -- one trial --------------------------------------------------------------------------
    def ask(self) -> Proposal:
        """A new proposal (a queued one first)."""
        trial = self.study.ask()
        numbers = {d.name: trial.suggest_float(d.name, d.low, d.high, log=d.log)
                   for d in self.tune.dimensions}
        return Proposal(trial, numbers, self.tune.gains(numbers))

    def tasks(self, proposal: Proposal) -> list[Task]:
        """The plan's runs with the proposal's gains."""
        return self.tune.tasks(proposal.number, proposal.gains)

    def check(self, proposal: Proposal, tasks: Sequence[Task]) -> str:
        """'' when the controller accepts the set on every plant, else why it refuses."""
        return self.checker.check(tasks, proposal.gains)

    def refuse(self, proposal: Proposal, reason: str) -> Told:
        """A refused set: recorded, never simulated (PRUNED, so the sampler learns)."""
        return self._tell_pruned(proposal, 'refused', reason)

    def _tell_pruned(self, proposal: Proposal, outcome: str, reason: str) -> Told:
        trial = proposal.trial
        trial.set_user_attr('outcome', outcome)
        trial.set_user_attr('reason', reason)
        if self.tune.constraints:
            _set_constraints(trial, self.tune, [VIOLATED] * len(self.tune.constraints))
        self.study.tell(trial, state=self.optuna.trial.TrialState.PRUNED)
        return Told(proposal.number, outcome, None, reason, False)

    def tell(self, proposal: Proposal, rows: Sequence[Mapping[str, Any]]) -> Told:
        """The trial's runs are in: objectives, constraints, outcome."""
        trial = proposal.trial
        rows = sorted(rows, key=lambda r: r[POINT_COLUMN])
        trial.set_user_attr('runs', [_metrics_of(r, self.tune) for r in rows])
        for outcome in ('failed', 'refused', 'diverged'):
            bad = [r for r in rows if r['outcome'] == outcome]
            if not bad:
                continue
            reason = f'run {bad[0][POINT_COLUMN]}: {bad[0].get("reason", "")}'
            if outcome == 'failed':
                trial.set_user_attr('outcome', 'failed')
                trial.set_user_attr('reason', reason)
                self.study.tell(trial, state=self.optuna.trial.TrialState.FAIL)
                return Told(proposal.number, 'failed', None, reason, False)
            return self._tell_pruned(proposal, outcome, reason)
        values = []
        for objective in self.tune.objectives:
            per_run = [objective.per_run(r) for r in rows]
            missing = [r[POINT_COLUMN] for r, v in zip(rows, per_run) if v is None]
            if missing:
                reason = f'objective {objective.name}: null in run {missing[0]}'
                trial.set_user_attr('outcome', 'failed')
                trial.set_user_attr('reason', reason)
                self.study.tell(trial, state=self.optuna.trial.TrialState.FAIL)
                return Told(proposal.number, 'failed', None, reason, False)
            values.append(objective.combined([v for v in per_run if v is not None]))
        violations = [min(VIOLATED, max(c.violation(r) for r in rows))
                      for c in self.tune.constraints]
        trial.set_user_attr('outcome', 'ok')
        if violations:
            _set_constraints(trial, self.tune, violations)
        self.study.tell(trial, values)
        return Told(proposal.number, 'ok', values, '', all(v <= 0 for v in violations))


def _metrics_of(row: Mapping[str, Any], tune: Tune) -> dict[str, Any]:
    """A run's row as kept in the trial: its plan values, outcome and metric columns."""
    skip = {'index', TRIAL_COLUMN, 'ticks', 'scenario'} | {
        d.name for d in tune.dimensions}
    out = {}
    for key, value in row.items():
        if key in skip:
            continue
        if isinstance(value, float) and not math.isfinite(value):
            value = None
        if isinstance(value, (list, tuple)):
            value = [float(v) for v in value]
        out[key] = value
    return out


@dataclass
class Feed:
    """The engine's source of Tasks: asks Optuna for a trial whenever the engine wants work
    (sequential: only once the last trial is told), checks it, yields its runs; ``on_row``
    collects the rows and tells the trial when its last run is in. An iterator that may stop
    (StopIteration: nothing to give now) and give again later."""

    search: Search
    target: int  # trials that must be finished
    sequential: bool
    on_told: Callable[[Told], None] = lambda told: None
    queue: deque = field(default_factory=deque)
    pending: dict[int, tuple[Proposal, int, dict[int, dict[str, Any]]]] = field(
        default_factory=dict)
    finished: int = 0

    def __post_init__(self) -> None:
        self.finished = len(self.search.finished())

    def __iter__(self) -> Iterator[Task]:
        return self

    def more(self) -> bool:
        """Trials still to ask."""
        return self.finished + len(self.pending) < self.target

    def __next__(self) -> Task:
        while not self.queue:
            if (self.sequential and self.pending) or not self.more():
                raise StopIteration
            proposal = self.search.ask()
            tasks = self.search.tasks(proposal)
            reason = self.search.check(proposal, tasks)
            if reason:
                self._told(self.search.refuse(proposal, reason))
                continue
            self.pending[proposal.number] = (proposal, len(tasks), {})
            self.queue.extend(tasks)
        return self.queue.popleft()

    def on_row(self, row: dict[str, Any]) -> None:
        """One run's row: kept; the trial told when it has all of its runs."""
        number = int(row[TRIAL_COLUMN])
        proposal, size, rows = self.pending[number]
        rows[int(row[POINT_COLUMN])] = row
        if len(rows) == size:
            del self.pending[number]
            self._told(self.search.tell(proposal, list(rows.values())))

    def _told(self, told: Told) -> None:
        self.finished += 1
        self.on_told(told)

    def abandon(self) -> None:
        """Trials asked but not told (Ctrl-C): FAIL, interrupted, their proposals queued."""
        state = self.search.optuna.trial.TrialState
        for proposal, _, _ in self.pending.values():
            proposal.trial.set_user_attr('outcome', 'interrupted')
            self.search.study.tell(proposal.trial, state=state.FAIL, skip_if_finished=True)
            self.search.study.enqueue_trial(proposal.numbers,
                                            user_attrs={'requeued_from': proposal.number})
        self.pending.clear()
        self.queue.clear()


def run_search(search: Search, runner: Any, sequential: bool,
               on_told: Callable[[Told], None] = lambda told: None) -> None:
    """Ask, check, run and tell until the tune has its trials."""
    feed = Feed(search, search.tune.trials, sequential, on_told)
    try:
        while feed.more() or feed.pending:
            runner.run(feed, feed.on_row)
            if feed.pending and not feed.queue:  # (an engine gave up on runs: none left)
                break
    except BaseException:
        feed.abandon()
        raise


@dataclass
class Progress:
    """'tune: 12/200 trials, 3 refused, 0 diverged, 0 failed, best 0.0123' on stderr."""

    total: int
    stream: Any
    done: int = 0
    counts: dict[str, int] = field(default_factory=lambda: dict.fromkeys(OUTCOMES, 0))
    best: float = math.inf
    _last: float = 0.0

    def update(self, told: Told) -> None:
        """Count a told trial and say so when due."""
        self.done += 1
        self.counts[told.outcome] = self.counts.get(told.outcome, 0) + 1
        if told.values and told.feasible and len(told.values) == 1:
            self.best = min(self.best, told.values[0])
        now = time.monotonic()
        tty = getattr(self.stream, 'isatty', lambda: False)()
        if self.done >= self.total or now - self._last >= (0.2 if tty else 10.0):
            self._last = now
            end = '\r' if tty and self.done < self.total else '\n'
            print(self.line(), end=end, file=self.stream, flush=True)

    def line(self) -> str:
        """The progress line."""
        text = (f'tune: {self.done}/{self.total} trials, {self.counts["refused"]} refused, '
                f'{self.counts["diverged"]} diverged, {self.counts["failed"]} failed')
        return text + (f', best {self.best:.6g}' if math.isfinite(self.best) else '')
