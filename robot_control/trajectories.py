"""Joint-space references: polynomial time scaling, trapezoidal profiles, test signals (§4).

Polynomial coefficients solve the boundary-condition linear system (4×4 for a cubic, 6×6 for a
quintic; errata 12: a linear system, not a linear program). Coefficients are stored lowest
power first in the local time τ = t − t0 of a segment, one column per joint. Every ``sample``
returns ``(q, qd, qdd)``: arrays of shape (n,) for a scalar t, (m, n) for m times.

Pure numpy; no ROS.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Any, Callable, Union

import numpy as np
from numpy.typing import ArrayLike

from robot_control.errors import CommandError, ConfigError, GainError

__all__ = [
    'PolynomialSegment',
    'Trajectory',
    'TrajectoryError',
    'TrapezoidalSegment',
    'boundary_matrix',
    'cubic_coefficients',
    'polynomial_eval',
    'quintic_coefficients',
    'ramp_reference',
    'reference_signal',
    'sine_reference',
    'step_reference',
    'trapezoidal_min_time',
    'trapezoidal_segment',
]

Samples = tuple[np.ndarray, np.ndarray, np.ndarray]
Value = Union[float, np.ndarray]
SignalSample = tuple[Value, Value, Value]


class TrajectoryError(CommandError):
    """A trajectory cannot be built from the given limits, times or waypoints."""


# --------------------------------------------------------------------------------------------
# Polynomial time scaling
# --------------------------------------------------------------------------------------------

def boundary_matrix(T: float, order: int) -> np.ndarray:
    """Rows mapping coefficients c_0..c_order to [q(0), q̇(0), (q̈(0),) q(T), q̇(T), (q̈(T))].

    order 3 gives the 4×4 cubic system, order 5 the 6×6 quintic one.
    """
    if order not in (3, 5):
        raise TrajectoryError(f'order={order} must be 3 (cubic) or 5 (quintic)')
    if not (math.isfinite(T) and T > 0):
        raise TrajectoryError(f'T={T:g} must be a positive duration')
    n_derivs = (order + 1) // 2
    k = np.arange(order + 1)
    rows = []
    for tau in (0.0, T):
        for d in range(n_derivs):
            falling = np.array([math.prod(range(i - d + 1, i + 1)) for i in k], dtype=float)
            power = np.where(k >= d, k - d, 0)
            rows.append(np.where(k >= d, falling * tau ** power, 0.0))
    return np.array(rows)


def _solve_boundary(T: float, order: int, values: list[ArrayLike]) -> np.ndarray:
    """Solve boundary_matrix(T, order) c = b for one column of b per joint."""
    arrays = np.broadcast_arrays(*[np.asarray(v, dtype=float) for v in values])
    scalar = arrays[0].ndim == 0
    rhs = np.array([np.atleast_1d(a) for a in arrays])
    if not np.all(np.isfinite(rhs)):
        raise TrajectoryError(f'boundary conditions must be finite, got {rhs.tolist()}')
    coeffs = np.linalg.solve(boundary_matrix(T, order), rhs)
    return coeffs[:, 0] if scalar else coeffs


def cubic_coefficients(q0: ArrayLike, qf: ArrayLike, T: float, v0: ArrayLike = 0.0,
                       vf: ArrayLike = 0.0) -> np.ndarray:
    """Cubic c_0..c_3 (lowest first) meeting q, q̇ at τ=0 and τ=T (4×4 linear system).

    With v0 = vf = 0: q = q0 + Δ(3τ² − 2τ³) in τ = t/T.
    """
    return _solve_boundary(T, 3, [q0, v0, qf, vf])


def quintic_coefficients(q0: ArrayLike, qf: ArrayLike, T: float, v0: ArrayLike = 0.0,
                         vf: ArrayLike = 0.0, a0: ArrayLike = 0.0,
                         af: ArrayLike = 0.0) -> np.ndarray:
    """Quintic c_0..c_5 (lowest first) meeting q, q̇, q̈ at τ=0 and τ=T (6×6 linear system).

    With zero end velocities and accelerations: q = q0 + Δ(10τ³ − 15τ⁴ + 6τ⁵) in τ = t/T.
    """
    return _solve_boundary(T, 5, [q0, v0, a0, qf, vf, af])


def smoothstep(s: float) -> tuple[float, float, float]:
    """Quintic 10s^3 - 15s^4 + 6s^5 and its first two derivatives, s clamped to [0, 1]."""
    s = min(max(s, 0.0), 1.0)
    return (10 * s**3 - 15 * s**4 + 6 * s**5, 30 * s**2 - 60 * s**3 + 30 * s**4,
            60 * s - 180 * s**2 + 120 * s**3)


def quintic_velocity_shape(s: float) -> tuple[float, float, float]:
    """s - 6s^3 + 8s^4 - 3s^5 and its derivatives: 0 at both ends but its slope 1 at s = 0."""
    return (s - 6 * s**3 + 8 * s**4 - 3 * s**5, 1 - 18 * s**2 + 32 * s**3 - 15 * s**4,
            -36 * s + 96 * s**2 - 60 * s**3)


def quintic_acceleration_shape(s: float) -> tuple[float, float, float]:
    """(s^2 - 3s^3 + 3s^4 - s^5) / 2 and its derivatives: only its curvature is 1, at s = 0."""
    return (0.5 * (s**2 - 3 * s**3 + 3 * s**4 - s**5),
            0.5 * (2 * s - 9 * s**2 + 12 * s**3 - 5 * s**4),
            0.5 * (2 - 18 * s + 36 * s**2 - 20 * s**3))


def polynomial_eval(coeffs: ArrayLike, tau: ArrayLike) -> Samples:
    """(q, q̇, q̈) of lowest-first coefficients (rows = powers, columns = joints) at tau."""
    c = np.asarray(coeffs, dtype=float)
    c2 = c.reshape(c.shape[0], -1)
    t = np.atleast_1d(np.asarray(tau, dtype=float))
    k = np.arange(c2.shape[0])
    powers = t[:, None] ** k[None, :]
    q = powers @ c2
    qd = powers[:, :-1] @ (k[1:, None] * c2[1:]) if k.size > 1 else np.zeros_like(q)
    qdd = (powers[:, :-2] @ ((k[2:] * (k[2:] - 1))[:, None] * c2[2:]) if k.size > 2
           else np.zeros_like(q))
    return q, qd, qdd


@dataclass(frozen=True)
class PolynomialSegment:
    """q(t) = Σ c_k (t − t0)^k on [t0, t1]; ``coeffs`` has shape (order+1, n)."""

    t0: float
    t1: float
    coeffs: np.ndarray

    @property
    def n_joints(self) -> int:
        """Number of joints (columns of coeffs)."""
        return int(self.coeffs.shape[1])

    def sample(self, t: ArrayLike) -> Samples:
        """(q, q̇, q̈), shape (m, n), at the times t (not clamped to the segment)."""
        return polynomial_eval(self.coeffs, np.atleast_1d(np.asarray(t, dtype=float)) - self.t0)


# --------------------------------------------------------------------------------------------
# Trapezoidal velocity (LSPB)
# --------------------------------------------------------------------------------------------

def _positive_limits(name: str, value: ArrayLike, n: int) -> np.ndarray:
    """Broadcast a per-joint limit to shape (n,); TrajectoryError unless finite and positive."""
    v = np.broadcast_to(np.asarray(value, dtype=float), (n,)).copy()
    for j, x in enumerate(v):
        if not (math.isfinite(x) and x > 0):
            raise TrajectoryError(f'{name}={x:g} (joint {j}) must be finite and positive')
    return v


def trapezoidal_min_time(distance: ArrayLike, v_max: ArrayLike, a_max: ArrayLike) -> np.ndarray:
    """Shortest LSPB duration per joint: |h|/v + v/a, or 2√(|h|/a) when v_max is not reached."""
    h = np.abs(np.atleast_1d(np.asarray(distance, dtype=float)))
    v = _positive_limits('v_max', v_max, h.size)
    a = _positive_limits('a_max', a_max, h.size)
    return np.where(h >= v * v / a, h / v + v / a, 2.0 * np.sqrt(h / a))


@dataclass(frozen=True)
class TrapezoidalSegment:
    """Linear segment with parabolic blends from q0 to qf over [t0, t1], per joint.

    Each joint accelerates at ``a`` for ``t_blend``, cruises at ``v`` and decelerates at ``a``;
    a joint whose blend lasts half the segment (``triangular``) never cruises.
    """

    t0: float
    t1: float
    q0: np.ndarray
    qf: np.ndarray
    v: np.ndarray
    a: np.ndarray

    @property
    def n_joints(self) -> int:
        """Number of joints."""
        return int(self.q0.size)

    @property
    def t_blend(self) -> np.ndarray:
        """Acceleration time per joint, v/a."""
        return self.v / self.a

    @property
    def triangular(self) -> np.ndarray:
        """True for joints with no cruise phase (blend time = half the duration)."""
        return np.isclose(2.0 * self.t_blend, self.t1 - self.t0, rtol=1e-9, atol=1e-12)

    def sample(self, t: ArrayLike) -> Samples:
        """(q, q̇, q̈), shape (m, n), at the times t (clamped to the segment)."""
        T = self.t1 - self.t0
        tau = np.clip(np.atleast_1d(np.asarray(t, dtype=float)) - self.t0, 0.0, T)[:, None]
        sign = np.sign(self.qf - self.q0)
        a, v, tb = self.a, self.v, self.t_blend
        rest = T - tau
        accel, decel = tau < tb, tau > T - tb
        q = np.where(accel, self.q0 + sign * 0.5 * a * tau ** 2,
                     np.where(decel, self.qf - sign * 0.5 * a * rest ** 2,
                              self.q0 + sign * (v * tau - 0.5 * v * tb)))
        qd = sign * np.where(accel, a * tau, np.where(decel, a * rest, v))
        qdd = sign * np.where(accel, a, np.where(decel, -a, 0.0))
        return q, qd, qdd


def trapezoidal_segment(q0: ArrayLike, qf: ArrayLike, v_max: ArrayLike, a_max: ArrayLike,
                        t0: float = 0.0, duration: float | None = None) -> TrapezoidalSegment:
    """LSPB from q0 to qf respecting |q̇| ≤ v_max and |q̈| ≤ a_max, all joints ending together.

    The duration is the slowest joint's minimum time (or ``duration``, which must not be
    shorter). Each joint keeps its a_max and cruises at v = (aT − √(a²T² − 4a|h|))/2 ≤ v_max,
    the root of |h| = v(T − v/a); v = √(a|h|) (triangular) when v_max is not reached.
    """
    q0_ = np.atleast_1d(np.asarray(q0, dtype=float))
    qf_ = np.atleast_1d(np.asarray(qf, dtype=float))
    if q0_.shape != qf_.shape or q0_.ndim != 1:
        raise TrajectoryError(f'q0 {q0_.shape} and qf {qf_.shape} must be equal-length vectors')
    if not (np.all(np.isfinite(q0_)) and np.all(np.isfinite(qf_))):
        raise TrajectoryError('q0 and qf must be finite')
    n = q0_.size
    v_lim = _positive_limits('v_max', v_max, n)
    a = _positive_limits('a_max', a_max, n)
    h = np.abs(qf_ - q0_)
    t_min = trapezoidal_min_time(h, v_lim, a)
    T = float(np.max(t_min)) if duration is None else float(duration)
    if duration is not None:
        slow = int(np.argmax(t_min))
        if not (math.isfinite(T) and T >= t_min[slow] * (1.0 - 1e-12)):
            raise TrajectoryError(
                f'duration={T:g} is shorter than the minimum {t_min[slow]:g} for joint {slow} '
                f'(|dq|={h[slow]:g}, v_max={v_lim[slow]:g}, a_max={a[slow]:g})')
    if T == 0.0:
        return TrapezoidalSegment(t0, t0, q0_, qf_, np.zeros(n), a)
    disc = a * a * T * T - 4.0 * a * h
    disc[disc <= 1e-12 * (a * T) ** 2] = 0.0            # triangular up to rounding
    v = np.minimum(0.5 * (a * T - np.sqrt(disc)), v_lim)
    return TrapezoidalSegment(float(t0), float(t0) + T, q0_, qf_, v, a)


# --------------------------------------------------------------------------------------------
# Multi-segment trajectories
# --------------------------------------------------------------------------------------------

Segment = Union[PolynomialSegment, TrapezoidalSegment]


def _waypoints(name: str, values: ArrayLike | None, shape: tuple[int, int]) -> np.ndarray:
    """Waypoint data as (k, n) floats, zeros when omitted; TrajectoryError on a bad shape."""
    if values is None:
        return np.zeros(shape)
    w = np.asarray(values, dtype=float)
    if w.ndim == 1 and shape[1] == 1:
        w = w[:, None]
    if w.shape != shape or not np.all(np.isfinite(w)):
        raise TrajectoryError(f'{name} must be finite with shape {shape}, got {w.shape}')
    return w


@dataclass(frozen=True)
class Trajectory:
    """Contiguous segments; holds the first waypoint before the start, the last after the end."""

    segments: tuple[Segment, ...]

    def __post_init__(self) -> None:
        """Check that the segments are contiguous and drive the same joints."""
        if not self.segments:
            raise TrajectoryError('a trajectory needs at least one segment')
        n = self.segments[0].n_joints
        for i, (a, b) in enumerate(zip(self.segments, self.segments[1:])):
            if not math.isclose(a.t1, b.t0, rel_tol=1e-12, abs_tol=1e-12):
                raise TrajectoryError(f'segment {i} ends at t={a.t1:g} but segment {i + 1} '
                                      f'starts at t={b.t0:g}')
        for i, s in enumerate(self.segments):
            if s.n_joints != n:
                raise TrajectoryError(f'segment {i} has {s.n_joints} joints, segment 0 has {n}')
        # the segments' start times, searched on every sample (a plan has hundreds)
        object.__setattr__(self, '_starts', np.array([s.t0 for s in self.segments]))

    @classmethod
    def polynomial(cls, times: ArrayLike, positions: ArrayLike,
                   velocities: ArrayLike | None = None, accelerations: ArrayLike | None = None,
                   order: int = 5) -> Trajectory:
        """Cubic (order 3) or quintic (order 5) segments through (k, n) waypoints at k times.

        Waypoint velocities and accelerations default to zero (stop at every waypoint);
        accelerations are ignored by cubics.
        """
        t = np.asarray(times, dtype=float).ravel()
        p = np.asarray(positions, dtype=float)
        p = p[:, None] if p.ndim == 1 else p
        if t.size < 2 or p.ndim != 2 or p.shape[0] != t.size:
            raise TrajectoryError(f'need k>=2 times and (k, n) positions, got {t.size} times '
                                  f'and positions of shape {p.shape}')
        if not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
            raise TrajectoryError(f'times must be finite and strictly increasing, got {t}')
        p = _waypoints('positions', p, p.shape)
        v = _waypoints('velocities', velocities, p.shape)
        acc = _waypoints('accelerations', accelerations, p.shape)
        segments = []
        for i in range(t.size - 1):
            T = t[i + 1] - t[i]
            if order == 3:
                c = cubic_coefficients(p[i], p[i + 1], T, v[i], v[i + 1])
            elif order == 5:
                c = quintic_coefficients(p[i], p[i + 1], T, v[i], v[i + 1], acc[i], acc[i + 1])
            else:
                raise TrajectoryError(f'order={order} must be 3 (cubic) or 5 (quintic)')
            segments.append(PolynomialSegment(float(t[i]), float(t[i + 1]), c))
        return cls(tuple(segments))

    @classmethod
    def trapezoidal(cls, positions: ArrayLike, v_max: ArrayLike, a_max: ArrayLike,
                    t0: float = 0.0, times: ArrayLike | None = None) -> Trajectory:
        """LSPB segments through (k, n) waypoints, minimum time each from t0.

        With ``times`` (k values) each segment lasts exactly its interval (TrajectoryError when
        shorter than its minimum time) and t0 is ignored.
        """
        p = np.asarray(positions, dtype=float)
        p = p[:, None] if p.ndim == 1 else p
        if p.ndim != 2 or p.shape[0] < 2:
            raise TrajectoryError(f'need (k, n) positions with k>=2, got shape {p.shape}')
        if times is not None:
            t = np.asarray(times, dtype=float).ravel()
            if t.size != p.shape[0] or np.any(np.diff(t) <= 0):
                raise TrajectoryError(f'times must be {p.shape[0]} strictly increasing values')
            t0 = float(t[0])
        segments = []
        start = float(t0)
        for i in range(p.shape[0] - 1):
            duration = None if times is None else float(t[i + 1] - t[i])
            seg = trapezoidal_segment(p[i], p[i + 1], v_max, a_max, start, duration)
            segments.append(seg)
            start = seg.t1
        return cls(tuple(segments))

    @property
    def t_start(self) -> float:
        """Start time of the first segment."""
        return self.segments[0].t0

    @property
    def t_end(self) -> float:
        """End time of the last segment."""
        return self.segments[-1].t1

    @property
    def n_joints(self) -> int:
        """Number of joints."""
        return self.segments[0].n_joints

    def sample(self, t: ArrayLike) -> Samples:
        """(q, q̇, q̈) at t: shape (n,) for a scalar t, (m, n) for m times."""
        t_arr = np.asarray(t, dtype=float)
        ts = np.atleast_1d(t_arr).ravel()
        m, n = ts.size, self.n_joints
        q, qd, qdd = np.zeros((m, n)), np.zeros((m, n)), np.zeros((m, n))
        starts: np.ndarray = getattr(self, '_starts')
        index = np.clip(np.searchsorted(starts, ts, side='right') - 1, 0, len(self.segments) - 1)
        for i in np.unique(index).tolist():  # only the segments some time falls in
            mask = index == i
            q[mask], qd[mask], qdd[mask] = self.segments[i].sample(ts[mask])
        for mask, seg, edge in ((ts < self.t_start, self.segments[0], self.t_start),
                                (ts > self.t_end, self.segments[-1], self.t_end)):
            if np.any(mask):
                q[mask] = seg.sample(edge)[0][0]
                qd[mask] = 0.0
                qdd[mask] = 0.0
        if t_arr.ndim == 0:
            return q[0], qd[0], qdd[0]
        return q, qd, qdd


# --------------------------------------------------------------------------------------------
# Built-in test signals
# --------------------------------------------------------------------------------------------

def _out(x: np.ndarray, scalar: bool) -> Value:
    """A float for a scalar time and scalar parameters, the array otherwise."""
    return float(x) if scalar and np.ndim(x) == 0 else x


def step_reference(t: ArrayLike, amplitude: Value = 1.0, time: Value = 0.0,
                   offset: Value = 0.0) -> SignalSample:
    """q_d = offset + amplitude·[t ≥ time]; q̇_d = q̈_d = 0 (the jump's impulse is dropped)."""
    ta = np.asarray(t, dtype=float)
    q = offset + amplitude * (ta >= time)
    zero = np.zeros_like(ta)
    return _out(q, ta.ndim == 0), _out(zero, ta.ndim == 0), _out(zero, ta.ndim == 0)


def ramp_reference(t: ArrayLike, slope: Value = 1.0, start: Value = 0.0,
                   offset: Value = 0.0) -> SignalSample:
    """q_d = offset + slope·max(t − start, 0); q̇_d = slope after the start; q̈_d = 0."""
    ta = np.asarray(t, dtype=float)
    on = ta >= start
    q = offset + slope * np.where(on, ta - start, 0.0)
    qd = np.where(on, slope, 0.0)
    zero = np.zeros_like(ta)
    return _out(q, ta.ndim == 0), _out(qd, ta.ndim == 0), _out(zero, ta.ndim == 0)


def sine_reference(t: ArrayLike, amplitude: Value = 1.0, frequency: Value = 1.0,
                   phase: Value = 0.0, offset: Value = 0.0) -> SignalSample:
    """q_d = offset + A sin(ωt + φ) with ω in rad/s, and its two derivatives."""
    ta = np.asarray(t, dtype=float)
    arg = frequency * ta + phase
    q = offset + amplitude * np.sin(arg)
    qd = amplitude * frequency * np.cos(arg)
    qdd = -amplitude * frequency ** 2 * np.sin(arg)
    return _out(q, ta.ndim == 0), _out(qd, ta.ndim == 0), _out(qdd, ta.ndim == 0)


_SIGNALS: dict[str, Callable[..., SignalSample]] = {
    'step': step_reference,
    'ramp': ramp_reference,
    'sine': sine_reference,
}


def reference_signal(kind: str, t: ArrayLike, **params: float) -> SignalSample:
    """Dispatch to step/ramp/sine by name (a configuration key); ConfigError on other names."""
    if kind not in _SIGNALS:
        raise ConfigError(f'signal kind {kind!r} is not one of {sorted(_SIGNALS)}')
    return _SIGNALS[kind](t, **params)


def check_joint_points(controller: Any, names: list[str],
                       positions: list[list[float]], velocities: list[list[float]]) -> None:
    """GainError unless every value is finite and every position inside the joint limits
    (of a model-based law's model: the MJCF's ranges)."""
    dynamics = getattr(controller, 'dynamics', None)
    limits = dynamics.joint_limits() if dynamics is not None else {}
    for index, (q, v) in enumerate(zip(positions, velocities)):
        values = list(q) + list(v)
        if not all(np.isfinite(values)):
            raise GainError(f'point {index}: {values} is not finite')
        for name, angle in zip(names or controller.robot.joint_names, q):
            low, high = limits.get(name, (-np.inf, np.inf))
            if not low <= angle <= high:
                raise GainError(f'point {index}: {name} = {angle:g} rad is outside its '
                                f'limits [{low:g}, {high:g}]')
