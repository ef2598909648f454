"""Lockstep at the pace of the slowest recorder: how far the graph may run ahead of them.

A lockstep graph runs as fast as the controller answers (2000+ ticks/s here), faster than a
recorder in Python can write: its DDS queue grows, and a ``kill -9`` loses that backlog on
top of the chunk being filled. Each recorder reports the stamp of the newest measurement it
has taken (``TOPIC_RECORDER_PROGRESS``); sim_bridge holds its next step while one has taken
none from the last ``lag`` of sim time, so a recorder's backlog stays within that. A recorder
counts from its first report on; one that leaves the graph is forgotten.
"""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass
class RecorderPace:
    """The recorders' progress (newest measurement stamp taken, by node) against ``lag_ns``
    (0: never hold)."""

    lag_ns: int
    progress: dict[str, int] = field(default_factory=dict)

    def report(self, recorder: str, stamp_ns: int) -> None:
        """``recorder`` has taken the measurement stamped ``stamp_ns`` (and all before it)."""
        self.progress[recorder] = stamp_ns

    def keep_only(self, recorders: set[str]) -> None:
        """Forget the recorders that left the graph."""
        for gone in set(self.progress) - recorders:
            del self.progress[gone]

    def forget(self) -> None:
        """Forget every recorder (one lost its liveliness: the live ones report again)."""
        self.progress.clear()

    def holding(self, now_ns: int) -> str | None:
        """The recorder that the step after the measurement stamped ``now_ns`` waits for
        (its newest measurement is older than ``now_ns - lag_ns``), or None."""
        if self.lag_ns <= 0:
            return None
        oldest = now_ns - self.lag_ns
        return next((recorder for recorder, stamp in self.progress.items() if stamp < oldest),
                    None)
