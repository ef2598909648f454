"""Bare rclpy ping-pong between two processes: the ceiling for any lockstep loop over DDS.

    python bench/pingpong.py echo          # process B: answers every ping
    python bench/pingpong.py ping SECONDS  # process A: prints round trips per second, then
                                           # the share [%] of round trips slower than 4, 2
                                           # and 1 ms (the realtime periods' floor)
"""

from __future__ import annotations

import sys
import time

import rclpy
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
PERIODS = (0.004, 0.002, 0.001)  # s: 250 Hz, 500 Hz, 1 kHz


def echo() -> None:
    rclpy.init()
    node = rclpy.create_node('pong')
    publisher = node.create_publisher(Float64MultiArray, 'pong', QOS)
    node.create_subscription(JointState, 'ping',
                             lambda m: publisher.publish(Float64MultiArray(data=m.position)),
                             QOS)
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
        pass
    rclpy.try_shutdown()


def ping(seconds: float) -> tuple[float, dict[float, float]]:
    rclpy.init()
    node = rclpy.create_node('ping')
    publisher = node.create_publisher(JointState, 'ping', QOS)
    count = [0]
    sent = [0.0]
    round_trips: list[float] = []

    def on_pong(message: Float64MultiArray) -> None:
        now = time.perf_counter()
        round_trips.append(now - sent[0])
        count[0] += 1
        sent[0] = now
        publisher.publish(JointState(name=['joint1'], position=[float(count[0])]))
    node.create_subscription(Float64MultiArray, 'pong', on_pong, QOS)
    deadline = time.monotonic() + 20
    while publisher.get_subscription_count() == 0 or node.count_publishers('pong') == 0:
        rclpy.spin_once(node, timeout_sec=0.05)
        if time.monotonic() > deadline:
            raise SystemExit('no echo process')
    time.sleep(0.5)
    sent[0] = time.perf_counter()
    publisher.publish(JointState(name=['joint1'], position=[0.0]))
    start = time.monotonic()
    while time.monotonic() - start < seconds:
        rclpy.spin_once(node, timeout_sec=0.1)
    rate = count[0] / (time.monotonic() - start)
    rclpy.try_shutdown()
    slower = {period: 100.0 * sum(t > period for t in round_trips) / max(len(round_trips), 1)
              for period in PERIODS}
    return rate, slower


if __name__ == '__main__':
    if sys.argv[1] == 'echo':
        echo()
    else:
        rate, slower = ping(float(sys.argv[2]))
        print(f'{rate:.1f}', *(f'{slower[p]:.2f}' for p in PERIODS))
