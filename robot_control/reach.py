"""A target the robot does not reach: the tracking error stays large and stops shrinking (pure).

The checks before a run refuse what the model can tell is out of reach (a pose beyond the
arm's reach sphere, a joint reference beyond the limits); they cannot see a target just outside
the true workspace (inside the sphere, but where no joint configuration puts the tool -- a
planar arm asked off its plane, a pose its joint limits forbid) or a wall in the way. What the
run shows then is an error that stays: ``StalledError`` watches the error norm a law reports
and says so once, in one line, when it has stayed above a threshold for two windows in a row
and the second window's smallest error is not 10 % below the first's (a slow but converging
loop, or a step still settling, is not warned about). The embedded runner and the controller
node both build theirs with ``monitor_for`` and feed it every tick.

What is watched: the tool position error |x - x_d| (eq 60) where the law reports one (task
space), else the largest joint error |q - q_d| (joint space). Laws that regulate a force
(impedance, admittance, hybrid) are not watched: an error against an environment is what
sets their force (K_d e = -F_e at rest, eq 110), not a failure to reach.
"""

from __future__ import annotations

import math
from typing import Any

from robot_control.signals import Measurement, ReferenceSample

TASK_THRESHOLD = 0.01  # m: a tool this far from its target for a second is not on it
JOINT_THRESHOLD = 0.05  # rad (2.9 degrees)
WINDOW = 0.5  # s: the error is above the threshold for two of these, not shrinking
SAMPLE = 0.01  # s between two looks at the error (a window holds 50; a tick costs less)
PROGRESS = 0.1  # a window whose smallest error is this fraction below the last one's: moving


class StalledError:
    """Watches one error norm over time; ``update`` returns the warning line once, when the
    error has stayed above ``threshold`` for two windows of ``window`` seconds without
    shrinking by ``progress`` between them; ``warning`` holds it until the error drops
    below the threshold again (then a later stall is warned about anew)."""

    def __init__(self, what: str, threshold: float, unit: str, scale: float,
                 window: float = WINDOW, progress: float = PROGRESS) -> None:
        """``what``: the error's name in the line; ``unit``, ``scale``: how it is printed
        (mm: 1e3 on metres)."""
        self.what, self.threshold, self.unit, self.scale = what, threshold, unit, scale
        self.window, self.progress = window, progress
        self.warning = ''
        self.reset()

    def reset(self) -> None:
        """Forget the error's history (and any warning)."""
        self.since: float | None = None  # when the error went above the threshold
        self.window_start = 0.0
        self.window_min = math.inf
        self.last_min: float | None = None
        self.warning = ''

    def update(self, time: float, error: float) -> str:
        """The error norm at ``time``; the warning line when a stall is first seen, else ''."""
        if not error > self.threshold:  # (NaN: a fault, said elsewhere)
            if self.since is not None:
                self.reset()
            return ''
        if self.since is None:
            self.since, self.window_start = time, time
        if error < self.window_min:
            self.window_min = error
        if time - self.window_start < self.window:
            return ''
        last, self.last_min = self.last_min, self.window_min
        self.window_start, self.window_min = time, math.inf
        if last is None or self.warning or self.last_min < (1.0 - self.progress) * last:
            return ''
        s = self.scale
        self.warning = (f'the {self.what} error has stayed above {self.threshold * s:g} '
                        f'{self.unit} for {time - self.since:.3g} s (t = {self.since:.3f} .. '
                        f'{time:.3f} s; now {error * s:.4g} {self.unit}) and is not getting '
                        'smaller: the target may be out of reach (outside the workspace, '
                        'beyond a joint limit, or an obstacle in the way)')
        return self.warning


class ReachMonitor:
    """A law's error, as ``monitor_for`` chose it, fed to a StalledError every tick."""

    def __init__(self, controller: Any, task: bool) -> None:
        self.controller, self.task = controller, task
        self.every = max(1, int(round(SAMPLE / controller.robot.control_period)))
        self._count = 0
        self.stalled = StalledError('tool position', TASK_THRESHOLD, 'mm', 1e3) if task \
            else StalledError('joint tracking', JOINT_THRESHOLD, 'mrad', 1e3)

    @property
    def warning(self) -> str:
        """The stall warned about, while it lasts ('' otherwise)."""
        return self.stalled.warning

    def update(self, measurement: Measurement, reference: ReferenceSample) -> str:
        """After the law's step at this measurement: the warning line once, else '' (the
        error is looked at every SAMPLE seconds of ticks)."""
        self._count += 1
        if self._count < self.every:
            return ''
        self._count = 0
        controller = self.controller
        # (on lists: numpy's per-call cost is most of a tick's on these 1-7 values)
        if self.task:
            e = controller.last_state.get('position_error')
            if e is None:  # (a held tick: no update)
                return ''
            error = math.sqrt(sum(x * x for x in e.tolist()))
        else:
            q = controller.joint_positions(measurement)[0].tolist()
            error = max([abs(a - b) for a, b in zip(q, reference.position.tolist())])
        return self.stalled.update(measurement.time, error)

    def reset(self) -> None:
        """A new run (the simulation was reset)."""
        self.stalled.reset()
        self._count = 0


def monitor_for(controller: Any) -> ReachMonitor | None:
    """The reach monitor of ``controller``'s law: task space where it reports a tool position
    error (``space: task``), joint space otherwise; None for the force laws (module doc)."""
    from robot_control.controllers import ImpedanceController
    if isinstance(controller, ImpedanceController):
        return None
    task = getattr(controller, 'task', None) is not None
    return ReachMonitor(controller, task)
