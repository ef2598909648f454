"""Passivity-based control (notes §5.7-5.7.1, eqs 83-92; errata 17-19): Slotine-Li and its
robust variant, on the model of eq 55 that Pinocchio builds from the MJCF the plant runs (made
wrong on purpose with ``model.*``).

Eqs 84-86: v = q_d' - Lambda q~, a = v' = q_d'' - Lambda q~', r = q' - v = q~' + Lambda q~, and
eq 83 with B of eq 55 taken along v: u = M_hat a + C_hat(q, q') v + g_hat + B_hat v - K r. On an
exact model the closed loop is M r' + C r + (K + B) r = 0 (eq 87, the motors' B adds to K), and
V = 1/2 r^T M r + q~^T Lambda K q~ (eq 88) has V' = -e^T Q e - r^T B r (eq 89, B = 0 in the
notes), Q = diag(Lambda K Lambda, K), e = (q~, q~'), since M' - 2C is skew (Christoffel C).

Robust (§5.7.1, eqs 90-92, errata 19): u = Y(q, q', v, a) theta_hat - K r with
Y theta = M a + C(q, q') v + g, theta_hat = theta_0 + delta_theta, w = Y^T r and delta_theta =
-rho w/|w| (|w| > eps) or -(rho/eps) w: with |theta_0 - theta| <= rho, V' <= -e^T Q e + eps rho/4,
so e ends in the ball delta = sqrt(eps rho / (4 lambda_min(Q))) (times the spread of V).
Y, theta: robot_control.regressor with its friction columns (per link and per welded body
the 10 inertial parameters, per joint the armature and B of eq 55), so Y theta_0 is
M_hat a + C_hat v + g_hat + B_hat v above, theta_0 the model's own parameters.
Chapter 5's convention: q~ = q - q_d.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Any, Mapping, Sequence

import numpy as np
from numpy.typing import ArrayLike
import scipy.linalg

from robot_control.analysis import multivariable as theory
from robot_control.analysis.sampled import sampled_pid_loop, spectral_radius
from robot_control.controllers.multivariable import ALLOW_UNSTABLE, MODEL_PARAMETERS, \
    ModelBasedController
from robot_control.dynamics import RigidBodyDynamics
from robot_control.errors import GainError
from robot_control.params import ParamSpec, table
from robot_control.references import REFERENCE_PARAMETERS
from robot_control.regressor import Regressor
from robot_control.signals import Measurement, ReferenceSample

# configurations the model's bounds are sampled at (as RobustInverseDynamics samples M^-1)
SAMPLES = 64


def least_joint_inertias(dynamics: RigidBodyDynamics, n: int
                         ) -> tuple[np.ndarray, tuple[np.ndarray, ...], np.ndarray]:
    """(configurations, M at each, the least inertia each joint sees 1 / max (M^-1)_jj) over
    q = 0 and SAMPLES random configurations: the fastest loop a joint can have."""
    samples = np.vstack([np.zeros(n), np.random.default_rng(0).uniform(-np.pi, np.pi,
                                                                       (SAMPLES, n))])
    masses = tuple(dynamics.mass_matrix(q) for q in samples)
    return samples, masses, 1.0 / np.max([np.diag(np.linalg.inv(M)) for M in masses], axis=0)


# -- the theory of §5.7 (pure functions of the gains and the inertias) ---------------------
def error_weight(lam: ArrayLike, k: ArrayLike) -> np.ndarray:
    """Q = diag(Lambda K Lambda, K) of eq 89: V' = -e^T Q e on the exact model."""
    lam_, k_ = np.asarray(lam, float), np.asarray(k, float)
    return np.diag(np.concatenate([lam_ * k_ * lam_, k_]))


def lyapunov_weight(M: np.ndarray, lam: ArrayLike, k: ArrayLike) -> np.ndarray:
    """P(q) with V = e^T P e (eq 88, r = [Lambda I] e): [[L M L/2 + L K, L M/2], [M L/2, M/2]]."""
    lam_ = np.asarray(lam, float)
    n = len(lam_)
    half = 0.5 * lam_[:, None] * M  # L M / 2
    P = np.empty((2 * n, 2 * n))
    P[:n, :n] = half * lam_ + np.diag(lam_ * np.asarray(k, float))
    P[:n, n:], P[n:, :n], P[n:, n:] = half, half.T, 0.5 * M
    return P


def decay_rate(lam: ArrayLike, k: ArrayLike, masses: Sequence[np.ndarray]) -> float:
    """sigma with V(t) <= V(0) exp(-sigma t) (§5.7: exponential stability, errata 18): the
    least generalized eigenvalue of e^T Q e >= sigma e^T P(q) e over the inertias ``masses``
    (at least lambda_min(Q) / lambda_max(P))."""
    Q = error_weight(lam, k)
    return min(float(scipy.linalg.eigh(Q, lyapunov_weight(M, lam, k), eigvals_only=True)[0])
               for M in masses)


@dataclass(frozen=True)
class UltimateBound:
    """§5.7.1 (errata 19): V' < 0 outside |e| = delta = sqrt(eps rho / (4 lambda_min(Q)));
    e ends within ``radius`` = delta sqrt(p_max / p_min), and V below ``level`` = the largest V
    on e^T Q e <= eps rho / 4 (p_min, p_max: the extreme eigenvalues of P(q) over q)."""

    delta: float
    radius: float
    level: float


def ultimate_bound(lam: ArrayLike, k: ArrayLike, masses: Sequence[np.ndarray],
                   rho: float, epsilon: float) -> UltimateBound:
    """The ball of §5.7.1 for gains ``lam``, ``k`` over the inertias ``masses``."""
    Q = error_weight(lam, k)
    bound = epsilon * rho / 4.0
    delta = float(np.sqrt(bound / np.min(np.diag(Q))))
    weights = [lyapunov_weight(M, lam, k) for M in masses]
    p_min = min(float(np.linalg.eigvalsh(P)[0]) for P in weights)
    p_max = max(float(np.linalg.eigvalsh(P)[-1]) for P in weights)
    level = bound * max(float(scipy.linalg.eigh(P, Q, eigvals_only=True)[-1]) for P in weights)
    return UltimateBound(delta, delta * float(np.sqrt(p_max / p_min)), level)


@dataclass(frozen=True)
class _ModelBounds:
    """What the checks need of a model, sampled once: configurations, M(q) there, each joint's
    least inertia 1/max (M^-1)_jj (the other joints free) and largest (Y_g Y_g^T)_jj at rest."""

    masses: tuple[np.ndarray, ...]
    inertia: np.ndarray
    layer: np.ndarray


class PassivityController(ModelBasedController):
    """Slotine-Li passivity-based control (§5.7, eqs 83-89) and its robust variant (§5.7.1,
    eqs 90-92), chosen by ``law``."""

    NODE_NAME = 'passivity_controller'
    PARAMETERS = table([
        ParamSpec('law', 'slotine_li', '', 'slotine_li: u = M_hat a + C_hat v + g_hat + B_hat v '
                  '- K r (eq 83); robust: u = Y (theta_0 + delta_theta) - K r (eq 90), '
                  'delta_theta with the boundary layer epsilon', choices=('slotine_li', 'robust')),
        ParamSpec('lam', [20.0], '1/s', "Lambda = diag(lam) of v = q_d' - Lambda q~ (eq 84): "
                  "q~' + Lambda q~ = r, the pole of q~ once r = 0", minimum=0.0, maximum=1e4,
                  per_joint=True),
        ParamSpec('k', [5.0], 'N.m.s/rad', 'K = diag(k) of -K r (eq 83), in the units of u: '
                  "M r' + (K + B) r = 0", minimum=0.0, maximum=1e5, per_joint=True),
        ParamSpec('rho', 0.2, '', 'robust: bound on |theta_0 - theta| (eq 92), theta of '
                  'robot_control.regressor [kg, kg.m, kg.m^2, N.m.s/rad]', minimum=0.0,
                  maximum=1e6),
        ParamSpec('epsilon', 5.0, '', 'robust: boundary layer on |w| = |Y^T r| [W per parameter '
                  'unit]; inside it the gain (rho/eps) Y Y^T adds to K', minimum=0.0,
                  maximum=1e6, strict_minimum=True),
        ALLOW_UNSTABLE, *MODEL_PARAMETERS, *REFERENCE_PARAMETERS,
    ])

    def _model(self, values: Mapping[str, Any]
               ) -> tuple[RigidBodyDynamics, Regressor, _ModelBounds]:
        """The model of ``model.*`` (ModelBasedController.model), its regressor and its
        bounds, each built once."""
        dynamics = self.model(values)
        cached = self.__dict__.setdefault('_bounds_of', {})
        if id(dynamics) not in cached:  # the model lives as long as the controller
            n = self.robot.n_joints
            samples, masses, inertia = least_joint_inertias(dynamics, n)
            regressor, zero = Regressor(dynamics, friction=True), np.zeros(n)
            layer = np.max([np.sum(regressor.matrix(q, zero, zero, zero)**2, 1)
                            for q in samples], axis=0)
            cached[id(dynamics)] = (regressor, _ModelBounds(masses, inertia, layer))
        regressor, bounds = cached[id(dynamics)]
        return dynamics, regressor, bounds

    def configure(self, values: Mapping[str, Any]) -> None:
        """The model (as ModelBasedController builds it), the gains, theta_0, the bounds."""
        self.configure_model(values)
        _, self.regressor, self.bounds = self._model(values)
        self.lam = np.asarray(values['lam'], float)
        self.k = np.asarray(values['k'], float)
        self.robust = values['law'] == 'robust'
        self.rho, self.epsilon = float(values['rho']), float(values['epsilon'])
        self.theta_0 = self.regressor.true_parameters
        self.decay_rate = decay_rate(self.lam, self.k, self.bounds.masses) \
            if np.all(self.lam > 0) and np.all(self.k > 0) else 0.0
        self.ultimate_bound = ultimate_bound(self.lam, self.k, self.bounds.masses, self.rho,
                                             self.epsilon) if self.decay_rate > 0 else None

    def positive_gains(self, values: Mapping[str, Any]) -> tuple[tuple[str, str], ...]:
        """Lambda and K of eqs 83-84."""
        return (('Lambda', 'lam'), ('K', 'k'))

    def check_sampled(self, values: Mapping[str, Any]) -> None:
        """Refuse gains whose per-joint loop (see sampled_loops) is unstable as sampled."""
        dt = self.robot.control_period
        robust = values['law'] == 'robust'
        name = f'robust passivity (boundary layer rho/eps={values["rho"] / values["epsilon"]:g})' \
            if robust else 'passivity'
        for j, (m, _, gain, radius) in enumerate(self.sampled_loops(values)):
            if radius >= 1.0:
                raise GainError(f'{name} {self.robot.joint_names[j]}: lam={values["lam"][j]:g}, '
                                f'k={values["k"][j]:g} give a stable continuous closed loop '
                                f'(gain {gain:g} N.m.s/rad on {m:.4g} kg.m^2), but sampled '
                                f"every {dt:g} s (the plant's control period) it is unstable "
                                f'(largest |z|={radius:.6g})')

    def sampled_loops(self, values: Mapping[str, Any]
                      ) -> list[tuple[float, float, float, float]]:
        """Per joint (m, b, k', largest |z|): joint j alone, m q'' + b q' = u held over the
        period, u = m a + b v - k' r with the count-difference velocity, i.e. PD with k_p =
        lam (k' + b), k_d = m lam + k' (poles -lam and -(k' + b)/m in continuous time); m the
        joint's least inertia, b = B_jj, k' = k (+ (rho/eps) (Y Y^T)_jj at rest for the robust
        law, inside its boundary layer)."""
        dt = self.robot.control_period
        dynamics, _, bounds = self._model(values)
        assert dynamics.damping is not None
        layer_gain = values['rho'] / values['epsilon'] if values['law'] == 'robust' else 0.0
        loops = []
        for j, (lam, k) in enumerate(zip(values['lam'], values['k'])):
            m, b = float(bounds.inertia[j]), float(dynamics.damping[j, j])
            gain = k + layer_gain * float(bounds.layer[j])
            radius = spectral_radius(sampled_pid_loop(
                np.array([[0.0, 1.0], [0.0, -b / m]]), np.array([[0.0], [1.0 / m]]), 0,
                lam * (gain + b), m * lam + gain, 0.0, dt))
            loops.append((m, b, gain, radius))
        return loops

    def analysis(self) -> list[str]:
        """Lines for ``robot-control analyze``: the per-joint poles and sampled |z|, the decay
        rate of V (§5.7) and, for the robust law, the ultimate bound (§5.7.1)."""
        v, dt = self.values, self.robot.control_period
        lines = [f'  passivity ({v["law"]}, §5.7{".1" if self.robust else ""}): '
                 "M r' + C r + (K + B) r = 0, r = q~' + Lambda q~; V of eq 88 decays at least "
                 f'as exp(-{self.decay_rate:.4g} t)']
        for name, lam, (m, b, gain, radius) in zip(self.robot.joint_names, self.lam,
                                                   self.sampled_loops(v)):
            lines.append(f"  {name}: poles -{lam:g} (Lambda) and -(k' + b)/m = "
                         f"-{(gain + b) / m:.4g} (k' = {gain:.4g}, b = {b:.4g}, least m = "
                         f'{m:.4g}); sampled every {dt:g} s: largest |z| = {radius:.4f}')
        if self.robust and self.ultimate_bound is not None:
            bound = self.ultimate_bound
            lines.append(f'  robust: rho = {self.rho:g}, eps = {self.epsilon:g}; delta = '
                         f'{bound.delta:.4g}, predicted ultimate radius of |e| = '
                         f'{bound.radius:.4g}, V ends below {bound.level:.4g} (errata 19)')
        return lines

    def update(self, measurement: Measurement, reference: ReferenceSample, dt: float
               ) -> np.ndarray:
        """One tick of eqs 83-86 (and 90 with delta_theta when robust)."""
        q, qd = self.joint_positions(measurement)
        dynamics = self.dynamics
        error, error_dot = q - reference.position, qd - reference.velocity
        v = reference.velocity - self.lam * error
        a = reference.acceleration - self.lam * error_dot
        r = error_dot + self.lam * error
        M = dynamics.mass_matrix(q)
        w_norm = delta_norm = 0.0
        if not self.robust:
            u = M @ a + dynamics.coriolis_matrix(q, qd) @ v + dynamics.gravity(q) \
                + self.damping @ v - self.k * r
        else:
            Y = self.regressor.matrix(q, qd, v, a)
            w = Y.T @ r
            delta_theta = theory.robust_correction(w, self.rho, self.epsilon)
            u = Y @ (self.theta_0 + delta_theta) - self.k * r
            w_norm, delta_norm = math.sqrt(w @ w), math.sqrt(delta_theta @ delta_theta)
        voltage, saturated = self.volts(u)
        lyapunov = 0.5 * r @ M @ r + error @ (self.lam * self.k * error)
        self.last_state = {
            'error': error, 'error_dot': error_dot, 'r': r, 'lyapunov': np.array([lyapunov]),
            'w_norm': np.array([w_norm]), 'delta_norm': np.array([delta_norm]), 'u': u,
            'voltage': voltage, 'saturated': saturated.astype(float)}
        return voltage
