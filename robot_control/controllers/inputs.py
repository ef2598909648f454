"""The inputs a law takes beyond its measurement and reference, declared by the law (pure).

A law lists them in ``Controller.INPUTS``; the one generic controller node
(robot_control.nodes.controller_node) wires each -- a subscription or a std_srvs/Trigger
service under the node's name -- so the node carries no law's own inputs (the impedance
law's ``~/tare`` and ``~/target_wrench`` were hand-wired there before). What a law changes
itself and a user must see (a tare's bias) comes back as parameter changes
(``Controller.parameter_updates``), set by the node so that ``ros2 param get`` shows them.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable


@dataclass(frozen=True)
class TopicInput:
    """A topic the law's node subscribes to (``name``, e.g. '~/target_wrench', of
    ``msgtype``, e.g. 'geometry_msgs/msg/WrenchStamped'): each message becomes parameter
    changes through ``to_parameters(message)`` -- validated like any other set, refused
    (counted, WARN) when it raises ValueError or the set is refused -- so what it set is what
    ``ros2 param get`` shows."""

    name: str
    msgtype: str
    to_parameters: Callable[[Any], dict[str, Any]]
    description: str


@dataclass(frozen=True)
class ServiceInput:
    """A std_srvs/Trigger service of the law's node (``name``, e.g. '~/tare') that calls the
    law's method ``method`` (no arguments; it takes effect at the next tick) and answers
    ``answer``, formatted with ``t``, the sim time of the last tick answered."""

    name: str
    method: str
    answer: str
    description: str


LawInput = TopicInput | ServiceInput
