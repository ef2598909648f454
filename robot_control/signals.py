"""What flows between plant and controller: measurements and reference samples (pure data)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np


def basic_index(index: Any) -> slice | np.ndarray:
    """A slice for consecutive ascending indices, else the index array: basic indexing is
    several times cheaper than an index array on these short vectors (a slice reads a view:
    copy what must outlive the array it reads).

    >>> basic_index([2, 3, 4]), basic_index([1, 0])
    (slice(2, 5, None), array([1, 0]))
    """
    index = np.asarray(index, dtype=int)
    if index.size and np.array_equal(index, np.arange(index[0], index[0] + index.size)):
        return slice(int(index[0]), int(index[0]) + index.size)
    return index


@dataclass(slots=True)
class Measurement:
    """One sample of everything the hardware reports, at sim time ``time``.

    ``position``/``velocity``/``effort`` follow ``names`` (motor encoders, then link encoders);
    effort is the joint torque r K_m i from the measured current (0 on link encoders).
    ``wrench`` = (force, torque) the robot exerts on the environment (F_e of eq 103), in the
    F/T sensor frame, from the last physics step; None without a sensor. ``voltage`` = what the
    drives really applied over [t_k-1, t_k) (period average, per motor): the command unless
    an e-stop, the watchdog, a rejected command or the current limit overrode it.

    ``known_finite``: set by a source that guarantees every value finite -- the simulated
    plant while MuJoCo's own per-step state checks pass -- so that a controller need not
    check them again; False (check them) for every other measurement, a copy
    (``dataclasses.replace``) included.
    """

    time: float
    names: tuple[str, ...]
    position: np.ndarray
    velocity: np.ndarray
    effort: np.ndarray
    current: np.ndarray
    voltage: np.ndarray
    wrench: np.ndarray | None
    known_finite: bool = field(default=False, init=False, compare=False)

    def select(self, names: tuple[str, ...]) -> tuple[np.ndarray, np.ndarray]:
        """Positions and velocities of the named channels, in that order."""
        index = [self.names.index(n) for n in names]
        return self.position[index], self.velocity[index]


@dataclass(slots=True)
class ReferenceSample:
    """Desired joint positions, velocities and accelerations at one instant (made every
    tick, so not frozen: a frozen dataclass costs three times as much to make; never modify
    one, a signal may hand out the same sample again)."""

    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray

    @classmethod
    def of(cls, trajectory: Any, time: float) -> ReferenceSample:
        """A trajectory's (q, q', q'') at ``time`` (robot_control.trajectories.Trajectory: a
        JointTrajectory on a controller's ~/reference, or a plan in the embedded runner)."""
        q, qd, qdd = trajectory.sample(time)
        return cls(np.atleast_1d(q), np.atleast_1d(qd), np.atleast_1d(qdd))
