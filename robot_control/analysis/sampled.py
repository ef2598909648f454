"""Digital implementation: the loops as sampled at the control period (ZOH).

Exact zero-order-hold discretisation, discrete pole placement (s-plane poles mapped by
z = exp(s dt)) with its reference gain, the discrete prediction observer, the closed-loop
matrix of the digital PID as it really runs (forward-Euler integral, filtered count-difference
derivative) and the spectral-radius stability test of a discrete loop.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import math

import numpy as np
from numpy.typing import ArrayLike
import scipy.linalg

from robot_control.analysis.linear import _as_matrix, observer_gain, place_poles

__all__ = [
    'DiscreteObserver',
    'discrete_reference_gain',
    'place_poles_discrete',
    'sampled_pid_loop',
    'spectral_radius',
    'zoh_discretize',
]


_ZOH_CACHE: dict[tuple[bytes, bytes, tuple[int, int], float], tuple[np.ndarray, np.ndarray]] = {}


def zoh_discretize(A: ArrayLike, B: ArrayLike, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """(A_d, B_d) of x_{k+1} = A_d x_k + B_d u_k for u held over dt (exact, via expm).

    Kept per (A, B, dt): a gain check discretises the same plant every time (expm costs
    ~3 ms, most of a parameter set's answer); the arrays returned are read-only."""
    A_ = _as_matrix(A, 'A')
    B_ = _as_matrix(B, 'B')
    key = (A_.tobytes(), B_.tobytes(), (A_.shape[0], B_.shape[1]), float(dt))
    cached = _ZOH_CACHE.get(key)
    if cached is not None:
        return cached
    n, m = A_.shape[0], B_.shape[1]
    block = np.zeros((n + m, n + m))
    block[:n, :n] = A_
    block[:n, n:] = B_
    exp = scipy.linalg.expm(block * dt)
    A_d, B_d = exp[:n, :n].copy(), exp[:n, n:].copy()
    A_d.flags.writeable = B_d.flags.writeable = False
    if len(_ZOH_CACHE) > 256:  # bounded: a sweep over plants
        _ZOH_CACHE.clear()
    _ZOH_CACHE[key] = (A_d, B_d)
    return A_d, B_d


def place_poles_discrete(A: ArrayLike, B: ArrayLike, poles: ArrayLike, dt: float
                         ) -> np.ndarray:
    """K such that eig(A_d - B_d K) = exp(poles dt): the sampled loop has the s-plane poles."""
    A_d, B_d = zoh_discretize(A, B, dt)
    return place_poles(A_d, B_d, np.exp(np.asarray(poles) * dt))


def discrete_reference_gain(A: ArrayLike, B: ArrayLike, C: ArrayLike, K: ArrayLike, dt: float
                            ) -> float:
    """N = 1 / (C (I - A_d + B_d K)^-1 B_d): unit DC gain of the sampled loop."""
    A_d, B_d = zoh_discretize(A, B, dt)
    C_ = _as_matrix(C, 'C')
    K_ = np.atleast_2d(np.asarray(K, dtype=float))
    dc = C_ @ np.linalg.solve(np.eye(A_d.shape[0]) - A_d + B_d @ K_, B_d)
    return float(1.0 / dc[0, 0])


@dataclass
class DiscreteObserver:
    """Prediction observer x_hat_{k+1} = A_d x_hat_k + B_d u_k + L_d (y_k - C x_hat_k).

    L_d places eig(A_d - L_d C) at exp(poles dt), so the estimation error decays exactly as
    eig(A - l C) would in continuous time, sampled (and the separation principle is exact for
    the sampled loop).
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    poles: np.ndarray
    dt: float
    x_hat: np.ndarray = field(init=False)

    def __post_init__(self) -> None:
        """Discretise and compute L_d."""
        self.A_d, self.B_d = zoh_discretize(self.A, self.B, self.dt)
        self.C = _as_matrix(self.C, 'C')
        self.L_d = observer_gain(self.A_d, self.C, np.exp(np.asarray(self.poles) * self.dt))
        self.x_hat = np.zeros(self.A_d.shape[0])

    def reset(self, x0: ArrayLike | None = None) -> None:
        """Set the estimate (zero when omitted)."""
        n = self.A_d.shape[0]
        self.x_hat = np.zeros(n) if x0 is None else np.asarray(x0, dtype=float).reshape(n)

    def update(self, u: ArrayLike, y: ArrayLike) -> np.ndarray:
        """Predict the next estimate from this tick's input and measurement."""
        u_ = np.atleast_1d(np.asarray(u, dtype=float))
        y_ = np.atleast_1d(np.asarray(y, dtype=float))
        self.x_hat = self.A_d @ self.x_hat + self.B_d @ u_ + self.L_d @ (y_ - self.C @ self.x_hat)
        return self.x_hat.copy()


def sampled_pid_loop(A: ArrayLike, B: ArrayLike, position_row: int, k_p: float, k_d: float,
                     k_i: float, dt: float, cutoff_hz: float = 0.0) -> np.ndarray:
    """Phi of the digital PID loop x_k+1 = Phi x_k around the plant (A, B), as it really runs.

    State: the plant's x, then I (forward-Euler integral of k_i e), y_prev (the last measured
    position) and D_prev (the filtered derivative). The plant is held (ZOH) over dt; the
    derivative of the measurement y = x[position_row] is the count difference (y - y_prev)/dt,
    low-passed with cutoff_hz (0 = none); u = -k_p y + I + k_d D. For k_i = 0 the integrator,
    a constant outside the loop, is left out.
    """
    A_d, B_d = zoh_discretize(A, B, dt)
    n = A_d.shape[0]
    alpha = 1.0 - math.exp(-2 * math.pi * cutoff_hz * dt) if cutoff_hz > 0 else 1.0
    size = n + 3
    position = np.zeros(size)
    position[position_row] = 1.0
    derivative = -alpha / dt * position
    derivative[n + 1] = alpha / dt
    derivative[n + 2] = 1.0 - alpha
    law = -k_p * position + k_d * derivative
    law[n] += 1.0
    phi = np.zeros((size, size))
    phi[:n, :n] = A_d
    phi[:n, :] += B_d[:, :1] @ law[None, :]
    phi[n, :] = -dt * k_i * position
    phi[n, n] += 1.0
    phi[n + 1, position_row] = 1.0
    phi[n + 2, :] = derivative
    if k_i == 0.0:
        keep = [i for i in range(size) if i != n]
        phi = phi[np.ix_(keep, keep)]
    return phi


def spectral_radius(phi: ArrayLike) -> float:
    """max |eig|: a discrete loop is stable iff this is below 1."""
    return float(np.abs(np.linalg.eigvals(np.asarray(phi, dtype=float))).max())
