"""A pytest layer for real ROS 2 processes on an isolated, localhost-only DDS domain.

Each test gets its own ROS_DOMAIN_ID; Cyclone DDS is pinned to loopback with the config
beside this file; every process started is stopped (SIGINT, then SIGKILL) at the end.
"""

from __future__ import annotations

import itertools
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any, Callable

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
CYCLONE = HERE / 'cyclonedds-localhost.xml'
_domains = itertools.count((os.getpid() % 40) * 5)

ROS_ENV = {
    'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST',
    'RMW_IMPLEMENTATION': 'rmw_cyclonedds_cpp',
    'CYCLONEDDS_URI': CYCLONE.as_uri(),
    'PYTHONUNBUFFERED': '1',
}


def params(name: str) -> tuple[str, ...]:
    """--params-file for a shipped config."""
    return ('--params-file', str(REPO / 'config' / name))


def stamp_of(message: Any) -> float:
    """A message's header stamp in seconds."""
    return message.header.stamp.sec + message.header.stamp.nanosec * 1e-9


def status_fields(message: Any) -> dict[str, str]:
    """The key-values of a DiagnosticStatus ({} for None)."""
    return {kv.key: kv.value for kv in message.values} if message is not None else {}


def diagnostic(collector: 'Collector', name: str) -> Any:
    """The newest /diagnostics entry of the node ``name`` (e.g. '/sim_bridge'), or None."""
    for array in reversed(collector.messages):
        for entry in array.status:
            if entry.name == name:
                return entry
    return None


class Collector:
    """Keeps every message of a topic with its wall receive time (the test node's)."""

    def __init__(self, graph: 'RosGraph', msg_type: Any, topic: str, qos: Any = None) -> None:
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        self.messages: list = []
        self.times: list[float] = []
        graph.node.create_subscription(msg_type, topic, self._on, qos or QoSProfile(
            depth=100, reliability=ReliabilityPolicy.RELIABLE))

    def _on(self, message: Any) -> None:
        self.messages.append(message)
        self.times.append(time.monotonic())

    @property
    def last(self) -> Any:
        """The newest message (None before the first)."""
        return self.messages[-1] if self.messages else None

    def last_stamp(self) -> float:
        """The newest message's stamp [s] (-1 before the first)."""
        return stamp_of(self.messages[-1]) if self.messages else -1.0


def next_domain() -> int:
    """A domain id for one test (1..200, cycling)."""
    return 1 + next(_domains) % 200


class RosGraph:
    """Processes plus an in-test rclpy node, all on one private domain."""

    def __init__(self, tmp_path: Path) -> None:
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        self.domain = next_domain()
        self.logs = tmp_path / 'logs'
        self.logs.mkdir(parents=True, exist_ok=True)
        self.env = {**os.environ, **ROS_ENV, 'ROS_DOMAIN_ID': str(self.domain),
                    'ROS_LOG_DIR': str(tmp_path / 'ros_log')}
        os.environ.update({k: v for k, v in ROS_ENV.items()})
        self.processes: list[tuple[str, subprocess.Popen]] = []
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=self.domain)
        self.node = rclpy.create_node(f'test_{os.getpid()}', context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)

    # -- processes ------------------------------------------------------------------------
    def record_bag(self, topics: list[str], bag: Path) -> subprocess.Popen:
        """``ros2 bag record -s mcap`` of ``topics`` into the directory ``bag``, with the
        repo's QoS overrides (deep, reliable); returns once it listens. No --use-sim-time:
        with it rosbag2 starts at the first non-zero /clock, i.e. after tick 0 (its Recorder
        waits for clock->started()); replay pairs by header stamp anyway."""
        overrides = REPO / 'config' / 'rosbag2' / 'qos_overrides.yaml'
        process = subprocess.Popen(['ros2', 'bag', 'record', '-s', 'mcap',
                                    '--qos-profile-overrides-path', str(overrides),
                                    '-o', str(bag), *topics], env=self.env,
                                   stdout=open(self.logs / 'rosbag-0.log', 'w'),
                                   stderr=subprocess.STDOUT, start_new_session=True)
        self.processes.append(('rosbag', process))
        self.spin_until(lambda: 'Listening for topics' in self.log('rosbag'), 30,
                        'ros2 bag record to listen')
        return process

    def start(self, module: str, *ros_args: str, label: str | None = None,
              args: tuple[str, ...] = ()) -> subprocess.Popen:
        """``python -m module [args] --ros-args ros_args`` with its output in logs/."""
        if label is None:  # sim_bridge.node -> sim_bridge; robot_control.nodes.x -> x
            label = module.split('.')[0] if module.endswith('.node') else module.split('.')[-1]
        log = open(self.logs / f'{label}-{len(self.processes)}.log', 'w')
        command = [sys.executable, '-m', module, *args]
        if ros_args:
            command += ['--ros-args', *ros_args]
        process = subprocess.Popen(command, env=self.env, cwd=REPO, stdout=log,
                                   stderr=subprocess.STDOUT, start_new_session=True)
        self.processes.append((label, process))
        return process

    def stop(self, process: subprocess.Popen, sig: int = signal.SIGINT,
             timeout: float = 5.0) -> int:
        """Signal a process and wait; SIGKILL if it will not go. The signal goes to its
        process group (each was started in a session of its own), as Ctrl-C in a terminal
        does, so what ``ros2 run`` or ``ros2 bag record`` started stops with it."""
        if process.poll() is None:
            try:
                os.killpg(process.pid, sig)
            except ProcessLookupError:
                pass
            try:
                process.wait(timeout)
            except subprocess.TimeoutExpired:
                process.kill()
                process.wait(timeout)
        return process.returncode

    def log(self, label: str) -> str:
        """Everything a process wrote so far."""
        return '\n'.join(p.read_text() for p in sorted(self.logs.glob(f'{label}-*.log')))

    # -- waiting --------------------------------------------------------------------------
    def spin_until(self, predicate: Callable[[], Any], timeout: float = 10.0,
                   what: str = 'condition') -> Any:
        """Spin the test node until ``predicate()`` is truthy; fail with ``what`` otherwise."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=0.01)
            value = predicate()
            if value:
                return value
            for label, process in self.processes:
                if process.poll() is not None and process.returncode not in (0, -2, -9, -15):
                    raise AssertionError(f'{label} exited with {process.returncode}:\n'
                                         f'{self.log(label)[-3000:]}')
        logs = '\n'.join(f'--- {label}\n{self.log(label)[-1500:]}'
                         for label, _ in self.processes)
        raise AssertionError(f'timed out after {timeout:g} s waiting for {what}\n{logs}')

    def spin_for(self, seconds: float) -> None:
        """Spin the test node for a while."""
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=0.01)

    def wait_for_node(self, name: str, timeout: float = 15.0) -> None:
        """Until ``name`` is in the graph."""
        self.spin_until(lambda: name in self.node.get_node_names(), timeout,
                        f'node {name} to appear')

    # -- services and parameters ----------------------------------------------------------
    def call(self, srv_type: Any, name: str, request: Any, timeout: float = 10.0) -> Any:
        """Call a service and return the response."""
        client = self.node.create_client(srv_type, name)
        self.spin_until(lambda: client.service_is_ready(), timeout, f'service {name}')
        future = client.call_async(request)
        self.spin_until(future.done, timeout, f'the answer of {name}')
        self.node.destroy_client(client)
        return future.result()

    def set_parameter(self, node: str, name: str, value: Any) -> Any:
        """SetParameters on ``node``; returns the SetParametersResult."""
        from rcl_interfaces.srv import SetParameters
        from rclpy.parameter import Parameter
        request = SetParameters.Request(parameters=[Parameter(name, value=value)
                                                    .to_parameter_msg()])
        return self.call(SetParameters, f'/{node}/set_parameters', request).results[0]

    def pause(self, seen_by: 'Collector | None' = None) -> float:
        """Pause sim_bridge and return the sim time it holds at -- once ``seen_by`` has that
        tick (this process's view of a lockstep graph lags behind it on a loaded machine)."""
        from std_srvs.srv import SetBool
        answer = self.call(SetBool, '/sim_bridge/pause', SetBool.Request(data=True))
        assert answer.success and answer.message.startswith('paused at t='), answer.message
        held = float(answer.message.split('=')[1].split()[0])
        if seen_by is not None:
            self.spin_until(lambda: seen_by.last_stamp() >= held - 1e-9, 20,
                            f'the tick at t={held:.6f}')
        return held

    def call_paused(self, srv_type: Any, service: str, seen_by: 'Collector') -> float:
        """Call ``service`` with the graph paused, then resume; the sim time it was called at
        (paused, the last tick ``seen_by`` has is the graph's own time, not a lagging view
        of it)."""
        now = self.pause(seen_by=seen_by)
        assert self.call(srv_type, service, srv_type.Request()).success
        self.resume()
        return now

    def resume(self) -> None:
        """Let sim_bridge run again."""
        from std_srvs.srv import SetBool
        assert self.call(SetBool, '/sim_bridge/pause', SetBool.Request(data=False)).success

    def get_parameter(self, node: str, name: str) -> Any:
        """GetParameters on ``node``: the plain value."""
        from rcl_interfaces.srv import GetParameters
        from rclpy.parameter import parameter_value_to_python
        response = self.call(GetParameters, f'/{node}/get_parameters',
                             GetParameters.Request(names=[name]))
        return parameter_value_to_python(response.values[0])

    def close(self) -> None:
        """Stop every process, then the test node and its context."""
        for _, process in self.processes:
            self.stop(process)
            try:  # whatever it started and left behind (its group outlives it)
                os.killpg(process.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
        self.executor.shutdown()
        self.node.destroy_node()
        self.context.try_shutdown()
