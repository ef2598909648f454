"""Which command the drives take (pure): the answer to the pending measurement, from one owner.

Every command carries the stamp t_j of the measurement it answers and, in ``frame_id``, the node
that sent it (robot_control.messages). The gate decides, per command:

- ``answer``: it answers the measurement sim_bridge waits on (lockstep: stamp == pending; realtime:
  newer than the last one taken and not from the future). The first source to answer owns the
  drives -- like a claimed command interface in ros2_control -- until it leaves the graph, the
  simulation is reset, or it is released.
- ``ignore`` (counted by reason): any other stamp -- a stray message, the late answer to a
  measurement from before a reset, a re-sent answer. It never steps the simulation. An
  unstamped command (stamp 0 and no ``frame_id``, as ``ros2 topic pub`` sends by default)
  answers nothing in lockstep; in realtime it counts as stamped when it arrives.
- ``refuse`` (counted, and a conflict): a command from another source while the drives are
  owned; another source answering the same stamp is the "two controllers" fault.

A source refused while another owned the drives is on *standby*: when the owner leaves, it does
not take the drives by answering (its intent is the one that was refused: a stale reference,
a wound-up state); the robot is held (lockstep waits; realtime's watchdog zeroes the volts)
until it is handed the drives explicitly (``hand_to``: sim_bridge's ``active_controller``). A
source never refused -- the owner restarted, a controller started after -- may take them.
"""

from __future__ import annotations

from dataclasses import dataclass, field

ANSWER, IGNORE, REFUSE = 'answer', 'ignore', 'refuse'


@dataclass
class Verdict:
    """What to do with one command, and why (empty reason for an answer)."""

    action: str
    reason: str = ''


@dataclass
class CommandGate:
    """Lockstep or realtime acceptance of stamped commands from one owning source."""

    lockstep: bool
    pending_ns: int | None = None  # the measurement waiting for its answer (lockstep)
    answered_ns: int | None = None  # stamp of the last command taken
    owner: str | None = None
    ignored: dict[str, int] = field(default_factory=dict)
    refused: dict[str, int] = field(default_factory=dict)
    standby: set[str] = field(default_factory=set)  # refused while another owned the drives
    assigned: str = ''  # the only source that may take the drives ('' = the first to answer)
    # controllers meant to run beside the owner (a switching scenario's, or switched out):
    # their answers are standby answers (ignored and counted), not a second controller
    expected: set[str] = field(default_factory=set)
    heard: dict[str, int] = field(default_factory=dict)  # each source's newest stamp

    def offered(self, stamp_ns: int) -> None:
        """A measurement stamped ``stamp_ns`` went out: its answer is the one awaited."""
        self.pending_ns = stamp_ns

    @property
    def waiting(self) -> bool:
        """Lockstep: a measurement is out and its answer has not been taken."""
        return self.pending_ns is not None

    def decide(self, stamp_ns: int, source: str, now_ns: int) -> Verdict:
        """The verdict on a command stamped ``stamp_ns`` from ``source`` at sim time ``now_ns``."""
        if stamp_ns == 0 and not source:
            if self.lockstep:
                return self._count(self.ignored, IGNORE, 'unstamped')
            stamp_ns = now_ns
        self.heard[source] = stamp_ns
        if source in self.expected and source != self.owner and (
                self.owner is not None or self.assigned and source != self.assigned):
            self.standby.add(source)
            return self._count(self.ignored, IGNORE, 'standby')
        if self.owner is not None and source != self.owner:
            competing = stamp_ns in (self.pending_ns, self.answered_ns)
            what = 'answers the same measurement as' if competing else 'publishes while'
            self.standby.add(source)
            return self._count(self.refused, REFUSE, f'{source or "an unnamed publisher"} '
                               f'{what} {self.owner} (which owns the drives): two controllers')
        if self.owner is None and (source in self.standby or
                                   self.assigned and source != self.assigned):
            why = (f'the drives are assigned to {self.assigned}' if self.assigned else
                   'it was refused while another controller owned the drives')
            return self._count(self.refused, REFUSE, f'{source or "an unnamed publisher"} is '
                               f'on standby ({why}): hand it the drives with the parameter '
                               'active_controller')
        if self.lockstep:
            if stamp_ns == self.pending_ns:
                return self._take(stamp_ns, source)
            if stamp_ns == self.answered_ns:
                return self._count(self.ignored, IGNORE, 'repeated answer')
            return self._count(self.ignored, IGNORE, 'stamp answers no pending measurement')
        if stamp_ns > now_ns:
            return self._count(self.ignored, IGNORE, 'stamp in the future')
        if self.answered_ns is not None and stamp_ns <= self.answered_ns:
            return self._count(self.ignored, IGNORE, 'not newer than the last command')
        return self._take(stamp_ns, source)

    def answered_by_plant(self) -> None:
        """The pending measurement was answered by the plant itself (zero volts at a hand-over)."""
        self.answered_ns, self.pending_ns = self.pending_ns, None

    def _take(self, stamp_ns: int, source: str) -> Verdict:
        self.owner = source
        self.answered_ns = stamp_ns
        self.pending_ns = None
        return Verdict(ANSWER)

    @staticmethod
    def _count(counts: dict[str, int], action: str, reason: str) -> Verdict:
        key = reason.split(' (')[0] if action == REFUSE else reason
        counts[key] = counts.get(key, 0) + 1
        return Verdict(action, reason)

    def hand_to(self, source: str) -> str | None:
        """Give the drives to ``source`` ('' = to the first source that answers, standby
        ones excepted) from the next command on; returns who had them."""
        owner, self.owner = self.owner, None
        self.assigned = source
        self.standby.discard(source)
        if owner is not None and owner != source:
            self.standby.add(owner)  # switched out: back only by another hand-over
            self.expected.add(owner)  # (its answers are standby answers from now on)
        return owner

    def release(self) -> str | None:
        """The owner left: the next source to answer takes the drives. Returns who left."""
        owner, self.owner = self.owner, None
        return owner

    def reset(self) -> None:
        """A simulation reset: no owner, nothing answered, nothing pending (the standby stay
        on standby: a reset does not choose between controllers)."""
        self.pending_ns = self.answered_ns = self.owner = None

    @property
    def ignored_count(self) -> int:
        """Commands ignored, every reason."""
        return sum(self.ignored.values())

    @property
    def refused_count(self) -> int:
        """Commands refused from a second source."""
        return sum(self.refused.values())
