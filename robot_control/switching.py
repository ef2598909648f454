"""Controller switching (pure): who owns the drives at each tick, and the schedule of a scenario.

Several controllers may run beside one plant; one owns the drives (sim_bridge's
``active_controller``, the first controller named there at t = 0) and the others are on
standby -- they answer every tick, their commands are not applied, and what they integrate is
held (robot_control.controllers.base: the drives override them). A switch hands the drives to
another at a tick boundary, as ros2_control's controller manager does between two cycles: the
incoming law is activated (``Controller.activate``) and its first step starts from the present
state and the applied voltage (``bumpless_start``); the outgoing law goes to standby.

A schedule is sim_bridge's ``switch.at`` (ascending sim times) and ``switch.to`` (node names):
the drives go to ``switch.to[i]`` at the first tick whose time is at or after ``switch.at[i]``.
(The form ``switch: [{at: 1.0, to: ...}]`` is no ROS parameter file: rcl's parser refuses a
list of mappings -- 'Sequence should be of same type' -- so the two lists are the form both
``--params-file`` and the embedded runner read.) The embedded runner and sim_bridge follow the
same rule, so both switch at the same tick.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping, Sequence

from robot_control.errors import ConfigError

# a tick is at or after ``at`` when its time is not below ``at`` by more than this (ticks are
# sums of float periods: 1.0 may come as 0.9999999999999999)
TIME_TOLERANCE = 1e-9


@dataclass(frozen=True)
class Switch:
    """One scheduled hand-over: the drives to the node ``to`` at sim time ``at``."""

    at: float
    to: str

    def due(self, time: float) -> bool:
        """Whether the tick at ``time`` is at or after this switch."""
        return time >= self.at - TIME_TOLERANCE


def node_name(name: str) -> str:
    """A controller's fully qualified node name ('joint_pid_controller' -> '/joint_pid...')."""
    return name if name.startswith('/') else f'/{name}'


def schedule(sim: Mapping[str, Any], where: str = 'sim_bridge') -> tuple[Switch, ...]:
    """The switches of sim_bridge's parameters (``switch.at``, ``switch.to``), checked:
    as many times as names, ascending times, names that are nodes."""
    times: Sequence[float] = sim.get('switch.at') or []
    names: Sequence[str] = sim.get('switch.to') or []
    if len(times) != len(names):
        raise ConfigError(f'{where}: switch.at has {len(times)} times and switch.to '
                          f'{len(names)} nodes: give one node per time')
    for earlier, later in zip(times, times[1:]):
        if later < earlier:
            raise ConfigError(f'{where}: switch.at must ascend ({earlier:g} before {later:g})')
    for name in names:
        if not name or not name.strip('/'):
            raise ConfigError(f'{where}: switch.to has an empty node name')
    return tuple(Switch(float(t), node_name(n)) for t, n in zip(times, names))
