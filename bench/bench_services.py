"""Services while the ticks flow (needs ROS 2 Jazzy): parameter-set latency and e-stop latency
with the graph in lockstep at full rate.

    source /opt/ros/jazzy/setup.bash && .venv/bin/python bench/bench_services.py

sim_bridge + the PID on the single link run lockstep as fast as they can; two clients each
send ``rate`` parameter sets a second to the controller for ``seconds``, each waiting for no
answer before the next: the wall time from each request to its answer (p50, p99, the largest,
and how many came back within 10 s) beside a bare rclpy service on an idle node, measured in
the same run. Then ``~/estop`` is called ``trials`` times: how many ticks after the sim time
it answers with the drives held zero volts (goal: the next tick, 1).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Iterator

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / 'test'))
sys.path.insert(0, str(REPO / 'bench'))

from bench_ros_lockstep import start, stop  # noqa: E402
from ros_harness import ROS_ENV  # noqa: E402
from table import Row, markdown  # noqa: E402

GIVE_UP = 10.0  # s: a client that waited this long for an answer has given up


def _latencies(node, executor, service: str, rate: float, seconds: float, clients: int = 2
               ) -> list[float]:
    """Request-to-answer wall times of ``clients`` x ``rate`` sets a second (inf: none)."""
    from rcl_interfaces.srv import SetParameters
    from rclpy.parameter import Parameter
    callers = [node.create_client(SetParameters, service) for _ in range(clients)]
    deadline = time.monotonic() + 30
    while not all(c.service_is_ready() for c in callers) and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.05)
    sent: list[tuple[float, object]] = []
    answered: dict[int, float] = {}
    k = 0
    start_time = time.monotonic()
    next_send = start_time
    while time.monotonic() - start_time < seconds:
        now = time.monotonic()
        if now >= next_send:
            for caller in callers:
                value = 0.003 + 1e-7 * (k % 100)
                future = caller.call_async(SetParameters.Request(parameters=[
                    Parameter('k_p', value=[value]).to_parameter_msg()]))
                index = len(sent)
                future.add_done_callback(lambda f, i=index: answered.setdefault(
                    i, time.monotonic()))
                sent.append((now, future))
                k += 1
            next_send += 1.0 / rate
        executor.spin_once(timeout_sec=max(0.0, min(0.002, next_send - time.monotonic())))
    end = time.monotonic() + GIVE_UP
    while len(answered) < len(sent) and time.monotonic() < end:
        executor.spin_once(timeout_sec=0.01)
    for caller in callers:
        node.destroy_client(caller)
    return [answered[i] - t if i in answered else float('inf')
            for i, (t, _) in enumerate(sent)]


def _estop_ticks(node, executor, trials: int) -> list[int]:
    """Ticks from the sim time an ~/estop is answered at to the first applied 0 V."""
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState
    from std_srvs.srv import Trigger
    applied: dict[int, list[float]] = {}
    every = QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE)
    # (every message: a reader that drops the oldest would see the first zero ticks late)
    node.create_subscription(JointState, '/sim_bridge/applied_voltage', lambda m: applied.
                             __setitem__(m.header.stamp.sec * 10**9 + m.header.stamp.nanosec,
                                         list(m.effort)), every)
    estop = node.create_client(Trigger, '/sim_bridge/estop')
    clear = node.create_client(Trigger, '/sim_bridge/clear_estop')
    ticks = []
    for _ in range(trials):
        for client in (estop, clear):
            while not client.service_is_ready():
                executor.spin_once(timeout_sec=0.05)
        future = estop.call_async(Trigger.Request())
        while not future.done():
            executor.spin_once(timeout_sec=0.01)
        at = round(float(future.result().message.split('t=')[1].split()[0]) * 1e9)
        deadline = time.monotonic() + 5
        while not any(s > at and v == [0.0] * len(v) for s, v in applied.items()) and \
                time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.01)
        zeros = sorted(s for s, v in applied.items() if s > at and not any(v))
        ticks.append(round((zeros[0] - at) / 1e6) if zeros else -1)
        future = clear.call_async(Trigger.Request())
        while not future.done():
            executor.spin_once(timeout_sec=0.01)
        end = time.monotonic() + 0.3
        while time.monotonic() < end:
            executor.spin_once(timeout_sec=0.01)
    return ticks


@contextmanager
def _client_node(name: str, domain: int) -> Iterator[tuple[Any, Any]]:
    """An rclpy node of this process on ``domain`` and its executor, shut down after."""
    import rclpy
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain)
    node = rclpy.create_node(name, context=context)
    executor = rclpy.executors.SingleThreadedExecutor(context=context)
    executor.add_node(node)
    try:
        yield node, executor
    finally:
        executor.shutdown()
        node.destroy_node()
        context.try_shutdown()


def _bare_latencies(domain: int, rate: float, seconds: float) -> list[float]:
    """The same load against a bare rclpy node that does nothing else (its own process)."""
    server = start(['-c', 'import rclpy, rclpy.node; rclpy.init(); n = rclpy.node.Node('
                    '"joint_pid_controller"); n.declare_parameter("k_p", [0.003]); '
                    'rclpy.spin(n)'], domain)
    try:
        with _client_node('bench_bare', domain) as (node, executor):
            return _latencies(node, executor, '/joint_pid_controller/set_parameters', rate,
                              seconds)
    finally:
        stop([server])


def _percentiles(values: list[float]) -> str:
    finite = [v for v in values if v != float('inf')]
    late = len(values) - len(finite)
    p50, p99 = np.percentile(values, [50, 99]) if not late else (
        np.percentile(finite, 50) if finite else float('inf'), float('inf'))
    return (f'p50 {p50 * 1e3:.1f} ms, p99 {p99 * 1e3:.1f} ms, max '
            f'{max(finite) * 1e3 if finite else float("inf"):.1f} ms, '
            f'{len(finite)}/{len(values)} answered')


def rows(quick: bool = False) -> list[Row]:
    """The service rows; a note where ROS 2 is absent."""
    import importlib.util
    if importlib.util.find_spec('rclpy') is None:
        return [Row('ROS services while running', 'not run: no rclpy (source '
                    '/opt/ros/jazzy/setup.bash)', '', '', None)]
    os.environ.update(ROS_ENV)
    rate, seconds, trials = 50.0, (2.0 if quick else 5.0), (5 if quick else 20)
    domain = 100 + os.getpid() % 40
    bare = _bare_latencies(domain + 1, rate, seconds)
    config = str(REPO / 'config' / 'pid_step.yaml')
    processes = [start(['-m', 'sim_bridge.node', '--ros-args', '--params-file', config], domain),
                 start(['-m', 'robot_control.nodes.joint_pid_controller', '--ros-args',
                        '--params-file', config], domain)]
    try:
        with _client_node('bench_services', domain) as (node, executor):
            warm = time.monotonic() + 3.0  # the graph under way (discovery, the first ticks)
            while time.monotonic() < warm:
                executor.spin_once(timeout_sec=0.05)
            ours = _latencies(node, executor, '/joint_pid_controller/set_parameters', rate,
                              seconds)
            ticks = _estop_ticks(node, executor, trials)
    finally:
        stop(processes)
    p99 = float(np.percentile(ours, 99))
    next_tick = sum(t == 1 for t in ticks)
    return [Row('ROS parameter sets, graph running lockstep', f'2 clients x {rate:g}/s, '
                f'{seconds:g} s', _percentiles(ours), _percentiles(bare) + ' (bare rclpy node)',
                float(np.percentile(bare, 99)) / p99 if p99 > 0 else None,
                'p99 < 100 ms'),
            Row('ROS e-stop, graph running lockstep', f'{trials} calls',
                f'{next_tick}/{trials} at the next tick (ticks: {min(ticks)}-{max(ticks)})',
                '', None, 'the next tick')]


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument('--quick', action='store_true')
    args = parser.parse_args()
    print(markdown(rows(args.quick)))


if __name__ == '__main__':
    main()
