"""The drive supervisor: watchdog, e-stop, rejection counts, overrun statistics (pure).

Kept apart from the node so it is tested without ROS; every transition is logged once. The
watchdog runs in sim time: ``fresh`` takes the stamp of the measurement a command answers,
``expired`` the sim time the command would be applied at, so the age of the command held is
measured the same way in lockstep and in realtime, whatever the executor's latency.
"""

from __future__ import annotations

import os
from collections import deque
from dataclasses import dataclass, field
from typing import Any

import numpy as np

JITTER_WINDOW = 10000  # the last ticks the jitter percentiles of ~/status are taken over


def request_realtime_scheduling(priority: int) -> str:
    """Put the calling thread under SCHED_FIFO at ``priority`` (on Linux a thread is its own
    scheduling entity); '' when granted or not asked for (0), else why not."""
    if not priority:
        return ''
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
    except (AttributeError, OSError) as error:  # no right to it (or not Linux)
        return (f'realtime_priority={priority}: SCHED_FIFO refused ({error}); pacing with the '
                'normal scheduler (set realtime_priority:=0 to not ask)')
    return ''


@dataclass
class Supervisor:
    """State of the safety layer in front of the drives."""

    timeout: float
    last_command: float | None = None
    stale: bool = False
    estopped: bool = False
    rejections: dict[str, int] = field(default_factory=dict)
    ticks: int = 0
    overruns: int = 0
    worst_lateness: float = 0.0
    longest_overrun_run: int = 0  # most consecutive overruns (libfranka stops at 20)
    _overrun_run: int = 0
    _lateness: deque = field(default_factory=lambda: deque(maxlen=JITTER_WINDOW))
    _waiting_since: float | None = None
    _first_wait: float | None = None
    _said_waiting: bool = False
    _said: set[str] = field(default_factory=set)

    def fresh(self, now: float, logger: Any) -> None:
        """A valid command answering the measurement of sim time ``now`` was taken."""
        if self.stale:
            logger.info('fresh command: resuming')
        self.stale = False
        self.last_command = now
        self._said_waiting = False
        self._first_wait = None

    def expired(self, now: float, logger: Any) -> bool:
        """True (and stale, said once) when the command held at sim time ``now`` is older
        than the timeout."""
        if self.last_command is None or now - self.last_command <= self.timeout + 1e-12:
            return self.stale
        if not self.stale:
            logger.warn(f'watchdog: no command for {now - self.last_command:.3f} s '
                        f'(> {self.timeout:g} s): zero volts until a fresh command')
        self.stale = True
        return True

    def rejected(self, reason: str, logger: Any) -> None:
        """Count a rejected command; say each distinct reason once."""
        key = reason.split('=')[0]
        if key not in self.rejections:
            logger.warn(f'rejected command: {reason} (holding the last safe command)')
        self.rejections[key] = self.rejections.get(key, 0) + 1

    def say_once(self, key: str, text: str, logger: Any, error: bool = False) -> None:
        """Warn (or log an error) ``text`` the first time ``key`` happens (until the next
        reset)."""
        if key not in self._said:
            self._said.add(key)
            if error:  # rclpy fixes a call site's severity: one call per level
                logger.error(text)
            else:
                logger.warn(text)

    def waiting_for_controller(self, now: float, logger: Any) -> None:
        """Lockstep before the first measurement: say once, after a while, what is missing."""
        if self._first_wait is None:
            self._first_wait = self._waiting_since = now
        elif now - self._first_wait > max(self.timeout, 1.0):
            self.say_once('no controller', 'lockstep: waiting for a controller (a node that '
                          'publishes motor_voltage and subscribes joint_states) before t=0',
                          logger)

    def estop(self, logger: Any) -> None:
        """Latch zero volts."""
        if not self.estopped:
            logger.warn('e-stop: zero volts, latched until ~/clear_estop')
        self.estopped = True

    def clear_estop(self, logger: Any) -> None:
        """Release the latch (commands flow again)."""
        if self.estopped:
            logger.info('e-stop cleared')
        self.estopped = False

    def published(self, now: float) -> None:
        """A measurement went out; in lockstep we now wait for its answer."""
        self._waiting_since = now
        if self._first_wait is None:
            self._first_wait = now

    def waited(self, now: float) -> float:
        """Wall seconds since the last measurement went out (before the first: since the
        simulation began waiting for a controller)."""
        return 0.0 if self._waiting_since is None else now - self._waiting_since

    def check_waiting(self, now: float, sim_time: float, waiting: bool, logger: Any) -> None:
        """Say once that the simulation is paused for want of a command."""
        if not waiting or self._first_wait is None:
            return
        if now - self._first_wait > max(self.timeout, 1.0) and not self._said_waiting:
            logger.warn(f'lockstep: waiting for a command on motor_voltage (sim paused at '
                        f't={sim_time:.3f} s)')
            self._said_waiting = True

    def tick(self, lateness: float) -> None:
        """Realtime statistics: an overrun is a tick that ended after its deadline."""
        self.ticks += 1
        if lateness > 0.0:
            self.overruns += 1
            self._overrun_run += 1
            self.longest_overrun_run = max(self.longest_overrun_run, self._overrun_run)
        else:
            self._overrun_run = 0
        self.worst_lateness = max(self.worst_lateness, lateness)
        self._lateness.append(lateness)

    def jitter_ms(self) -> dict[str, str]:
        """Percentiles of the lateness of the last JITTER_WINDOW ticks against their
        deadlines [ms] (negative: early)."""
        if not self._lateness:
            return {'jitter_p50_ms': '', 'jitter_p99_ms': '', 'jitter_p999_ms': ''}
        p50, p99, p999 = np.percentile(np.fromiter(self._lateness, float), [50, 99, 99.9])
        return {'jitter_p50_ms': f'{p50 * 1e3:.3f}', 'jitter_p99_ms': f'{p99 * 1e3:.3f}',
                'jitter_p999_ms': f'{p999 * 1e3:.3f}'}

    def reset(self) -> None:
        """After a simulation reset: nothing stale, no pending watchdog."""
        self.last_command = None
        self.stale = False
        self._said_waiting = False
        self._said.clear()

    def status(self, plant: Any) -> dict[str, str]:
        """Key-values for ~/status."""
        overrun = 100.0 * self.overruns / self.ticks if self.ticks else 0.0
        return {'sim_time': f'{plant.time:.6f}', 'stale': str(self.stale).lower(),
                'estop': str(self.estopped).lower(),
                'rejected_commands': str(plant.rejected_commands),
                'rejections': ', '.join(f'{k}: {v}' for k, v in self.rejections.items()),
                'overruns': str(self.overruns), 'overrun_percent': f'{overrun:.2f}',
                'longest_overrun_run': str(self.longest_overrun_run),
                'worst_lateness_ms': f'{self.worst_lateness * 1e3:.3f}', **self.jitter_ms()}
