"""Multivariable control theory (notes §5.1-5.5, eqs 55-75; errata 13-16): the linear error
dynamics of inverse dynamics control, their Lyapunov matrix, the robust correction and its
ultimate bound, the set point PD settles at without gravity compensation, and the checks a
gain set must pass -- positive definite gains, error dynamics stable as sampled.

Convention of chapter 5: q~ = q - q_d, e = (q~, q~'), A = [[0, I], [-K_0, -K_1]] (eq 67).
"""

from __future__ import annotations

from typing import Callable, Sequence

import numpy as np
import scipy.linalg

from robot_control.analysis.sampled import sampled_pid_loop, spectral_radius
from robot_control.errors import GainError


def error_dynamics(K0: np.ndarray, K1: np.ndarray) -> np.ndarray:
    """A of eq 67: e' = A e for q~'' + K_1 q~' + K_0 q~ = 0 (K_0, K_1 n x n)."""
    K0, K1 = np.atleast_2d(K0), np.atleast_2d(K1)
    n = K0.shape[0]
    return np.block([[np.zeros((n, n)), np.eye(n)], [-K0, -K1]])


def lyapunov_matrix(A: np.ndarray, Q: np.ndarray) -> np.ndarray:
    """P > 0 with A^T P + P A = -Q (A Hurwitz, Q > 0), by scipy."""
    P = scipy.linalg.solve_continuous_lyapunov(A.T, -np.asarray(Q, float))
    return 0.5 * (P + P.T)


def model_error(M: np.ndarray, M_hat: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(M~, E) of eq 66 (errata 14): M~ = M_hat - M and E = M^-1 M_hat - I, so that
    M^-1 M_hat = I + E and a law that asks for a_q gets q'' = a_q + E a_q + ... (eq 68)."""
    M, M_hat = np.atleast_2d(M), np.atleast_2d(M_hat)
    return M_hat - M, np.linalg.solve(M, M_hat) - np.eye(M.shape[0])


def uncertainty(M: np.ndarray, model_terms: np.ndarray, true_terms: np.ndarray,
                M_hat: np.ndarray, a_q: np.ndarray) -> np.ndarray:
    """eta of eq 68 (errata 14): q'' = a_q + eta under u = M_hat a_q + C_hat q' + g_hat, i.e.
    eta = E a_q + M^-1 (C~ q' + g~), with ``model_terms`` = C_hat q' + g_hat and
    ``true_terms`` = C q' + g (the plant's), M the plant's inertia at q."""
    _, E = model_error(M, M_hat)
    return E @ a_q + np.linalg.solve(np.atleast_2d(M), model_terms - true_terms)


def robust_correction(w: np.ndarray, rho: float, epsilon: float = 0.0) -> np.ndarray:
    """delta_a of eq 69 (``epsilon`` = 0: discontinuous) or eq 73 (boundary layer ``epsilon``).

    w = B^T P e; -rho w/|w| outside the layer, -(rho/epsilon) w inside it, 0 at w = 0.
    """
    norm = float(np.linalg.norm(w))
    if epsilon > 0.0 and norm <= epsilon:
        return -(rho / epsilon) * w
    if norm == 0.0:
        return np.zeros_like(w)
    return -rho * w / norm


def robust_bound(alpha: float, gammas: Sequence[float], error_norm: float) -> float:
    """rho(e) of eq 71: (gamma_1 |e| + gamma_2 |e|^2 + gamma_3) / (1 - alpha), alpha < 1."""
    if not 0.0 <= alpha < 1.0:
        raise GainError(f'robust.alpha={alpha:g}: |E| = alpha must satisfy 0 <= alpha < 1 (eq 71)')
    g1, g2, g3 = gammas
    return (g1 * error_norm + g2 * error_norm**2 + g3) / (1.0 - alpha)


def ultimate_bound(P: np.ndarray, Q: np.ndarray, rho: float, epsilon: float
                   ) -> tuple[float, float]:
    """(delta, radius) of §5.5.1 (errata 16): V' < 0 outside |e| = delta =
    sqrt(eps rho / (2 lambda_min(Q))); e ends within delta sqrt(lambda_max(P)/lambda_min(P)).

    ``epsilon`` = 0 is the discontinuous law (eq 69): V' <= -e^T Q e, e -> 0, (0, 0)."""
    q_min = float(np.min(np.linalg.eigvalsh(Q)))
    p_eig = np.linalg.eigvalsh(P)
    delta = float(np.sqrt(epsilon * rho / (2.0 * q_min)))
    return delta, delta * float(np.sqrt(p_eig[-1] / p_eig[0]))


def constant_inertia_estimate(lower: float, upper: float) -> float:
    """M_hat = 2/(M_upper + M_lower) (eq 72, errata 15), with M_lower I <= M^-1 <= M_upper I;
    then |E| = |M^-1 M_hat - I| <= (upper - lower)/(upper + lower) < 1."""
    if not 0.0 < lower <= upper:
        raise GainError(f'inverse inertia bounds [{lower:g}, {upper:g}] must satisfy '
                        '0 < lower <= upper')
    return 2.0 / (upper + lower)


def inverse_inertia_bounds(mass_matrix: Callable[[np.ndarray], np.ndarray],
                           configurations: np.ndarray) -> tuple[float, float]:
    """(lower, upper): the extreme eigenvalues of M(q)^-1 over ``configurations`` (rows)."""
    eigenvalues = np.concatenate([1.0 / np.linalg.eigvalsh(mass_matrix(q))
                                  for q in configurations])
    return float(eigenvalues.min()), float(eigenvalues.max())


def computed_torque_error(e0: float, e0_dot: float, omega: float, t: np.ndarray) -> np.ndarray:
    """e(t) = (e0 + (e0' + omega e0) t) exp(-omega t): K_P = omega^2, K_D = 2 omega (§5.3)."""
    t = np.asarray(t, float)
    return (e0 + (e0_dot + omega * e0) * t) * np.exp(-omega * t)


def gravity_offset_equilibrium(gravity: Callable[[np.ndarray], np.ndarray], K_P: np.ndarray,
                               q_d: np.ndarray) -> np.ndarray:
    """q_ss solving K_P (q_d - q_ss) = g(q_ss): where PD without compensation settles (§5.2)."""
    K_P = np.atleast_2d(K_P)
    import scipy.optimize  # (here: ~0.2 s to import, and every controller imports this module)
    solution = scipy.optimize.root(lambda q: K_P @ (q_d - q) - gravity(q), np.asarray(q_d, float),
                                   tol=1e-13)
    if not solution.success:
        raise GainError(f'no set point found for K_P={np.diag(K_P).tolist()}: {solution.message}')
    return solution.x


def check_positive_definite(name: str, values: Sequence[float], labels: Sequence[str]) -> None:
    """A diagonal gain diag(values) is positive definite: every entry > 0 (names the first bad)."""
    for label, value in zip(labels, values):
        if not value > 0.0:
            raise GainError(f'{name}=diag({", ".join(f"{v:g}" for v in values)}) is not positive '
                            f'definite ({label}: {value:g} <= 0)')


def sampled_double_integrator_radius(k_p: float, k_d: float, dt: float) -> float:
    """Largest |z| of q~'' = a, a = -k_p q~ - k_d q~' applied every ``dt`` (ZOH, velocity from
    the encoder count difference): the error dynamics of inverse dynamics control as the
    digital loop runs them. < 1 is stable."""
    A = np.array([[0.0, 1.0], [0.0, 0.0]])
    B = np.array([[0.0], [1.0]])
    return spectral_radius(sampled_pid_loop(A, B, 0, k_p, k_d, 0.0, dt))


def check_sampled_error_dynamics(name: str, k_p: Sequence[float], k_d: Sequence[float],
                                 labels: Sequence[str], dt: float) -> None:
    """Refuse gains whose per-axis error dynamics are unstable sampled every ``dt``."""
    for label, p, d in zip(labels, k_p, k_d):
        radius = sampled_double_integrator_radius(p, d, dt)
        if radius >= 1.0:
            raise GainError(f'{name} {label}: k_p={p:g}, k_d={d:g} give stable continuous error '
                            f"dynamics, but sampled every {dt:g} s (the plant's control period) "
                            f'they are unstable (largest |z|={radius:.6g})')
