"""What the robot meets: a wall of known stiffness/damping and load torques on the joints.

MuJoCo's soft contacts set their static stiffness through the constraint-space inertia
(R = (1 - d)/d * A_hat), so a wall "of stiffness k_e" cannot be stated exactly with them. The
wall here is a one-sided spring-damper F_n = max(0, k_e delta + b_e delta_dot) on the tool site,
applied as an external force on the tool body, so MuJoCo's own F/T sensor measures it.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class Wall:
    """The plane x = position; the robot lives at x < position; normal -x points at it."""

    position: float
    stiffness: float
    damping: float

    def force_on_tool(self, point: np.ndarray, velocity: np.ndarray) -> np.ndarray:
        """World-frame force the wall exerts on the tool at ``point`` moving at ``velocity``."""
        penetration = point[0] - self.position
        if penetration <= 0.0:
            return np.zeros(3)
        normal_force = self.stiffness * penetration + self.damping * velocity[0]
        return np.array([-max(normal_force, 0.0), 0.0, 0.0])

    def steady_force(self, penetration: float) -> float:
        """Contact model at rest: |F| = k_e * penetration (what the F/T sensor should read)."""
        return self.stiffness * max(penetration, 0.0)


@dataclass(frozen=True)
class LoadTorque:
    """Constant load torques tau_l on the joints from ``start_time`` on (eq 12's tau_l)."""

    torques: np.ndarray
    start_time: float = 0.0
    _opposing: np.ndarray = field(init=False, repr=False, compare=False)
    _zero: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, '_opposing', -np.asarray(self.torques, dtype=float))
        object.__setattr__(self, '_zero', np.zeros_like(self._opposing))

    def opposing(self, time: float) -> np.ndarray:
        """The generalised force the load applies to the joints: -tau_l from the step on."""
        if time + 1e-12 < self.start_time:
            return self._zero
        return self._opposing
