"""One tick's messages gathered by stamp (pure): a controller answers only a complete tick.

sim_bridge publishes, for the measurement at t_k, ``joint_states``, ``applied_voltage`` (and
``wrench`` on robots with an F/T sensor), all stamped t_k. DDS keeps no order across topics, so
the controller collects the parts by stamp and answers when the set is complete -- the same
inputs in whatever order they arrive, hence the same command as the embedded runner.
"""

from __future__ import annotations

from typing import Any


class TickAssembler:
    """Collects ``parts`` by stamp; ``add`` returns the complete set of a stamp once.

    A part seen again for the same stamp is the plant's re-offer when its bytes are the same
    (ignored), else a second publisher's: the tick is *contested* (``contested`` says so for
    the tick ``add`` just completed, and counts them), the first message kept -- a stray can
    neither replace a measurement nor pass for one unnoticed."""

    def __init__(self, parts: tuple[str, ...]) -> None:
        self.parts = parts
        self._ticks: dict[int, dict[str, Any]] = {}
        self._raw: dict[int, dict[str, bytes | None]] = {}
        self._contested: set[int] = set()
        self.dropped = 0  # incomplete ticks overtaken by a newer complete one
        self.contested_ticks = 0  # ticks a part of which came twice, different
        self.contested = False  # the tick the last ``add`` completed was contested

    def add(self, part: str, stamp_ns: int, message: Any, raw: bytes | None = None
            ) -> dict[str, Any] | None:
        """File ``message`` (its bytes ``raw``) under ``stamp_ns``; the tick's parts when
        this completes it."""
        tick = self._ticks.setdefault(stamp_ns, {})
        raws = self._raw.setdefault(stamp_ns, {})
        if part in tick:
            if raw is None or raws[part] != raw:
                self._contested.add(stamp_ns)
            return None
        tick[part] = message
        raws[part] = raw
        if len(tick) < len(self.parts):
            if len(self._ticks) > 64:  # a part that never comes: keep memory bounded
                self._forget(min(self._ticks))
                self.dropped += 1
            return None
        self.contested = stamp_ns in self._contested
        self.contested_ticks += self.contested
        self._forget(stamp_ns)
        older = [s for s in self._ticks if s < stamp_ns]
        for s in older:
            self._forget(s)
        self.dropped += len(older)
        return tick

    def _forget(self, stamp_ns: int) -> None:
        del self._ticks[stamp_ns]
        del self._raw[stamp_ns]
        self._contested.discard(stamp_ns)

    def waiting(self, part: str) -> bool:
        """Some tick holds ``part`` but not yet all the others."""
        return any(part in tick for tick in self._ticks.values())

    def clear(self) -> None:
        """Forget every partial tick (after a reset of the simulation)."""
        self._ticks.clear()
        self._raw.clear()
        self._contested.clear()
