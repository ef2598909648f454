"""Lockstep over ROS vs a bare rclpy ping-pong, and realtime overruns (needs ROS 2 Jazzy).

    source /opt/ros/jazzy/setup.bash && .venv/bin/python bench/bench_ros_lockstep.py

1. Lockstep: sim_bridge + a controller in two processes (the PID on the single link; the
   gravity-compensated PD on the two-link arm, whose wrench is a third per-tick topic); sim
   steps per wall second,
   printed beside the round trips per second of bench/pingpong.py (two bare rclpy
   processes) measured in the same run, and the ratio (target >= 0.6).
2. Realtime: sim_bridge paced at 1 kHz, 500 Hz and 250 Hz with the controller and the
   recorder attached, over 30 s windows (3 s with --quick); the overrun percentage, the
   longest run of overruns and the jitter from ~/status, beside the share of bare
   ping-pong round trips slower than the period (a tick cannot be on time when its round
   trip is not).
"""

from __future__ import annotations

import argparse
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
LOG = open(os.environ.get('BENCH_LOG', os.devnull), 'a')  # BENCH_LOG=file keeps the nodes' output
sys.path.insert(0, str(REPO / 'test'))

from ros_harness import ROS_ENV  # noqa: E402
from table import Row, markdown  # noqa: E402


# s of sim time before the window opens: the nodes' own start-up (imports, discovery, the
# recorder's first chunks) is not what the steady state costs
WARM_UP = 1.5


def environment(domain: int) -> dict[str, str]:
    return {**os.environ, **ROS_ENV, 'ROS_DOMAIN_ID': str(domain)}


def start(args: list[str], domain: int) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, *args], env=environment(domain), cwd=REPO,
                            stdout=LOG, stderr=subprocess.STDOUT,
                            start_new_session=True)


def stop(processes: list[subprocess.Popen]) -> None:
    for process in processes:
        if process.poll() is None:
            os.killpg(process.pid, signal.SIGINT)
    for process in processes:
        try:
            process.wait(5)
        except subprocess.TimeoutExpired:
            os.killpg(process.pid, signal.SIGKILL)


def pingpong(seconds: float, domain: int) -> tuple[float, dict[int, float]]:
    """Round trips per second, and {rate [Hz]: % of round trips slower than its period}."""
    echo = start(['bench/pingpong.py', 'echo'], domain)
    try:
        result = subprocess.run([sys.executable, 'bench/pingpong.py', 'ping', str(seconds)],
                                env=environment(domain), cwd=REPO, capture_output=True,
                                text=True, timeout=60)
        rate, *slower = (float(v) for v in result.stdout.split())
        return rate, dict(zip((250, 500, 1000), slower))
    finally:
        stop([echo])


def graph_rate(seconds: float, domain: int, extra: list[str], record: bool = False,
               case: tuple[str, str] = ('pid_step.yaml', 'joint_pid_controller')
               ) -> dict[str, float]:
    """Start the graph (and the recorder); the sim steps per wall second and the overruns
    between two of sim_bridge's ~/status reports, ``seconds`` or more apart (sampled only
    there: an observer of every joint_states would be a third process taking CPU from the
    two measured, which the ping-pong does not have)."""
    import rclpy
    from diagnostic_msgs.msg import DiagnosticStatus
    config = str(REPO / 'config' / case[0])
    processes = [start(['-m', 'sim_bridge.node', '--ros-args', '--params-file', config,
                        *extra], domain),
                 start(['-m', f'robot_control.nodes.{case[1]}', '--ros-args',
                        '--params-file', config], domain)]
    folder = Path(tempfile.mkdtemp(prefix='bench_record_'))
    if record:
        processes.append(start(['-m', 'robot_control.nodes.recorder', '--ros-args', '-p',
                                f'output:={folder / "realtime.mcap"}'], domain))
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain)
    node = rclpy.create_node('bench', context=context)
    executor = rclpy.executors.SingleThreadedExecutor(context=context)
    executor.add_node(node)
    statuses: list[tuple[float, dict[str, str]]] = []  # (received [s, monotonic], fields)
    node.create_subscription(
        DiagnosticStatus, '/sim_bridge/status',
        lambda m: statuses.append((time.monotonic(), {kv.key: kv.value for kv in m.values})),
        10)

    def next_status() -> tuple[float, dict[str, str]]:
        count, deadline = len(statuses), time.monotonic() + 5
        while len(statuses) == count and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
        if len(statuses) == count:
            raise RuntimeError('sim_bridge sent no ~/status')
        return statuses[-1]
    try:
        deadline = time.monotonic() + 30
        while (not statuses or float(statuses[-1][1]['sim_time']) < WARM_UP) and \
                time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
        t0, first = next_status()
        while time.monotonic() - t0 < seconds:
            executor.spin_once(timeout_sec=0.05)
        t1, last = next_status()
        period = float(extra[-1].split(':=')[1]) if extra else 0.001
        sim = float(last['sim_time']) - float(first['sim_time'])
        overruns = int(last['overruns']) - int(first['overruns'])
        return {'steps_per_second': sim / period / (t1 - t0),
                'overrun_percent': 100.0 * overruns / max(sim / period, 1.0),
                'longest_overrun_run': float(last.get('longest_overrun_run', 'nan')),
                'jitter_p99_ms': float(last.get('jitter_p99_ms') or 'nan')}
    finally:
        executor.shutdown()
        node.destroy_node()
        context.try_shutdown()
        stop(processes)
        shutil.rmtree(folder, ignore_errors=True)


def rows(quick: bool = False, seconds: float | None = None,
         realtime_seconds: float | None = None) -> list[Row]:
    """Lockstep vs ping-pong, and realtime overruns (over 30 s windows, 3 s with ``quick``);
    a note where ROS 2 is absent."""
    import importlib.util
    if importlib.util.find_spec('rclpy') is None:
        return [Row('ROS lockstep and realtime', 'not run: no rclpy (source '
                    '/opt/ros/jazzy/setup.bash)', '', '', None)]
    seconds = seconds or (3.0 if quick else 10.0)
    realtime_seconds = realtime_seconds or (3.0 if quick else 30.0)
    os.environ.update(ROS_ENV)
    domain = 150 + os.getpid() % 50
    # each lockstep case between two ping-pong runs, against their mean: the machine's speed
    # drifts within a minute by more than the margins measured
    before, slower = pingpong(seconds, domain)
    out = []
    for robot, case in (('single_link', ('pid_step.yaml', 'joint_pid_controller')),
                        ('two_link_arm + wrench', ('two_link_gravity_pd.yaml',
                                                   'gravity_pd_controller'))):
        lockstep = graph_rate(seconds, domain + 1, [], case=case)
        after, _ = pingpong(seconds, domain)
        bare, before = (before + after) / 2.0, after
        out.append(Row('ROS lockstep, two processes', f'{robot}, {case[1]}',
                       f'{lockstep["steps_per_second"]:.0f} steps/s',
                       f'{bare:.0f} round trips/s (rclpy ping-pong, before and after)',
                       lockstep['steps_per_second'] / bare, '>= 0.6 and >= 1000 steps/s'))
    for rate in (1000, 500, 250):
        result = graph_rate(realtime_seconds, domain + 2, ['-p', 'mode:=realtime', '-p',
                                                  f'control_period:={1.0 / rate}'],
                            record=True)
        goal = ('< 1 %, no 20 in a row' if rate == 250 else
                f'<= {slower[rate] + 2:.1f} % (bare share + 2)')
        out.append(Row('ROS realtime, recorder on', f'{rate} Hz, {realtime_seconds:g} s',
                       f'{result["overrun_percent"]:.2f} % overruns (longest run '
                       f'{result["longest_overrun_run"]:.0f}), jitter p99 '
                       f'{result["jitter_p99_ms"]:.2f} ms',
                       f'{slower[rate]:.2f} % of ping-pong round trips > {1e3 / rate:g} ms',
                       None, goal))
    return out


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument('--seconds', type=float, default=5.0,
                        help='wall seconds per lockstep and ping-pong case')
    parser.add_argument('--realtime-seconds', type=float, default=30.0,
                        help='wall seconds per realtime case (the overruns window)')
    args = parser.parse_args()
    os.environ.update(ROS_ENV)  # this process's own rclpy: loopback only, like the others
    print(markdown(rows(seconds=args.seconds, realtime_seconds=args.realtime_seconds)))


if __name__ == '__main__':
    main()
