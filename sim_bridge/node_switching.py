"""sim_bridge's half of a controller switch (rclpy adapter, a mixin of SimBridgeNode).

The drives go from one controller node to another at a tick boundary, as ros2_control's
controller manager switches controllers between two cycles -- asked by the parameter
``active_controller``, by the service ``~/switch_controller`` or by the schedule
``switch.at`` / ``switch.to`` (robot_control.switching: the same rule as the embedded runner,
hence the same numbers). A switch to a node that is not running, or that is not controlling
(its gains refused for the robot: it does not subscribe joint_states, and its /diagnostics
says why), is refused with that reason, and nothing changes.

The hand-over, lockstep: (1) the incoming node has answered the last measurement out (on
standby: its answer was not applied); (2) sim_bridge calls its ``~/activate`` (std_srvs/
SetBool, true) -- it then starts bumpless at the next new measurement it sees: from the present
state and the applied voltage (``Controller.activate``); (3) once it confirmed and the last
measurement is answered (by the owner; with no owner, the plant holds the command it applied),
the gate hands it the drives and the next measurement goes out -- held back until then, so
the incoming law starts at exactly that tick; (4) the outgoing node is told it is on standby
(``~/activate`` false); its answers are standby answers from then on (ignored, counted), what
it integrates is held (it is overridden), and it can be switched back. Realtime: (3) happens
when the incoming confirms (the plant holds the newest command meanwhile).

``~/switch_controller`` is rcl_interfaces/srv/SetParametersAtomically: no service type of
ros2_control is in a bare Jazzy install, and this standard one carries named, typed fields
and one answer {successful, reason} -- so the request names SwitchController's own fields
(``activate_controllers``: the one node that takes the drives; ``deactivate_controllers``:
empty or the owner, which goes to standby either way; ``strictness``: 1 BEST_EFFORT or 2
STRICT, the same here -- one controller owns every motor, so a switch is all or nothing)
plus ``at`` (sim time: the first tick at or after it, as a scheduled switch), and the answer
comes when the switch is done ("drives handed from /a to /b at t=... s") or refused.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.msg import SetParametersResult
from rcl_interfaces.srv import SetParametersAtomically
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.parameter import Parameter, parameter_value_to_python
from rclpy.task import Future
from std_srvs.srv import SetBool

from robot_control.errors import GainError
from robot_control.nodes.common import node_names
from robot_control.switching import TIME_TOLERANCE, Switch, node_name, schedule

SWITCH_TIMEOUT = 2.0  # wall s the incoming node has to answer the measurement and ~/activate


@dataclass
class _Switching:
    """A switch under way."""

    to: str
    at: float | None  # sim time (scheduled), None = the next tick
    origin: str  # 'active_controller', '~/switch_controller', 'the schedule'
    done: Future = field(default_factory=Future)  # (successful, message) when done or refused
    since: float = field(default_factory=time.monotonic)
    requested: bool = False
    confirmed: bool = False


class ControllerSwitching:
    """Switching for SimBridgeNode: needs its ``gate``, ``plant``, ``lock``, ``mode``,
    ``joint_pub``, ``_publish_measurement`` and ``_go_on``."""

    def _init_switching(self, values: dict[str, Any]) -> None:
        self.switch_schedule: list[Switch] = list(schedule(values, 'sim_bridge'))
        self._first_schedule = tuple(self.switch_schedule)
        first = values['active_controller']
        self.gate.assigned = self._first_owner = node_name(first) if first else ''
        self.gate.expected = {s.to for s in self.switch_schedule} | (
            {self.gate.assigned} if self.switch_schedule else set())
        self.switching: _Switching | None = None
        self.switch_held = False  # a measurement is held back for the switch under way
        self.last_offered_ns: int | None = None
        self.switches_done = 0
        self.controller_status: dict[str, str] = {}  # node -> its /diagnostics message
        self._activate_clients: dict[str, Any] = {}
        for name in self.gate.expected:  # (discovered before the first switch is due)
            self._client(name)
        self.create_subscription(DiagnosticArray, '/diagnostics', self._on_diagnostics, 10)
        # its own group: the request waits (async) for the switch, and a callback group is
        # busy while one of its callbacks waits -- in the node's default group it would hold
        # back the incoming node's answer and every timer
        self.create_service(SetParametersAtomically, '~/switch_controller',
                            self._switch_service, callback_group=ReentrantCallbackGroup())
        self.create_timer(0.1, self.watch_switch)
        # lockstep: the controllers on standby that the graph waits for at every tick
        self.standby_waited: set[str] = set(self.gate.expected)

    def standby_lags(self) -> bool:
        """Lockstep with controllers on standby (a switching scenario, or one switched out):
        one of them has not answered the last measurement yet. The step waits for it, so each
        law sees every tick, as the embedded runner steps them -- what a law filters or
        re-anchors on standby is then the same in both, and so is its start when switched
        in. A standby node that leaves the graph is not waited for (``watch_switch``)."""
        answered = self.gate.answered_ns
        if answered is None or self.mode != 'lockstep':
            return False
        heard, owner = self.gate.heard, self.gate.owner
        return any(heard.get(name, -1) < answered for name in self.standby_waited
                   if name != owner)

    def reset_switching(self) -> None:
        """A simulation reset (caller holds the lock): a switch under way is dropped; a
        switching scenario starts again -- its first owner assigned, its schedule whole."""
        self.switch_held = False  # (the reset offers its own first measurement)
        self._cancel_switch('the simulation was reset')
        if not self._first_schedule:
            return
        self.switch_schedule = list(self._first_schedule)
        if self.gate.assigned != self._first_owner:
            self.gate.hand_to(self._first_owner)
            self.set_parameters([Parameter('active_controller', value=self._first_owner)])

    # -- what may be switched to ---------------------------------------------------------
    def _on_diagnostics(self, message: DiagnosticArray) -> None:
        for entry in message.status:
            self.controller_status[entry.name] = entry.message

    def switch_refusal(self, to: str) -> str:
        """Why the drives cannot go to ``to`` now ('' = they can)."""
        if self.switching is not None:
            return f'a switch to {self.switching.to} is under way'
        commanders = node_names(self.get_publishers_info_by_topic(
            self.resolve_topic_name('motor_voltage')))
        if to not in commanders:
            running = ', '.join(sorted(commanders)) or 'none'
            return f'{to} is not running (no node of that name publishes motor_voltage; ' \
                f'running: {running})'
        listeners = node_names(self.get_subscriptions_info_by_topic(self.joint_pub.topic_name))
        if to not in listeners:
            said = self.controller_status.get(to, '')
            return f'{to} is not controlling: ' + (
                said if said.startswith('not controlling') or 'refused' in said else
                'it does not subscribe joint_states (its gains refused for the robot? see '
                'its /diagnostics)')
        return ''

    def _owns(self, to: str) -> bool:
        """``to`` owns the drives, or is the one assigned them while nobody owns them."""
        return to == self.gate.owner or self.gate.owner is None and to == self.gate.assigned

    def _check_active_controller(self, value: str) -> None:
        """On-set: refuse a switch that cannot be made (raise GainError with the reason)."""
        to = node_name(value) if value else ''
        if to and not self._owns(to):
            refusal = self.switch_refusal(to)
            if refusal:
                raise GainError(f'active_controller: {refusal}; nothing changed')

    # -- the hand-over --------------------------------------------------------------------
    def _start_switch(self, to: str, at: float | None, origin: str) -> _Switching | None:
        """Begin a switch (caller holds the lock); None when ``to`` owns the drives already."""
        if self._owns(to):
            return None
        self.switching = _Switching(to, at, origin)
        self.get_logger().info(f'switching the drives to {to} ({origin}' +
                               (f', at t={at:g} s)' if at is not None else ')'))
        self.progress_switch()
        return self.switching

    def _due(self, time_s: float) -> bool:
        switching = self.switching
        return switching is not None and (switching.at is None or
                                          time_s >= switching.at - TIME_TOLERANCE)

    def switch_holds(self) -> bool:
        """Before a measurement goes out (caller holds the lock): start a scheduled switch
        that is due; hold the measurement while a due switch is not done (lockstep)."""
        now = self.plant.time
        while self.switching is None and self.switch_schedule and \
                self.switch_schedule[0].due(now):
            switch = self.switch_schedule.pop(0)
            refusal = self.switch_refusal(switch.to) if switch.to != self.gate.owner else ''
            if refusal:
                self.get_logger().warn(f'scheduled switch at t={switch.at:g} s refused: '
                                       f'{refusal}; nothing changed')
            else:
                self._start_switch(switch.to, switch.at, 'the schedule')
        if self.mode != 'lockstep' or not self._due(now):
            return False
        self.progress_switch()
        if self.switching is None:  # done just now
            return False
        self.switch_held = True
        return True

    def progress_switch(self) -> None:
        """Take the switch under way one step further, as far as it can go now (caller holds
        the lock): ask the incoming node once it has answered the last measurement out;
        hand it the drives once it confirmed and that measurement is answered."""
        switching = self.switching
        if switching is None:
            return
        if not switching.requested:
            if self.last_offered_ns is not None and self.started and \
                    self.gate.heard.get(switching.to) != self.last_offered_ns:
                return  # (its answer to the last measurement out is still to come)
            if self._ask(switching, True):
                switching.requested, switching.since = True, time.monotonic()
            return
        if not switching.confirmed:
            return
        if self.mode == 'lockstep' and self.gate.waiting:
            if self.gate.owner is not None:
                return  # the owner answers the measurement out; the switch comes after it
            # nobody owns the drives (the owner left): the plant holds what it applied
            self.gate.answered_by_plant()
            self.answer_ready = True
        self._complete_switch(switching)

    def _complete_switch(self, switching: _Switching) -> None:
        left = self.gate.hand_to(switching.to)
        self.gate.expected.add(switching.to)
        if left:
            self.standby_waited.add(left)
        self.switching = None
        self.switches_done += 1
        # the first tick of the incoming law: the measurement held back, else the next one
        at = self.plant.time if self.switch_held else self.plant.time + self.period
        message = f'drives handed from {left or "nobody"} to {switching.to} at t={at:.6f} s ' \
            f'({switching.origin}; bumpless: it starts from the present state and the ' \
            'applied voltage)'
        self.get_logger().info(message)
        if left and left != switching.to:
            self._ask_quietly(left, False)
        if self.get_parameter('active_controller').value != switching.to:
            self.set_parameters([Parameter('active_controller', value=switching.to)])
        switching.done.set_result((True, message))
        if self.switch_held:
            self.switch_held = False
            self._publish_measurement()
        else:
            self._go_on()

    def _cancel_switch(self, reason: str) -> None:
        """Nothing changes: the switch under way is dropped (caller holds the lock)."""
        switching = self.switching
        if switching is None:
            return
        self.switching = None
        message = f'switch to {switching.to} refused: {reason}; nothing changed'
        self.get_logger().warn(message)
        if switching.origin == 'active_controller':  # `param get` shows what runs
            self.set_parameters([Parameter('active_controller', value=self.gate.owner or '')])
        switching.done.set_result((False, message))
        if self.switch_held:
            self.switch_held = False
            self._publish_measurement()

    def watch_switch(self) -> None:
        """A timer's check: the standby nodes still in the graph (waited for); go on with a
        switch whose incoming service was not known yet; refuse one that waited too long for
        the incoming node (nothing changes)."""
        if self.gate.expected:
            live = node_names(self.get_publishers_info_by_topic(
                self.resolve_topic_name('motor_voltage')))
            with self.lock:
                waited = self.gate.expected & live
                if waited != self.standby_waited:
                    self.standby_waited = waited
                    self._go_on()  # (one that left is no longer waited for)
        with self.lock:
            switching = self.switching
            if switching is None or switching.confirmed:
                return
            if time.monotonic() - switching.since < SWITCH_TIMEOUT:
                self.progress_switch()  # (its ~/activate discovered since)
                return
            if switching.requested:
                why = f'{switching.to} did not confirm its ~/activate'
            elif self.gate.heard.get(switching.to) == self.last_offered_ns:
                why = f'{switching.to} has no ~/activate service (not a controller node?)'
            else:
                why = (f'{switching.to} did not answer the measurement at '
                       f't={(self.last_offered_ns or 0) * 1e-9:.6f} s')
            self._cancel_switch(f'{why} within {SWITCH_TIMEOUT:g} s')

    def _client(self, node: str) -> Any:
        if node not in self._activate_clients:
            self._activate_clients[node] = self.create_client(SetBool, f'{node}/activate')
        return self._activate_clients[node]

    def _ask(self, switching: _Switching, active: bool) -> bool:
        """Call the incoming node's ~/activate; False while its service is not known yet."""
        client = self._client(switching.to)
        if not client.service_is_ready():
            return False
        future = client.call_async(SetBool.Request(data=active))
        future.add_done_callback(lambda f: self._on_activated(switching, f))
        return True

    def _ask_quietly(self, node: str, active: bool) -> None:
        client = self._client(node)
        if client.service_is_ready():
            client.call_async(SetBool.Request(data=active))

    def _on_activated(self, switching: _Switching, future: Future) -> None:
        with self.lock:
            if self.switching is not switching:
                return  # refused meanwhile (a timeout)
            response = future.result()
            if response is None or not response.success:
                self._cancel_switch(f'{switching.to} refused to take the drives: '
                                    f'{response.message if response else "no answer"}')
                return
            switching.confirmed = True
            if self.mode != 'lockstep':
                self._complete_switch(switching)
            else:
                self.progress_switch()

    # -- the service ----------------------------------------------------------------------
    async def _switch_service(self, request: SetParametersAtomically.Request,
                              response: SetParametersAtomically.Response
                              ) -> SetParametersAtomically.Response:
        fields = {p.name: parameter_value_to_python(p.value) for p in request.parameters}
        with self.lock:
            outcome = self._switch_request(fields)
        if isinstance(outcome, _Switching):
            outcome = await outcome.done
        successful, reason = outcome
        response.result = SetParametersResult(successful=successful, reason=reason)
        return response

    def _switch_request(self, fields: dict[str, Any]) -> tuple[bool, str] | _Switching:
        """Check a ~/switch_controller request and begin it (caller holds the lock)."""
        known = {'activate_controllers', 'deactivate_controllers', 'strictness',
                 'activate_asap', 'timeout', 'at'}
        unknown = sorted(set(fields) - known)
        if unknown:
            return False, f'unknown field {unknown[0]!r} (known: {", ".join(sorted(known))})'
        activate = fields.get('activate_controllers') or []
        activate = [activate] if isinstance(activate, str) else list(activate)
        deactivate = fields.get('deactivate_controllers') or []
        deactivate = [deactivate] if isinstance(deactivate, str) else list(deactivate)
        if len(activate) != 1:
            return False, ('activate_controllers: name the one controller that takes the '
                           'drives (one owns every motor; the drives are never left without '
                           f'one), got {activate}')
        to = node_name(activate[0])
        others = [node_name(n) for n in deactivate if node_name(n) != self.gate.owner]
        if others:
            return False, (f'deactivate_controllers: {others[0]} does not own the drives '
                           f'({self.gate.owner or "nobody"} does)')
        at = fields.get('at')
        if at is not None and (not isinstance(at, (int, float)) or isinstance(at, bool)):
            return False, f'at: a sim time in seconds, got {at!r}'
        if to == self.gate.owner:
            return True, f'{to} owns the drives already'
        refusal = self.switch_refusal(to)
        if refusal:
            return False, f'{refusal}; nothing changed'
        return self._start_switch(to, None if at is None else float(at),
                                  '~/switch_controller') or (True, f'{to} owns the drives')
