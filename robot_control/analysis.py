"""Linear analysis for the course's joint models: poles, Routh-Hurwitz, errors, state space.

Conventions (chapter 3 of the notes, with the checklist's errata):

- Reduced joint model, eq 16: ``J θ̈ + B θ̇ = u − d`` with ``J = J_m`` (``+ J_l/r²`` when a load
  is lumped in), ``B = B_m + K_b K_m/R``, ``u = K_m V/R`` (torque units) and ``d = +τ_l/r``
  (errata 5). The tracking error is ``e = θ_d − θ``, so a step disturbance ``D`` under P control
  leaves ``e_ss = +D/k_p``.
- Polynomial coefficients are highest power first (the ``numpy.roots`` convention) unless a name
  says otherwise.
- Flexible joint (eqs 39-50, errata 11): state ``x = [θ_l, θ̇_l, θ_m, θ̇_m]``, the input ``u`` is
  the motor torque.

Everything here is pure: numpy and scipy only, no ROS, no simulator.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import math

import numpy as np
from numpy.polynomial import polynomial as npp
from numpy.typing import ArrayLike
import scipy.linalg
import scipy.signal

from robot_control.errors import GainError

__all__ = [
    'ErrorTransferFunctions',
    'LuenbergerObserver',
    'RouthResult',
    'StateFeedback',
    'check_pid_stable',
    'closed_loop_poles',
    'controllability_matrix',
    'controllability_rank',
    'design_pd',
    'design_pid',
    'error_transfer_functions',
    'explicit_hurwitz',
    'flexible_joint_char_poly',
    'flexible_joint_frequency',
    'flexible_joint_ss',
    'is_asymptotically_stable',
    'is_hurwitz',
    'is_lyapunov_stable',
    'lyapunov',
    'natural_frequency_damping',
    'normalize_tf',
    'observability_matrix',
    'observability_rank',
    'observer_gain',
    'p_char',
    'pd_char',
    'pd_on_load_char',
    'pd_on_motor_char',
    'pid_char',
    'pid_stability_bound',
    'place_poles',
    'reference_gain',
    'routh_array',
    'routh_hurwitz',
    'second_order_from_poles',
    'steady_state_error',
    'transfer_function',
]

# An entry of the Routh array is taken as zero when it is this small relative to the entries
# it was computed from (floating-point cancellation, e.g. 1·1 − 1·1 computed from 0.1·10).
ROUTH_ZERO_RTOL = 1e-10
# The epsilon of the epsilon method, relative to the magnitude of the row it replaces.
ROUTH_EPSILON = 1e-7


# --------------------------------------------------------------------------------------------
# Routh-Hurwitz (§3.3)
# --------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class RouthResult:
    """Outcome of the Routh-Hurwitz test on one polynomial (§3.3).

    ``array`` has one row per power of s, highest first, padded with zeros. ``sign_changes`` is
    the number of sign changes in the first column; in the regular case (no special row) it
    equals ``n_rhp``. ``n_imag`` counts roots on the imaginary axis (found through an auxiliary
    polynomial, plus roots at s=0 stripped up front). ``epsilon_rows`` and
    ``auxiliary_rows`` list the powers of s of the rows where the epsilon method or the
    auxiliary polynomial was used. ``counts_exact`` is False after an epsilon substitution: the
    counts then follow the epsilon rule at a small numerical ε, which can misplace roots when
    the polynomial has imaginary-axis roots or several consecutive zero coefficients.
    """

    coeffs: np.ndarray
    array: np.ndarray
    first_column: np.ndarray
    sign_changes: int
    n_rhp: int
    n_imag: int
    n_lhp: int
    is_hurwitz: bool
    regular: bool
    counts_exact: bool
    epsilon_rows: tuple[int, ...]
    auxiliary_rows: tuple[int, ...]
    reason: str


def _normalise_poly(coeffs: ArrayLike) -> np.ndarray:
    """Strip leading zeros and make the leading coefficient +1 (roots are unchanged)."""
    c = np.atleast_1d(np.asarray(coeffs, dtype=float)).ravel()
    if not np.all(np.isfinite(c)):
        raise ValueError(f'polynomial coefficients must be finite, got {c.tolist()}')
    nonzero = np.flatnonzero(c)
    if nonzero.size == 0:
        raise ValueError('the zero polynomial has no Routh array')
    c = c[nonzero[0]:]
    return c / c[0]


def _routh_rows(c: np.ndarray) -> tuple[np.ndarray, list[int], list[tuple[int, int]]]:
    """Build the Routh array of a monic polynomial, with the two special-case rules.

    Returns the array, the powers of s whose row had a zero first entry (epsilon method), and
    for each all-zero row the pair (power of s of the auxiliary row, degree of the auxiliary
    polynomial).
    """
    n = c.size - 1
    width = n // 2 + 1
    rows = np.zeros((n + 1, width))
    rows[0, :c[0::2].size] = c[0::2]
    if n >= 1:
        rows[1, :c[1::2].size] = c[1::2]
    eps_rows: list[int] = []
    aux_rows: list[tuple[int, int]] = []
    for i in range(1, n + 1):
        power = n - i
        if i >= 2:
            a, b = rows[i - 2], rows[i - 1]
            left, right = b[0] * a[1:], a[0] * b[1:]
            diff = left - right
            # Per-entry cancellation test: zero when small against the two products.
            diff[np.abs(diff) <= ROUTH_ZERO_RTOL * (np.abs(left) + np.abs(right))] = 0.0
            rows[i, :-1] = diff / b[0]
            rows[i, -1] = 0.0
        if np.all(rows[i] == 0.0):
            # All-zero row: differentiate the auxiliary polynomial of the row above, whose
            # entries are the coefficients of s^(power+1), s^(power-1), ...
            above = rows[i - 1]
            aux_power = power + 1
            exps = aux_power - 2 * np.arange(width)
            rows[i] = np.where(exps > 0, above * exps, 0.0)
            aux_rows.append((aux_power, aux_power))
        if rows[i, 0] == 0.0:
            eps_rows.append(power)
            scale = max(np.max(np.abs(rows[i])), np.max(np.abs(rows[i - 1])))
            rows[i, 0] = ROUTH_EPSILON * scale
    return rows, eps_rows, aux_rows


def routh_array(coeffs: ArrayLike) -> np.ndarray:
    """Routh array of a polynomial (§3.3), highest power first, leading sign normalised.

    A zero first entry is replaced by a small positive epsilon (``ROUTH_EPSILON`` times the row
    magnitude); an all-zero row is replaced by the derivative of the auxiliary polynomial
    formed from the row above it.
    """
    return _routh_rows(_normalise_poly(coeffs))[0]


def _sign_changes(column: np.ndarray) -> int:
    """Count sign changes in a sequence of nonzero numbers."""
    signs = np.sign(column)
    return int(np.count_nonzero(signs[1:] != signs[:-1]))


def routh_hurwitz(coeffs: ArrayLike) -> RouthResult:
    """Routh-Hurwitz test of any degree (§3.3); ``is_hurwitz`` is True iff all roots have Re<0.

    The leading coefficient may have any sign (it is normalised to +1). Roots at s=0 (trailing
    zero coefficients) are stripped first and counted in ``n_imag``. ``is_hurwitz`` is exact up
    to the zero tolerance ``ROUTH_ZERO_RTOL``: the polynomial is Hurwitz iff every first-column
    entry is strictly positive, so any special row means it is not. The root counts are exact in
    the regular case and with auxiliary polynomials (``counts_exact``); after an epsilon
    substitution they follow the textbook epsilon rule (ε → 0+) and may be wrong.
    """
    c = _normalise_poly(coeffs)
    n_zero = 0
    while c.size > 1 and abs(c[-1]) <= ROUTH_ZERO_RTOL * np.max(np.abs(c)):
        c = c[:-1]
        n_zero += 1
    n = c.size - 1
    rows, eps_rows, aux_rows = _routh_rows(c)
    first = rows[:, 0].copy()
    changes = _sign_changes(first)
    n_imag = n_zero
    if aux_rows:
        power, degree = aux_rows[0]
        start = n - power
        below = _sign_changes(first[start:])
        n_imag += degree - 2 * below
    n_rhp = changes
    n_lhp = n + n_zero - n_rhp - n_imag
    hurwitz = n_zero == 0 and not eps_rows and not aux_rows and bool(np.all(first > 0.0))
    reason = _routh_reason(c, n_zero, rows, eps_rows, aux_rows, hurwitz)
    return RouthResult(
        coeffs=_normalise_poly(coeffs), array=rows, first_column=first, sign_changes=changes,
        n_rhp=n_rhp, n_imag=n_imag, n_lhp=n_lhp, is_hurwitz=hurwitz,
        regular=not eps_rows and not aux_rows, counts_exact=not eps_rows,
        epsilon_rows=tuple(eps_rows),
        auxiliary_rows=tuple(p for p, _ in aux_rows), reason=reason)


def _routh_reason(c: np.ndarray, n_zero: int, rows: np.ndarray, eps_rows: list[int],
                  aux_rows: list[tuple[int, int]], hurwitz: bool) -> str:
    """Name the first condition that fails, in the order a hand calculation would meet it."""
    n = c.size - 1 + n_zero
    if n_zero:
        return f'a_0=0: {n_zero} root(s) at s=0, not in the open left half plane'
    if hurwitz:
        return 'all first-column entries of the Routh array are positive: Hurwitz'
    for i, a in enumerate(c):
        if a <= 0.0:
            return (f'coefficient of s^{n - i} is {a:g} <= 0 after normalising the leading '
                    'coefficient to +1 (necessary condition)')
    special = {p: 'epsilon' for p in eps_rows}
    special.update({p - 1: 'auxiliary' for p, _ in aux_rows})
    for i in range(rows.shape[0]):
        power = n - i
        if special.get(power) == 'auxiliary':
            return (f'row s^{power} is all zero: roots symmetric about the origin (auxiliary '
                    f'polynomial from row s^{power + 1})')
        if special.get(power) == 'epsilon':
            return f'row s^{power} has a zero first entry (epsilon method)'
        if rows[i, 0] < 0.0:
            text = f'first-column entry of row s^{power} is {rows[i, 0]:g} < 0'
            if n == 3 and power == 1:
                text += f' (a_2 a_1={c[1] * c[2]:g} does not exceed a_0={c[3]:g})'
            return text
    return 'not Hurwitz'


def is_hurwitz(coeffs: ArrayLike) -> bool:
    """True iff every root of the polynomial lies in the open left half plane (§3.3)."""
    return routh_hurwitz(coeffs).is_hurwitz


def explicit_hurwitz(coeffs: ArrayLike) -> bool:
    """The §3.3 closed-form conditions for degree 2 (a₁,a₀>0) and 3 (a₂,a₀>0, a₂a₁>a₀)."""
    c = _normalise_poly(coeffs)
    if c.size == 3:
        return bool(c[1] > 0 and c[2] > 0)
    if c.size == 4:
        return bool(c[1] > 0 and c[3] > 0 and c[1] * c[2] > c[3])
    raise ValueError(f'explicit conditions exist for degree 2 or 3 only, got degree {c.size - 1}')


# --------------------------------------------------------------------------------------------
# Closed-loop polynomials of the reduced joint model (§3.4-3.6)
# --------------------------------------------------------------------------------------------

def p_char(J: float, B: float, k_p: float) -> np.ndarray:
    """P control characteristic polynomial Js² + Bs + k_p (eq 20)."""
    return np.array([J, B, k_p], dtype=float)


def pd_char(J: float, B: float, k_p: float, k_d: float) -> np.ndarray:
    """PD control characteristic polynomial Js² + (B+k_d)s + k_p (eq 25)."""
    return np.array([J, B + k_d, k_p], dtype=float)


def pid_char(J: float, B: float, k_p: float, k_d: float, k_i: float) -> np.ndarray:
    """PID control characteristic polynomial Js³ + (B+k_d)s² + k_p s + k_I (eq 28)."""
    return np.array([J, B + k_d, k_p, k_i], dtype=float)


def closed_loop_poles(coeffs: ArrayLike) -> np.ndarray:
    """Roots of a characteristic polynomial (numpy.roots)."""
    return np.roots(np.asarray(coeffs, dtype=float))


def natural_frequency_damping(J: float, B_eff: float, k_p: float) -> tuple[float, float]:
    """ω_n = √(k_p/J) and ζ = B_eff/(2√(J k_p)) of Js² + B_eff s + k_p (eqs 20, 25)."""
    if J <= 0 or k_p <= 0:
        raise GainError(f'J={J:g} and k_p={k_p:g} must both be positive for ω_n to exist')
    return math.sqrt(k_p / J), B_eff / (2.0 * math.sqrt(J * k_p))


def second_order_from_poles(poles: ArrayLike) -> tuple[float, float]:
    """ω_n = √(λ₁λ₂) and ζ = −(λ₁+λ₂)/(2ω_n) of a pole pair (either real or conjugate)."""
    p = np.asarray(poles, dtype=complex).ravel()
    if p.size != 2:
        raise ValueError(f'need exactly two poles, got {p.size}')
    product, total = (p[0] * p[1]).real, (p[0] + p[1]).real
    if product <= 0:
        raise ValueError(f'pole product {product:g} <= 0: not a stable second-order pair')
    omega_n = math.sqrt(product)
    return omega_n, -total / (2.0 * omega_n)


def pid_stability_bound(J: float, B: float, k_p: float, k_d: float) -> float:
    """Critical integral gain k_p(B+k_d)/J (eq 30, errata 8)."""
    return k_p * (B + k_d) / J


def check_pid_stable(J: float, B: float, k_p: float, k_d: float = 0.0, k_i: float = 0.0) -> None:
    """Raise GainError unless the P/PD/PID loop on the reduced model is stable (errata 8).

    Conditions: J>0, k_p>0, B+k_d>0, k_i>=0, and for k_i>0 also k_i < k_p(B+k_d)/J. k_i=0 is
    the P/PD case. Numbers in the message are formatted with ``:g`` (6 significant digits,
    trailing zeros dropped), e.g. 'k_i=35 exceeds k_p(B+k_d)/J=30'.
    """
    if not J > 0:
        raise GainError(f'J={J:g} is not positive')
    if not k_p > 0:
        raise GainError(f'k_p={k_p:g} is not positive')
    if not B + k_d > 0:
        raise GainError(f'B+k_d={B + k_d:g} is not positive (B={B:g}, k_d={k_d:g})')
    if k_i < 0:
        raise GainError(f'k_i={k_i:g} is negative (k_i=0 for P/PD, k_i>0 for PID)')
    if k_i > 0:
        bound = pid_stability_bound(J, B, k_p, k_d)
        if k_i > bound:
            raise GainError(f'k_i={k_i:g} exceeds k_p(B+k_d)/J={bound:g}')
        if k_i == bound:
            raise GainError(f'k_i={k_i:g} equals k_p(B+k_d)/J={bound:g} (marginally stable)')


def design_pd(J: float, B: float, omega_n: float, zeta: float) -> tuple[float, float]:
    """PD gains placing Js² + (B+k_d)s + k_p at (ω_n, ζ): k_p = Jω_n², k_d = 2ζω_n J − B.

    k_d comes out negative when the plant's own damping B exceeds 2ζω_n J; the loop is still
    stable (B+k_d = 2ζω_n J > 0).
    """
    if not omega_n > 0 or not zeta > 0 or not J > 0:
        raise GainError(f'design_pd needs J>0, omega_n>0, zeta>0; got J={J:g}, '
                        f'omega_n={omega_n:g}, zeta={zeta:g}')
    return J * omega_n ** 2, 2.0 * zeta * omega_n * J - B


def design_pid(J: float, B: float, omega_n: float, zeta: float,
               pole_ratio: float = 1.0) -> tuple[float, float, float]:
    """PID gains placing eq 28's poles at the pair (ω_n, ζ) plus a real pole at −pole_ratio·ω_n.

    Matching Js³+(B+k_d)s²+k_p s+k_I = J(s²+2ζω_n s+ω_n²)(s+p), p = pole_ratio·ω_n, gives
    k_d = J(2ζω_n + p) − B, k_p = J(ω_n² + 2ζω_n p), k_I = Jω_n² p. The default p = ω_n puts
    every pole at distance ω_n from the origin (ζ=1: a triple pole at −ω_n), so the integrator
    is as fast as the designed pair without the large k_d a much faster third pole would need.
    """
    if not omega_n > 0 or not zeta > 0 or not J > 0 or not pole_ratio > 0:
        raise GainError(f'design_pid needs J, omega_n, zeta, pole_ratio > 0; got J={J:g}, '
                        f'omega_n={omega_n:g}, zeta={zeta:g}, pole_ratio={pole_ratio:g}')
    p = pole_ratio * omega_n
    k_d = J * (2.0 * zeta * omega_n + p) - B
    k_p = J * (omega_n ** 2 + 2.0 * zeta * omega_n * p)
    k_i = J * omega_n ** 2 * p
    return k_p, k_d, k_i


# --------------------------------------------------------------------------------------------
# Steady-state errors by the final value theorem (§3.4-3.7)
# --------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class ErrorTransferFunctions:
    """E(s) = (num_reference Θ_d(s) + num_disturbance D(s)) / den, coefficients highest first."""

    num_reference: np.ndarray
    num_disturbance: np.ndarray
    den: np.ndarray


_SIGNAL_ORDER = {'none': None, 'step': 1, 'ramp': 2}


def _hf(low_first: np.ndarray) -> np.ndarray:
    """Lowest-first coefficients to highest-first, keeping at least one entry."""
    c = npp.polytrim(np.asarray(low_first, dtype=float))
    return c[::-1].copy()


def error_transfer_functions(J: float, B: float, k_p: float, k_d: float = 0.0,
                             k_i: float = 0.0, derivative_on: str = 'measurement',
                             feedforward: bool = False) -> ErrorTransferFunctions:
    """Error transfer functions of the reduced loop, E = Θ_d − Θ (eqs 21, 29, 34).

    Plant (Js²+Bs)Θ = U − D (eq 17). Controller U = F Θ_d + (c/q)(Θ_d − Θ) − k_d^m sΘ with
    q = s when k_i ≠ 0 (else 1), c = q(k_p + k_d^e s) + k_i, k_d^e = k_d on the error or
    k_d^m = k_d on the measurement, and F = Js² + Bs when ``feedforward`` (u_ff = Jθ̈_d + Bθ̇_d,
    errata 9). Then Δ = qP + c + k_d^m s q, E = [q(P − F + k_d^m s)Θ_d + q D]/Δ, P = Js² + Bs.
    """
    if derivative_on not in ('measurement', 'error'):
        raise ValueError('derivative_on must be measurement or error, '
                         f'got {derivative_on!r}')
    plant = np.array([0.0, B, J])                        # lowest first: Bs + Js²
    q = np.array([0.0, 1.0]) if k_i != 0 else np.array([1.0])
    k_d_err = k_d if derivative_on == 'error' else 0.0
    k_d_meas = k_d if derivative_on == 'measurement' else 0.0
    c = npp.polyadd(npp.polymul(q, [k_p, k_d_err]), [k_i])
    ff = plant if feedforward else np.array([0.0])
    meas = npp.polymul(q, [0.0, k_d_meas])
    den: np.ndarray = npp.polyadd(npp.polyadd(npp.polymul(q, plant), c), meas)
    num_r = npp.polymul(q, npp.polyadd(npp.polysub(plant, ff), [0.0, k_d_meas]))
    return ErrorTransferFunctions(num_reference=_hf(num_r), num_disturbance=_hf(q), den=_hf(den))


def _limit_at_zero(num: np.ndarray, den: np.ndarray) -> float:
    """lim s→0 num(s)/den(s) for highest-first coefficients; ±inf when it diverges."""
    num_low, den_low = np.trim_zeros(num[::-1], 'b'), np.trim_zeros(den[::-1], 'b')
    if num_low.size == 0 or not np.any(num_low):
        return 0.0
    n_num = np.flatnonzero(num_low)[0]
    n_den = np.flatnonzero(den_low)[0]
    if n_num > n_den:
        return 0.0
    if n_num == n_den:
        return float(num_low[n_num] / den_low[n_den])
    return math.copysign(math.inf, num_low[n_num] / den_low[n_den])


def steady_state_error(J: float, B: float, k_p: float, k_d: float = 0.0, k_i: float = 0.0,
                       reference: str = 'step', reference_amplitude: float = 1.0,
                       disturbance: str = 'none', disturbance_amplitude: float = 1.0,
                       derivative_on: str = 'measurement', feedforward: bool = False) -> float:
    """e_ss = lim s→0 sE(s) (final value theorem) for step/ramp references and disturbances.

    A step of amplitude A is A/s, a ramp A·t is A/s². E(s) comes from
    ``error_transfer_functions``; the loop is first checked with ``check_pid_stable`` (the
    theorem needs the closed-loop poles in the open left half plane), which raises GainError
    otherwise. Returns ±inf when the error grows without bound. Sign convention: e = θ_d − θ,
    d = +τ_l/r, so P control under a step disturbance D gives +D/k_p (errata 5).
    """
    for name, kind in (('reference', reference), ('disturbance', disturbance)):
        if kind not in _SIGNAL_ORDER:
            raise ValueError(f'{name} must be one of {sorted(_SIGNAL_ORDER)}, got {kind!r}')
    check_pid_stable(J, B, k_p, k_d, k_i)
    tf = error_transfer_functions(J, B, k_p, k_d, k_i, derivative_on, feedforward)
    total = 0.0
    for num, kind, amplitude in ((tf.num_reference, reference, reference_amplitude),
                                 (tf.num_disturbance, disturbance, disturbance_amplitude)):
        order = _SIGNAL_ORDER[kind]
        if order is None or amplitude == 0:
            continue
        # s · num/den · amplitude/s^order = amplitude·num / (den · s^(order−1))
        den = np.concatenate([tf.den, np.zeros(order - 1)])
        total += amplitude * _limit_at_zero(num, den)
    return total


# --------------------------------------------------------------------------------------------
# State space (§2, §4)
# --------------------------------------------------------------------------------------------

def _as_matrix(M: ArrayLike, name: str) -> np.ndarray:
    """A 2-D float array, or ValueError naming the argument."""
    a = np.asarray(M, dtype=float)
    if a.ndim == 1:
        a = a.reshape(1, -1) if name == 'C' else a.reshape(-1, 1)
    if a.ndim != 2:
        raise ValueError(f'{name} must be a matrix, got shape {a.shape}')
    return a


def transfer_function(A: ArrayLike, B: ArrayLike, C: ArrayLike, D: ArrayLike | None = None,
                      input_index: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """G(s) = C(sI − A)⁻¹B + D (eq 10) as (num, den) via scipy.signal.ss2tf.

    ``num`` is 1-D for a single output (one row per output otherwise); both are highest power
    first and may carry leading zeros (see ``normalize_tf``).
    """
    A_, B_, C_ = _as_matrix(A, 'A'), _as_matrix(B, 'B'), _as_matrix(C, 'C')
    D_ = np.zeros((C_.shape[0], B_.shape[1])) if D is None else _as_matrix(D, 'D')
    num, den = scipy.signal.ss2tf(A_, B_, C_, D_, input=input_index)
    num = np.asarray(num, dtype=float)
    return (num[0] if num.shape[0] == 1 else num), np.asarray(den, dtype=float)


def _trim_leading(p: ArrayLike, rtol: float) -> np.ndarray:
    """Drop leading coefficients below rtol times the largest one; [0] for the zero poly."""
    c = np.asarray(p, dtype=float).ravel()
    if not np.any(c):
        return np.zeros(1)
    big = np.flatnonzero(np.abs(c) > rtol * np.max(np.abs(c)))
    return c[big[0]:]


def normalize_tf(num: ArrayLike, den: ArrayLike,
                 rtol: float = 1e-9) -> tuple[np.ndarray, np.ndarray]:
    """Drop negligible leading coefficients (relative to each polynomial) and make den monic."""
    n, d = _trim_leading(num, rtol), _trim_leading(den, rtol)
    if d[0] == 0.0:
        raise ValueError('the denominator is the zero polynomial')
    return n / d[0], d / d[0]


def controllability_matrix(A: ArrayLike, B: ArrayLike) -> np.ndarray:
    """[B, AB, …, A^(n−1)B]."""
    A_, B_ = _as_matrix(A, 'A'), _as_matrix(B, 'B')
    blocks = [B_]
    for _ in range(A_.shape[0] - 1):
        blocks.append(A_ @ blocks[-1])
    return np.hstack(blocks)


def observability_matrix(A: ArrayLike, C: ArrayLike) -> np.ndarray:
    """[C; CA; …; CA^(n−1)]."""
    A_, C_ = _as_matrix(A, 'A'), _as_matrix(C, 'C')
    blocks = [C_]
    for _ in range(A_.shape[0] - 1):
        blocks.append(blocks[-1] @ A_)
    return np.vstack(blocks)


def _robust_rank(M: np.ndarray, rtol: float, axis: int) -> int:
    """Rank after scaling each column (axis=0) or row (axis=1) to unit norm.

    The blocks A^k B grow like ‖A‖^k (1e12 for the flexible joint), so an unscaled SVD rank is
    dominated by the last block. Scaling columns/rows by nonzero factors does not change the
    rank; singular values below rtol·σ_max of the scaled matrix count as zero.
    """
    norms = np.linalg.norm(M, axis=axis, keepdims=True)
    keep = norms > 0
    scaled = np.where(keep, M / np.where(keep, norms, 1.0), 0.0)
    sv = np.linalg.svd(scaled, compute_uv=False)
    if sv.size == 0 or sv[0] == 0:
        return 0
    return int(np.count_nonzero(sv > rtol * sv[0]))


def controllability_rank(A: ArrayLike, B: ArrayLike, rtol: float = 1e-9) -> int:
    """Rank of the controllability matrix, columns normalised, relative SVD tolerance rtol."""
    return _robust_rank(controllability_matrix(A, B), rtol, axis=0)


def observability_rank(A: ArrayLike, C: ArrayLike, rtol: float = 1e-9) -> int:
    """Rank of the observability matrix, rows normalised, relative SVD tolerance rtol."""
    return _robust_rank(observability_matrix(A, C), rtol, axis=1)


def place_poles(A: ArrayLike, B: ArrayLike, poles: ArrayLike) -> np.ndarray:
    """State-feedback gain K with eig(A − BK) = poles (eq 51, u = −Kx + r)."""
    result = scipy.signal.place_poles(_as_matrix(A, 'A'), _as_matrix(B, 'B'),
                                      np.asarray(poles))
    return np.asarray(result.gain_matrix, dtype=float)


def observer_gain(A: ArrayLike, C: ArrayLike, poles: ArrayLike) -> np.ndarray:
    """Observer gain L with eig(A − LC) = poles, by duality: L = place(Aᵀ, Cᵀ)ᵀ."""
    A_, C_ = _as_matrix(A, 'A'), _as_matrix(C, 'C')
    return place_poles(A_.T, C_.T, poles).T


def reference_gain(A: ArrayLike, B: ArrayLike, C: ArrayLike, K: ArrayLike) -> np.ndarray | float:
    """N = −(C(A − BK)⁻¹B)⁻¹, so that u = −Kx + Nr has unit DC gain from r to y."""
    A_, B_, C_ = _as_matrix(A, 'A'), _as_matrix(B, 'B'), _as_matrix(C, 'C')
    K_ = np.atleast_2d(np.asarray(K, dtype=float))
    dc = C_ @ np.linalg.solve(A_ - B_ @ K_, B_)
    N = -np.linalg.inv(dc)
    return float(N[0, 0]) if N.size == 1 else N


def lyapunov(A: ArrayLike, Q: ArrayLike) -> np.ndarray:
    """P solving AᵀP + PA = −Q (scipy's solve_continuous_lyapunov solves aX + Xaᴴ = q)."""
    A_, Q_ = _as_matrix(A, 'A'), _as_matrix(Q, 'Q')
    P = scipy.linalg.solve_continuous_lyapunov(A_.T, -Q_)
    return 0.5 * (P + P.T)


def _eig_tol(A: np.ndarray, rtol: float) -> float:
    """Absolute eigenvalue tolerance rtol·max(1, ‖A‖₂)."""
    return rtol * max(1.0, float(np.linalg.norm(A, 2)))


def is_asymptotically_stable(A: ArrayLike, rtol: float = 1e-7) -> bool:
    """All Re λ(A) < 0; eigenvalues within rtol·max(1,‖A‖) of the axis count as on it."""
    A_ = _as_matrix(A, 'A')
    return bool(np.all(np.linalg.eigvals(A_).real < -_eig_tol(A_, rtol)))


def is_lyapunov_stable(A: ArrayLike, rtol: float = 1e-7) -> bool:
    """Re λ ≤ 0 and every imaginary-axis eigenvalue semisimple (errata 3, 11).

    Eigenvalues within tol = rtol·max(1,‖A‖) of the axis count as on it; those within a cluster
    radius max(tol, 10√ε_mach·max(1,‖A‖)) of each other form one eigenvalue (a Jordan block's
    eigenvalues split by about √ε in floating point). For each such cluster λ of size m
    (algebraic multiplicity) the geometric multiplicity n − rank(A − λI) must equal m.
    """
    A_ = _as_matrix(A, 'A')
    n = A_.shape[0]
    scale = max(1.0, float(np.linalg.norm(A_, 2)))
    tol = rtol * scale
    lam = np.linalg.eigvals(A_)
    if np.any(lam.real > tol):
        return False
    axis = lam[np.abs(lam.real) <= tol]
    radius = max(tol, 10.0 * math.sqrt(np.finfo(float).eps) * scale)
    used = np.zeros(axis.size, dtype=bool)
    for i in range(axis.size):
        if used[i]:
            continue
        members = (~used) & (np.abs(axis - axis[i]) <= radius)
        used |= members
        algebraic = int(np.count_nonzero(members))
        centre = 1j * float(np.mean(axis[members].imag))
        sv = np.linalg.svd(A_ - centre * np.eye(n), compute_uv=False)
        geometric = n - int(np.count_nonzero(sv > 1e-9 * scale))
        if geometric < algebraic:
            return False
    return True


# --------------------------------------------------------------------------------------------
# Flexible joint (§3.8, §4: eqs 39-50, errata 11)
# --------------------------------------------------------------------------------------------

def flexible_joint_ss(J_l: float, B_l: float, J_m: float, B_m: float,
                      k: float) -> tuple[np.ndarray, np.ndarray]:
    """(A, B) of eqs 48-50 with x = [θ_l, θ̇_l, θ_m, θ̇_m] and the motor torque u as input."""
    A = np.array([
        [0.0, 1.0, 0.0, 0.0],
        [-k / J_l, -B_l / J_l, k / J_l, 0.0],
        [0.0, 0.0, 0.0, 1.0],
        [k / J_m, 0.0, -k / J_m, -B_m / J_m],
    ])
    B = np.array([[0.0], [0.0], [0.0], [1.0 / J_m]])
    return A, B


def _p_l_p_m(J_l: float, B_l: float, J_m: float, B_m: float,
             k: float) -> tuple[np.ndarray, np.ndarray]:
    """p_l = J_l s² + B_l s + k and p_m = J_m s² + B_m s + k (eqs 41, 42)."""
    return np.array([J_l, B_l, k], dtype=float), np.array([J_m, B_m, k], dtype=float)


def flexible_joint_char_poly(J_l: float, B_l: float, J_m: float, B_m: float,
                             k: float) -> np.ndarray:
    """Open-loop p_l p_m − k² (eq 46), not divided by J_l J_m; the constant term is 0."""
    return np.array([J_l * J_m, J_l * B_m + J_m * B_l, k * (J_l + J_m) + B_l * B_m,
                     k * (B_l + B_m), 0.0])


def flexible_joint_frequency(J_l: float, J_m: float, k: float) -> float:
    """Undamped resonance √(k(J_l+J_m)/(J_l J_m)) in rad/s (§3.8)."""
    return math.sqrt(k * (J_l + J_m) / (J_l * J_m))


def pd_on_motor_char(J_l: float, B_l: float, J_m: float, B_m: float, k: float, k_p: float,
                     k_d: float) -> np.ndarray:
    """Closed loop of u = k_p(θ_d − θ_m) − k_d θ̇_m: p_l(p_m + k_d s + k_p) − k²."""
    p_l, p_m = _p_l_p_m(J_l, B_l, J_m, B_m, k)
    return np.polysub(np.polymul(p_l, np.polyadd(p_m, [k_d, k_p])), [k * k])


def pd_on_load_char(J_l: float, B_l: float, J_m: float, B_m: float, k: float, k_p: float,
                    k_d: float) -> np.ndarray:
    """Closed loop of u = k_p(θ_d − θ_l) − k_d θ̇_l: p_l p_m − k² + k(k_d s + k_p)."""
    p_l, p_m = _p_l_p_m(J_l, B_l, J_m, B_m, k)
    return np.polyadd(np.polysub(np.polymul(p_l, p_m), [k * k]), [k * k_d, k * k_p])


# --------------------------------------------------------------------------------------------
# Observer and state feedback (§4)
# --------------------------------------------------------------------------------------------

@dataclass
class LuenbergerObserver:
    """x̂̇ = Ax̂ + Bu + L(y − Cx̂), integrated exactly for u, y held over each step (ZOH).

    The discretisation exp([[A−LC, B, L], [0, 0, 0]]·dt) is computed with scipy.linalg.expm and
    cached per dt. Holding y over the step is exact for the observer equation as written; a
    measurement that moves within the step leaves an O(dt) residual. The only state is
    ``x_hat``; ``reset`` sets it.
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    L: np.ndarray
    x_hat: np.ndarray = field(init=False)
    _cache: dict[float, tuple[np.ndarray, np.ndarray]] = field(
        init=False, default_factory=dict, repr=False)

    def __post_init__(self) -> None:
        """Coerce the matrices and start from x̂ = 0."""
        self.A = _as_matrix(self.A, 'A')
        self.B = _as_matrix(self.B, 'B')
        self.C = _as_matrix(self.C, 'C')
        self.L = _as_matrix(self.L, 'L')
        n = self.A.shape[0]
        if self.L.shape != (n, self.C.shape[0]):
            raise ValueError(f'L must have shape {(n, self.C.shape[0])}, got {self.L.shape}')
        self.x_hat = np.zeros(n)

    def reset(self, x0: ArrayLike | None = None) -> None:
        """Set the estimate to x0 (zero when omitted)."""
        n = self.A.shape[0]
        self.x_hat = np.zeros(n) if x0 is None else np.asarray(x0, dtype=float).reshape(n)

    def _discrete(self, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """(Φ, Γ) with x̂⁺ = Φx̂ + Γ[u; y] for inputs held over dt."""
        if dt not in self._cache:
            n, m, p = self.A.shape[0], self.B.shape[1], self.C.shape[0]
            M = np.zeros((n + m + p, n + m + p))
            M[:n, :n] = self.A - self.L @ self.C
            M[:n, n:n + m] = self.B
            M[:n, n + m:] = self.L
            E = scipy.linalg.expm(M * dt)
            self._cache[dt] = (E[:n, :n], E[:n, n:])
        return self._cache[dt]

    def update(self, u: ArrayLike, y: ArrayLike, dt: float) -> np.ndarray:
        """Advance the estimate over dt with u and y held constant; return the new x̂."""
        if not dt > 0:
            raise ValueError(f'dt={dt:g} must be positive')
        phi, gamma = self._discrete(float(dt))
        uy = np.concatenate([np.atleast_1d(np.asarray(u, dtype=float)).ravel(),
                             np.atleast_1d(np.asarray(y, dtype=float)).ravel()])
        self.x_hat = phi @ self.x_hat + gamma @ uy
        return self.x_hat.copy()


@dataclass
class StateFeedback:
    """u = −Kx + Nr (eq 51 with a reference gain N); stateless, ``reset`` kept for symmetry."""

    K: np.ndarray
    N: float | np.ndarray = 1.0

    def __post_init__(self) -> None:
        """Coerce K to a matrix (one row per input)."""
        self.K = np.atleast_2d(np.asarray(self.K, dtype=float))

    def reset(self) -> None:
        """Nothing to reset: the law has no internal state."""

    def command(self, x: ArrayLike, r: ArrayLike) -> np.ndarray:
        """Return u = −Kx + Nr (one entry per input)."""
        x_ = np.asarray(x, dtype=float).ravel()
        r_ = np.atleast_1d(np.asarray(r, dtype=float)).ravel()
        N = np.asarray(self.N, dtype=float)
        return -self.K @ x_ + (N * r_ if N.ndim == 0 else N @ r_)


# --- digital implementation (ZOH at the control period) ------------------------------------

def zoh_discretize(A: ArrayLike, B: ArrayLike, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """(A_d, B_d) of x_{k+1} = A_d x_k + B_d u_k for u held over dt (exact, via expm)."""
    A_ = _as_matrix(A, 'A')
    B_ = _as_matrix(B, 'B')
    n, m = A_.shape[0], B_.shape[1]
    block = np.zeros((n + m, n + m))
    block[:n, :n] = A_
    block[:n, n:] = B_
    exp = scipy.linalg.expm(block * dt)
    return exp[:n, :n], exp[:n, n:]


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
