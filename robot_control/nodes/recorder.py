"""``ros2 run robot_control recorder``: the graph's topics to an MCAP bag, crash-safe.

Messages are taken as rclpy serialized CDR (raw subscriptions) and written with the ros2
profile and the Jazzy ros2msg schemas, in small chunks flushed at once, so ``kill -9`` loses
at most the chunk being filled. The bag is written as ``OUTPUT.partial-PID`` and renamed onto
``output`` once complete (SIGINT/SIGTERM: the summary written, then the rename), so the name
never holds half a bag; a crash leaves the partial file, which ``robot-control bag recover``
completes. Log time is the message's header stamp when it has one (every per-tick topic of
the graph has; /tf's and a MarkerArray's: their first element's), else the newest
measurement's stamp taken (0 before it: the descriptions, on the sim time axis). The
graph's topics -- and a controller's ``/<name>/desired`` and ``/<name>/state`` named in
``topics`` -- are subscribed at start, before any publisher exists, so nothing from t = 0 is
missed; others are subscribed when discovery finds them.

It reports the stamp of the newest ``joint_states`` it has taken on ``/recorder_progress``
(every PROGRESS_EVERY measurements, and at each housekeeping pass when it changed), and a
lockstep sim_bridge runs at most its ``recorder_lag`` of sim time ahead of the slowest
recorder -- so the backlog a ``kill -9`` loses stays within that, besides the chunk.
"""

from __future__ import annotations

import struct
import sys
import time
from pathlib import Path
from typing import Any

from rclpy.node import Node
from sensor_msgs.msg import TimeReference
from rosidl_runtime_py.utilities import get_message

from robot_control import messages as msgs
from robot_control import wire
from robot_control.bag import RECORDER_PARAMETERS, RawBagWriter
from robot_control.nodes.common import (LATEST, PROGRESS, RECORDING, declare_table, node_names,
                                        spin_node)

KNOWN_TYPES = {msgs.TOPIC_JOINT_STATES: msgs.JOINT_STATE,
               msgs.TOPIC_MOTOR_VOLTAGE: msgs.JOINT_STATE,
               msgs.TOPIC_APPLIED_VOLTAGE: msgs.JOINT_STATE,
               msgs.TOPIC_WRENCH: msgs.WRENCH_STAMPED,
               msgs.TOPIC_TF: msgs.TF_MESSAGE,
               msgs.TOPIC_WRENCH_MARKER: msgs.MARKER,
               **msgs.LATCHED_TOPICS}
# arrays of stamped messages (TFMessage, MarkerArray): logged at their first element's stamp
STAMPED_ARRAYS = (msgs.TF_MESSAGE, msgs.MARKER_ARRAY)
SUFFIX_TYPES = {'/desired': msgs.JOINT_TRAJECTORY, '/state': msgs.JOINT_STATE}
PROGRESS_EVERY = 10  # measurements taken between two progress reports


def known_type(topic: str) -> str | None:
    """The message type of one of the graph's topics, by name (None for others)."""
    if topic in KNOWN_TYPES:
        return KNOWN_TYPES[topic]
    return next((t for suffix, t in SUFFIX_TYPES.items() if topic.endswith(suffix)), None)


class RecorderNode(Node):
    """Subscribes to the configured topics (and any ``*/desired``, ``*/state``) and writes."""

    def __init__(self) -> None:
        super().__init__('recorder')
        values = RECORDER_PARAMETERS.resolve(declare_table(self, RECORDER_PARAMETERS),
                                             where='recorder')
        self.output = Path(values['output'])
        self.wanted = values['topics']
        self.bag = RawBagWriter(self.output, chunk_size=values['chunk_size'])
        self.subscribed: dict[str, Any] = {}
        self.count = 0
        self.failed = False
        # the newest joint_states stamp taken (ns) and the one last reported
        self.taken: int | None = None
        self.plant_names: set[str] = set()  # who publishes /sim_bridge/plant_description
        self._reported: int | None = None
        self._since_report = 0
        self.progress_pub: Any = self.create_publisher(TimeReference,
                                                       msgs.TOPIC_RECORDER_PROGRESS, PROGRESS)
        self._progress = TimeReference(source=self.get_fully_qualified_name())
        for topic in self.wanted:  # the graph's own topics: no need to wait for discovery
            msgtype = known_type(topic)
            if msgtype is not None:
                self._subscribe(topic, msgtype)
        self.create_timer(0.1, self._discover)
        self.create_timer(0.05, self._report_progress)
        self._discover()
        self.get_logger().info(f'recording {", ".join(self.wanted)} to {self.output} (as '
                               f'{self.bag.writing.name} until it is complete)')

    def _discover(self) -> None:
        for topic, types in self.get_topic_names_and_types():
            if topic in self.subscribed or not types:
                continue
            if topic in self.wanted or (topic.endswith(tuple(SUFFIX_TYPES))
                                        and known_type(topic) == types[0]):
                self._subscribe(topic, types[0])

    def _subscribe(self, topic: str, msgtype: str) -> None:
        cls = get_message(msgtype)
        stamped = 'header' in cls.get_fields_and_field_types()
        array = msgtype in STAMPED_ARRAYS
        latched = topic in msgs.LATCHED_TOPICS
        self.bag.add_topic(topic, msgtype, latched=latched)

        last: dict[str, Any] = {'time': None, 'raw': None}
        measurements = topic == msgs.TOPIC_JOINT_STATES

        def write(raw: bytes) -> None:
            if stamped or (array and len(raw) >= 16):
                # CDR: encapsulation (byte 1: 1 = little endian), then header.stamp (an
                # array's: its length, then its first element's header.stamp)
                sec, nanosec = struct.unpack_from('<iI' if raw[1] & 1 else '>iI', raw,
                                                  8 if array else 4)
                log_time = sec * 1_000_000_000 + nanosec
                if log_time == last['time'] and raw == last['raw']:
                    return  # sim_bridge re-offered a measurement nobody answered yet
                last['time'], last['raw'] = log_time, raw
            else:  # (a description): at the newest measurement's time, on the sim time axis
                log_time = self.taken or 0
            if self.failed:
                return
            try:
                self.bag.write_raw(topic, raw, log_time)
            except OSError as error:  # disk full: say it once; the bag so far stays readable
                self.failed = True
                self.get_logger().error(f'recording stopped after {self.count} messages: '
                                        f'{error.strerror or error}; {self.bag.writing} is '
                                        'readable up to there (robot-control bag recover '
                                        'completes it)')
                self.destroy_publisher(self.progress_pub)  # the graph waits for it no more
                self.progress_pub = None
                return
            self.count += 1
            if measurements and self._from_plant(raw):
                self.taken = log_time
                self._since_report += 1
                if self._since_report >= PROGRESS_EVERY:
                    self._report_progress()
        self.subscribed[topic] = self.create_subscription(
            cls, topic, write, LATEST if latched else RECORDING, raw=True)
        self.get_logger().info(f'subscribed {topic} [{msgtype}]')

    def _from_plant(self, raw: bytes) -> bool:
        """A joint_states message from the plant (frame_id: the node that publishes
        /sim_bridge/plant_description): only those are progress -- a stray (an unstamped
        ``ros2 topic pub``) is recorded, but cannot make the graph wait for this recorder."""
        if not self.plant_names:
            self.plant_names = node_names(self.get_publishers_info_by_topic(
                msgs.TOPIC_PLANT_DESCRIPTION))
        header = wire.read_header(raw)
        return header is not None and header.frame_id in self.plant_names

    def _report_progress(self) -> None:
        """Tell the graph the newest measurement taken (when it changed)."""
        if self.taken is None or self.taken == self._reported or self.progress_pub is None:
            return
        self._reported, self._since_report = self.taken, 0
        self._progress.header.stamp.sec, self._progress.header.stamp.nanosec = \
            divmod(self.taken, 1_000_000_000)
        self.progress_pub.publish(self._progress)

    @property
    def tick_subscriptions(self) -> list[Any]:
        """What spin_node's TickLoop waits on and takes from at once, outside the executor
        (whose every wake-up costs about as much as a tick): every recorded topic."""
        return list(self.subscribed.values())

    def drain(self, executor: Any, quiet: float = 0.2, limit: float = 3.0) -> None:
        """Before closing: keep taking messages until none came for ``quiet`` s (at most
        ``limit`` s), so a recorder that lags behind the graph still writes what it was sent."""
        deadline = time.monotonic() + limit
        last = -1
        while self.count != last and time.monotonic() < deadline:
            last = self.count
            quiet_until = time.monotonic() + quiet
            while time.monotonic() < quiet_until:
                executor.spin_once(timeout_sec=0.01)

    def close(self) -> None:
        """Finish the bag (summary, footer) and put it in place under ``output``."""
        try:
            self.bag.close()
        except OSError as error:
            self.get_logger().error(f'the bag summary could not be written: {error}; '
                                    f'{self.bag.writing} holds the recording (robot-control '
                                    'bag recover completes it)')
            return
        self.get_logger().info(f'wrote {self.count} messages to {self.output}')


def main(args: list[str] | None = None) -> int:
    """Spin until SIGINT/SIGTERM (rclpy turns both into a shutdown), then close the bag."""
    return spin_node(RecorderNode, args)


if __name__ == '__main__':
    sys.exit(main())
