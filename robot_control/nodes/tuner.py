"""``ros2 run robot_control tuner``: the tune of robot_control.tune, over a running graph.

    ros2 run robot_control tuner --ros-args -p tune_file:=config/tuning/pid_disturbance.yaml \\
        -p out:=/tmp/tune_ros

The graph is sim_bridge and the tune's controller, started as usual (their parameter files:
the tune's scenario). Per trial, the same search as ``robot-control tune`` (the same Optuna
storage, ``out``/tune.db, the same seeded sampler): the proposal's gains go to the controller
through its parameter service, in one SetParametersAtomically request, so its own on-set
callback judges the whole set -- a refusal comes back from the node and is recorded as the
trial's, never run; then per run of the tune's plan: sim_bridge paused, its run-time
parameters for that run set the same way, ``~/reset`` (t = 0; the controller resets itself on
the earlier stamp), resumed until the scenario's duration of sim time is in, paused again. The
metrics are measured from the topics (joint_states, motor_voltage, the controller's ~/desired
and ~/state, wrench) by the studies' own metric functions, so in lockstep the same proposals
give the objectives the embedded tune gives. In realtime mode the same happens against the
wall clock, the metrics over the stamps received. Each trial is published on ``~/trials``
(std_msgs/String, JSON) and kept in the storage; at the end ``out``/best.yaml is written and
the node exits.

Parameters: ``tune_file``, ``out``, ``resume`` (go on with the storage in ``out``),
``proposals_from`` (a tune directory: its trials' proposals are asked first, in order -- the
same proposals as another tune), ``trials`` (0: the tune's), ``controller`` (default: the
tune's controller node), ``episode_timeout`` (wall seconds one run may take).
"""

from __future__ import annotations

import json
import sys
import threading
import time
from pathlib import Path
from typing import Any, Callable, Mapping

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import WrenchStamped
from rcl_interfaces.srv import GetParameters, SetParametersAtomically
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter, parameter_value_to_python
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from std_srvs.srv import SetBool, Trigger
from trajectory_msgs.msg import JointTrajectory

from robot_control import messages as msgs
from robot_control import wire
from robot_control.errors import ConfigError, RobotControlError
from robot_control.model import description_from_json
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from robot_control.nodes.common import LATEST, RECORDING, STREAM, declare_table, plain

CONFIG_DIR = Path(__file__).resolve().parents[2] / 'config'
SERVICE_TIMEOUT = 10.0
# ~/trials: every trial, kept for a late subscriber (as many as a tune has, within reason)
TRIALS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                    reliability=ReliabilityPolicy.RELIABLE,
                    durability=DurabilityPolicy.TRANSIENT_LOCAL)


def find_tune_file(name: str) -> Path:
    """``name`` as given, else under the package's config/tuning/ (or config/)."""
    for candidate in (Path(name), CONFIG_DIR / 'tuning' / name, CONFIG_DIR / name):
        if candidate.is_file():
            return candidate
    raise ConfigError(f'tune_file {name!r}: no such file (looked here and in '
                      f'{CONFIG_DIR / "tuning"})')


class Episode:
    """The messages of one run, by stamp (ns), as they arrive."""

    PARTS = ('states', 'command', 'desired', 'state', 'wrench')

    def __init__(self, with_wrench: bool) -> None:
        self.parts = self.PARTS if with_wrench else self.PARTS[:4]
        self.data: dict[str, dict[int, Any]] = {p: {} for p in self.PARTS}
        self.lock = threading.Lock()
        self.last_message = time.monotonic()

    def add(self, part: str, stamp: int, value: Any) -> None:
        """Keep one message (a re-offered one: the first kept)."""
        with self.lock:
            self.data[part].setdefault(stamp, value)
            self.last_message = time.monotonic()

    def complete(self, stamps: list[int]) -> bool:
        """Whether every part of every stamp is in."""
        with self.lock:
            return all(s in self.data[p] for p in self.parts for s in stamps)


class TunerNode(Node):
    """Drives the tune's search over a live graph's parameter services."""

    def __init__(self) -> None:
        super().__init__('tuner')
        from robot_control.tune.spec import TUNER_PARAMETERS
        self.given = declare_table(self, TUNER_PARAMETERS)
        self.trials_pub = self.create_publisher(String, '~/trials', TRIALS)
        self.robot: Any = None
        self.episode: Episode | None = None
        self.last_seen = time.monotonic()  # the last per-tick message, kept or not
        self.sim_status: dict[str, str] = {}
        self.create_subscription(String, msgs.TOPIC_PLANT_DESCRIPTION, self._on_description,
                                 LATEST)
        self.create_subscription(DiagnosticStatus, '/sim_bridge/status', self._on_sim_status,
                                 STREAM)

    # -- plumbing --------------------------------------------------------------------------
    def _on_description(self, message: String) -> None:
        self.robot = description_from_json(message.data)

    def _on_sim_status(self, message: DiagnosticStatus) -> None:
        self.sim_status = {kv.key: kv.value for kv in message.values}

    def value(self, name: str) -> Any:
        """A parameter's value."""
        return self.get_parameter(name).value

    def call(self, srv_type: Any, name: str, request: Any,
             timeout: float = SERVICE_TIMEOUT) -> Any:
        """A service call from the tuning thread (the executor spins in another)."""
        client = self.create_client(srv_type, name)
        try:
            if not client.wait_for_service(timeout_sec=timeout):
                raise ConfigError(f'service {name}: not available (is the graph running?)')
            done = threading.Event()
            future = client.call_async(request)
            future.add_done_callback(lambda _: done.set())
            if not done.wait(timeout):
                raise ConfigError(f'service {name}: no answer in {timeout:g} s')
            return future.result()
        finally:
            self.destroy_client(client)

    def wait(self, predicate: Callable[[], bool], timeout: float, what: str) -> None:
        """Until ``predicate()``; ConfigError after ``timeout`` wall seconds."""
        deadline = time.monotonic() + timeout
        while not predicate():
            if time.monotonic() > deadline or not rclpy.ok():
                raise ConfigError(f'tuner: timed out after {timeout:g} s waiting for {what}')
            time.sleep(0.005)

    def set_atomically(self, node: str, values: Mapping[str, Any]) -> str:
        """SetParametersAtomically on ``node``: '' when accepted, else its reason."""
        parameters = [_parameter(name, value).to_parameter_msg()
                      for name, value in values.items()]
        result = self.call(SetParametersAtomically, f'{node}/set_parameters_atomically',
                           SetParametersAtomically.Request(parameters=parameters)).result
        return '' if result.successful else result.reason

    def get(self, node: str, names: list[str]) -> dict[str, Any]:
        """GetParameters on ``node`` (plain values). rclpy answers no value at all when one
        name has none (an empty-list parameter, e.g. sim_bridge's switch.at, is uninitialised
        to it): then each name is asked alone and the ones without a value are left out."""
        response = self.call(GetParameters, f'{node}/get_parameters',
                             GetParameters.Request(names=names))
        if len(response.values) == len(names):
            return {n: plain(parameter_value_to_python(v))
                    for n, v in zip(names, response.values)}
        values = {}
        for name in names:
            alone = self.call(GetParameters, f'{node}/get_parameters',
                              GetParameters.Request(names=[name]))
            if alone.values:
                values[name] = plain(parameter_value_to_python(alone.values[0]))
        return values

    def realtime(self) -> bool:
        """Whether sim_bridge paces itself to the wall clock (asked once)."""
        if not hasattr(self, '_realtime'):
            self._realtime = self.get('/sim_bridge', ['mode'])['mode'] == 'realtime'
        return self._realtime

    def pause(self, paused: bool) -> None:
        """sim_bridge paused or running (its ~/pause service)."""
        answer = self.call(SetBool, '/sim_bridge/pause', SetBool.Request(data=paused))
        if not answer.success:
            raise ConfigError(f'sim_bridge/pause: {answer.message}')

    # -- the tune --------------------------------------------------------------------------
    def tune(self) -> int:
        """Run the tune; 0 when its trials are done."""
        from robot_control.tune.report import best_trials, parameter_file
        from robot_control.tune.search import Search, import_optuna
        from robot_control.tune.spec import load_tune
        from robot_control.tune.spec import TUNER_PARAMETERS
        TUNER_PARAMETERS.resolve(self.given, where='tuner')  # (ranges: one line)
        if not self.value('tune_file') or not self.value('out'):
            raise ConfigError('tuner: give tune_file and out (-p tune_file:=TUNE.yaml '
                              '-p out:=DIR)')
        tune = load_tune(find_tune_file(self.value('tune_file')))
        if self.value('trials') > 0:
            import dataclasses
            tune = dataclasses.replace(tune, trials=int(self.value('trials')))
        optuna = import_optuna()
        out = Path(self.value('out'))
        out.mkdir(parents=True, exist_ok=True)
        search = Search(tune, out, resume=bool(self.value('resume')))
        source = self.value('proposals_from')
        if source:
            from robot_control.tune.search import STUDY_NAME, storage_url
            given = optuna.load_study(study_name=STUDY_NAME, storage=storage_url(source))
            for trial in given.get_trials(deepcopy=False):
                if trial.user_attrs.get('outcome') in ('ok', 'refused', 'diverged', 'failed'):
                    search.study.enqueue_trial(trial.params,
                                               user_attrs={'proposed_by': trial.number})
        controller = self.value('controller') or f'/{tune.controller}'
        self.wait(lambda: self.robot is not None, 30.0,
                  f'{msgs.TOPIC_PLANT_DESCRIPTION} from sim_bridge')
        self._subscribe(controller)
        self.get_logger().info(f'tuning {controller} with {tune.path.name}: {tune.trials} '
                               f'trials of {tune.study.total} run(s)')
        self.pause(True)
        self._compare_plant(tune)
        done = len(search.finished())
        while done < tune.trials and rclpy.ok():
            proposal = search.ask()
            told = self._trial(search, proposal, controller)
            done += 1
            report = {'trial': told.number, 'outcome': told.outcome, 'reason': told.reason,
                      'values': told.values, 'feasible': told.feasible,
                      'gains': proposal.gains}
            self.trials_pub.publish(String(data=json.dumps(report)))
            self.get_logger().info(f'trial {told.number}: {told.outcome}'
                                   + (f' {told.values}' if told.values else '')
                                   + (f' ({told.reason})' if told.reason else ''))
        best = best_trials(search)
        if best:
            from robot_control.tune.report import _write
            _write(out / 'best.yaml', parameter_file(tune, tune.parameters(
                tune.gains(best[0].params)), [f'written by the tuner node (trial '
                                               f'{best[0].number}: {list(best[0].values)})']))
            self.get_logger().info(f'best trial {best[0].number}: {list(best[0].values)} -> '
                                   f'{out / "best.yaml"}')
        return 0

    def _compare_plant(self, tune: Any) -> None:
        """Say (WARN) where the graph's sim_bridge was started otherwise than the tune's
        scenario in what cannot change at run time: its numbers are then not the embedded
        tune's (a realtime graph at a slower period, say)."""
        from robot_control.replay import sim_parameters
        from robot_control.scenario import load_scenario
        from sim_bridge.parameters import SIM_BRIDGE_PARAMETERS
        want = sim_parameters(load_scenario(tune.study.scenarios[0][1]))
        names = [s.name for s in SIM_BRIDGE_PARAMETERS if not s.runtime and s.name != 'seed']
        have = self.get('/sim_bridge', names)
        n = self.robot.n_joints
        differ = []
        for name in names:
            spec = SIM_BRIDGE_PARAMETERS[name]
            if name not in have:  # (no value on the graph: an empty list, as the default)
                have[name] = []
            try:
                ours = spec.validate(want[name], n) if want[name] != [] else []
                theirs = spec.validate(have[name], n) if have[name] != [] else []
            except RobotControlError:
                continue
            if ours != theirs:
                differ.append(f'{name}={theirs!r} (the scenario: {ours!r})')
        if differ:
            self.get_logger().warn("sim_bridge runs otherwise than the tune's scenario: "
                                   + ', '.join(differ) + '; the trials measure this graph')

    def _trial(self, search: Any, proposal: Any, controller: str) -> Any:
        """One trial: the gains to the controller (its verdict), then the plan's runs."""
        from robot_control.tune.search import Told
        from robot_control.controllers import CONTROLLERS
        tasks = search.tasks(proposal)
        n_joints = self.robot.n_joints
        table = CONTROLLERS[search.tune.controller].PARAMETERS
        gains = {name: [float(value)] * n_joints if table[name].per_joint and not isinstance(
            value, list) else _ros_value(value) for name, value in
            search.tune.parameters(proposal.gains).items()}
        reason = self.set_atomically(controller, gains)
        if reason:  # the controller's own check refused the set: nothing runs
            return search.refuse(proposal, reason)
        rows = []
        try:
            for task in tasks:
                rows.append(self._run(task, controller))
        except ConfigError as error:
            rows.append({'run_id': '', 'trial': proposal.number, 'point': len(rows),
                         'outcome': 'failed', 'reason': str(error)})
            for task in tasks[len(rows):]:
                rows.append({'run_id': task.run_id, 'trial': proposal.number,
                             'point': task.values['point'], 'outcome': 'failed',
                             'reason': 'not run'})
        told: Told = search.tell(proposal, rows)
        return told

    def _subscribe(self, controller: str) -> None:
        """The topics one run is measured from (every message kept)."""
        def keep(part: str, read: Callable[[bytes], Any]) -> Callable[[bytes], None]:
            def callback(raw: bytes) -> None:
                self.last_seen = time.monotonic()
                episode = self.episode
                if episode is None:
                    return
                message = read(raw)
                episode.add(part, msgs.stamp_ns(message.header.stamp), message)
            return callback

        def joint_state(raw: bytes) -> Any:
            return wire.read_joint_state(raw) or deserialize_message(raw, JointState)

        def wrench(raw: bytes) -> Any:
            return wire.read_wrench_stamped(raw) or deserialize_message(raw, WrenchStamped)
        topics = [('states', JointState, '/joint_states', joint_state),
                  ('command', JointState, '/motor_voltage', joint_state),
                  ('desired', JointTrajectory, f'{controller}/desired',
                   lambda raw: deserialize_message(raw, JointTrajectory)),
                  ('state', JointState, f'{controller}/state', joint_state)]
        if self.robot.has_ft_sensor:
            topics.append(('wrench', WrenchStamped, '/wrench', wrench))
        for part, msg_type, topic, read in topics:
            self.create_subscription(msg_type, topic, keep(part, read), RECORDING, raw=True)

    def _run(self, task: Any, controller: str) -> dict[str, Any]:
        """One run of the plan on the graph: its row, as the engine's ``execute`` gives."""
        from robot_control.study import metrics
        from robot_control.study.engine import base_row
        from sim_bridge.parameters import SIM_BRIDGE_PARAMETERS
        robot = self.robot
        runtime = {k: v for k, v in task.sim.items() if SIM_BRIDGE_PARAMETERS[k].runtime}
        fixed = [k for k in task.sim if k not in runtime]
        running = self.get('/sim_bridge', fixed) if fixed else {}
        for name in fixed:  # what cannot change at run time must be what the graph runs
            want = SIM_BRIDGE_PARAMETERS[name].validate(task.sim[name], robot.n_joints)
            have = SIM_BRIDGE_PARAMETERS[name].validate(running[name], robot.n_joints) \
                if running[name] != [] else []
            if want != have:
                raise ConfigError(f'sim_bridge runs {name}={have!r}; this run needs {want!r} '
                                  '(not settable at run time: start sim_bridge with it)')
        if runtime:
            reason = self.set_atomically('/sim_bridge', {
                k: _ros_value(SIM_BRIDGE_PARAMETERS[k].validate(v, robot.n_joints))
                for k, v in runtime.items()})
            if reason:
                raise ConfigError(f'sim_bridge refused {runtime}: {reason}')
        dt = robot.control_period
        ticks = int(round(task.duration / dt))
        episode = Episode(robot.has_ft_sensor)
        self.episode = None  # what the last run sent is taken and dropped before this one
        self.wait(lambda: time.monotonic() - self.last_seen > 0.1, 30.0,
                  "the last run's messages to drain")
        self.episode = episode
        answer = self.call(Trigger, '/sim_bridge/reset', Trigger.Request())
        if not answer.success:
            raise ConfigError(f'sim_bridge/reset: {answer.message}')
        self.pause(False)
        timeout = float(self.value('episode_timeout'))
        start = time.monotonic()
        end_ns = msgs.nanoseconds(task.duration - 0.5 * dt)
        fault = ''

        realtime = self.realtime()

        def finished() -> bool:
            with episode.lock:
                stamps = [s for s in episode.data['states'] if s < end_ns]
                beyond = any(s >= end_ns for s in episode.data['states'])
            if realtime:  # the wall clock's run: over once sim time passed the duration
                return beyond
            return len(stamps) >= ticks and episode.complete(stamps)
        while not finished():
            if time.monotonic() - start > timeout:
                self.pause(True)
                raise ConfigError(f'tuner: run {task.values.get("point")}: not done after '
                                  f'{timeout:g} s')
            if time.monotonic() - episode.last_message > 1.5:
                fault = self.sim_status.get('fault', '')
                if fault:
                    break
            time.sleep(0.002)
        self.pause(True)
        if realtime:  # what is still on its way belongs to this run
            self.wait(lambda: time.monotonic() - self.last_seen > 0.1, 30.0,
                      "the run's last messages")
        self.episode = None
        stamps = sorted(s for s in episode.data['states'] if s < end_ns)
        if fault or realtime:  # the plant's latch, or the wall clock: what came is measured
            stamps = [s for s in stamps if all(s in episode.data[p] for p in episode.parts)]
        log, states = _log(robot, episode, stamps)
        row = base_row(task)
        row['ticks'] = len(stamps)
        if fault:
            row.update(outcome='diverged', reason=fault,
                       diverged_at=(stamps[-1] * 1e-9 + dt) if stamps else 0.0)
            log.fault = fault
        record = metrics.record(log, states, robot, dt, task.window, task.options)
        try:
            row.update(metrics.compute(record, task.metrics))
        except Exception:
            if not fault:
                raise
        row['wall_time'] = time.monotonic() - start
        return row


def _log(robot: Any, episode: Episode, stamps: list[int]) -> tuple[Any, dict[str, Any]]:
    """A RunLog and the collected ~/state fields of one run, from its messages."""
    from robot_control.runner import RunLog
    from robot_control.study.metrics import COLLECTED
    torque_per_amp = msgs.torque_per_amp(robot.motors)
    log = RunLog(robot.measured_names, robot.joint_names)
    data = episode.data
    fields: dict[str, list[np.ndarray]] = {}
    for stamp in stamps:
        states = data['states'][stamp]
        measurement = msgs.measurement_from_joint_state(
            states, data['wrench'].get(stamp), torque_per_amp, np.zeros(0))
        log.time.append(measurement.time)
        log.position.append(measurement.position)
        log.velocity.append(measurement.velocity)
        log.current.append(measurement.current)
        command = data['command'][stamp]
        order = [list(command.name).index(m) for m in robot.motor_joint_names] \
            if list(command.name) else range(len(command.effort))
        log.command.append(np.asarray(command.effort, dtype=float)[list(order)])
        desired = data['desired'][stamp]
        log.desired.append(np.asarray(desired.points[0].positions, dtype=float))
        if measurement.wrench is not None:
            log.wrench.append(measurement.wrench)
        state = _state_fields(data['state'][stamp])
        for name in COLLECTED:
            if name in state:
                fields.setdefault(name, []).append(state[name])
    log.ticks = len(stamps)
    if stamps:
        log.final_state = _state_fields(data['state'][stamps[-1]])
    return log, {k: np.asarray(v) for k, v in fields.items()}


def _state_fields(message: Any) -> dict[str, np.ndarray]:
    """A controller's ~/state (names 'field.index') back to {field: values}."""
    out: dict[str, list[float]] = {}
    for name, value in zip(message.name, message.position):
        out.setdefault(name.split('.')[0], []).append(float(value))
    return {k: np.asarray(v) for k, v in out.items()}


def _ros_value(value: Any) -> Any:
    """A value as the parameter service takes it: lists of numbers as lists of floats."""
    if isinstance(value, (list, tuple)) and all(isinstance(v, (int, float)) for v in value):
        return [float(v) for v in value]
    return value


def _parameter(name: str, value: Any) -> Parameter:
    if isinstance(value, list):
        return Parameter(name, Parameter.Type.DOUBLE_ARRAY, [float(v) for v in value])
    return Parameter(name, value=value)


def main(args: list[str] | None = None) -> int:
    """Run the tune over the graph, then exit (Ctrl-C: the finished trials are stored)."""
    rclpy.init(args=args)
    node = TunerNode()
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    thread = threading.Thread(target=_spin, args=(executor,), daemon=True)
    thread.start()
    code = 0
    try:
        code = node.tune()
    except KeyboardInterrupt:
        code = 130
    except RobotControlError as error:
        print(f'error: {error}', file=sys.stderr)
        code = 2
    finally:  # the spin thread ends first: nothing of rclpy is destroyed under it
        executor.shutdown(timeout_sec=5.0)
        thread.join(5.0)
        node.destroy_node()
        rclpy.try_shutdown()
    return code


def _spin(executor: SingleThreadedExecutor) -> None:
    try:
        executor.spin()
    except (ExternalShutdownException, KeyboardInterrupt):
        pass
    except Exception:  # noqa: BLE001 - the context went away under the spin at exit
        if rclpy.ok():
            raise


if __name__ == '__main__':
    sys.exit(main())


__all__ = ['TunerNode', 'main']
