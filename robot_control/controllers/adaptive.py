"""Adaptive control (notes §5.6, §5.7.2): the model's parameters estimated on line.

Both laws use the regressor Y(q, q', v, a) theta = M a + C(q, q') v + g + B v
(``robot_control.regressor``); the parameters not estimated keep the model's values, so
Y theta_hat = tau_known + Y_est theta_hat_est. With theta~ = theta_hat - theta:

- ``law: passivity`` (§5.7.2): v = q_d' - Lambda q~, a = q_d'' - Lambda q~', r = q~' + Lambda q~,
  u = Y(q, q', v, a) theta_hat - K r, and theta_hat' = -Gamma^-1 Y^T r (eq 95). No q'' and no
  M_hat^-1 are needed.
- ``law: inverse_dynamics`` (§5.6): a_q = q_d'' - K_0 q~ - K_1 q~', u = Y(q, q', q', a_q)
  theta_hat, and theta_hat' = -Gamma^-1 Phi^T B^T P e (eq 82) with Phi = M_hat^-1 Y(q, q', q',
  q'') (eq 78), e = (q~, q~'), B = [0; I] and A^T P + P A = -Q. q'' is the difference of two
  encoder velocities over the period (noisy: this law needs it, the passivity law does not).

Gamma^-1 = diag(adaptation_gain). The estimate is projected onto physical bounds after every step
(masses in [0, estimate.max_mass]; on a payload |m c| <= m estimate.max_offset), and under
the inverse dynamics law, which needs M_hat^-1, a step that would make M_hat(q) indefinite is
not taken; ``sigma`` (sigma-modification, towards the model's values)
and ``dead_zone`` (no adaptation while |e| is below it) guard against noise and the motor
dynamics the law does not model. A non-finite regressor freezes adaptation (counted in
``~/state``). theta_hat is in ``~/state`` by name (``theta_hat.tool.m``, ...), and
``reset()`` (the controller's ``~/reset`` service) returns it to the model's values.
"""

from __future__ import annotations

from typing import Any, Mapping

import numpy as np

from robot_control.analysis import multivariable as theory
from robot_control.controllers.multivariable import (ACCELERATION_GAINS, ALLOW_UNSTABLE,
                                                     MODEL_PARAMETERS, ModelBasedController)
from robot_control.dynamics import TOOL_BODY, RigidBodyDynamics
from robot_control.errors import ConfigError, GainError
from robot_control.controllers.passivity import least_joint_inertias
from robot_control.params import ParamSpec, table
from robot_control.references import REFERENCE_PARAMETERS
from robot_control.regressor import INERTIAL, Regressor
from robot_control.signals import Measurement, ReferenceSample

SLOTINE_LI_GAINS = (
    ParamSpec('lam', [20.0], '1/s', "Lambda = diag(lam) of v = q_d' - Lambda q~ (eq 84)",
              minimum=0.0, maximum=1e4, per_joint=True),
    ParamSpec('k', [5.0], 'N.m.s/rad', 'K = diag(k) of u = ... - K r (eq 83)', minimum=0.0,
              maximum=1e5, per_joint=True),
)


class AdaptiveController(ModelBasedController):
    """Adaptive inverse dynamics (eq 82) or passivity-based adaptive control (eq 95)."""

    NODE_NAME = 'adaptive_controller'
    INTEGRATED = ('theta_hat',)  # held while the drives override the law (Controller.step)
    PARAMETERS = table([
        ParamSpec('law', 'passivity', '', 'passivity: eq 95 (Slotine-Li); inverse_dynamics: '
                  'eq 82', choices=('passivity', 'inverse_dynamics')),
        *SLOTINE_LI_GAINS, *ACCELERATION_GAINS,
        ParamSpec('Q', [400.0, 1.0], '', 'inverse_dynamics: Q = diag(Q_q I, Q_v I) of '
                  'A^T P + P A = -Q', minimum=0.0, maximum=1e9, strict_minimum=True, length=2),
        ParamSpec('estimate', ['tool.m', 'tool.mc_x', 'tool.mc_y', 'tool.mc_z'], '',
                  "the regressor's parameters to estimate (the default: a payload's mass and "
                  "first moments at the tool), or ['all'] (the unidentifiable ones do not "
                  'move); `robot-control analyze` lists the names', runtime=False),
        ParamSpec('estimate.start', 'model', '', "theta_hat(0): the model's values, or zero "
                  '(nothing known)', choices=('model', 'zero'), runtime=False),
        ParamSpec('adaptation_gain', [1.0], '', 'Gamma^-1 = diag(adaptation_gain), one value '
                  'for every estimated parameter or one per parameter (in estimate order): '
                  'larger adapts faster; 0 = that estimate held (all 0: adaptation off, the '
                  'fixed-model law for an A/B run)', minimum=0.0, maximum=1e9),
        ParamSpec('sigma', 0.0, '1/s', "sigma-modification: theta_hat' gains "
                  '-sigma (theta_hat - theta_model)', minimum=0.0, maximum=1e3),
        ParamSpec('dead_zone', 0.0, 'rad', 'no adaptation while |q~| is below this',
                  minimum=0.0, maximum=10.0),
        ParamSpec('estimate.max_mass', 20.0, 'kg', 'projection: each estimated mass in '
                  '[0, max_mass]', minimum=0.0, maximum=1e4, strict_minimum=True),
        ParamSpec('estimate.max_offset', 0.5, 'm', 'projection: |m c| <= m max_offset per '
                  'axis (the center within this of the body frame)', minimum=0.0,
                  maximum=100.0),
        ALLOW_UNSTABLE, *MODEL_PARAMETERS, *REFERENCE_PARAMETERS,
    ])

    # -- gains ----------------------------------------------------------------------------
    def check(self, values: Mapping[str, Any]) -> None:
        """Gamma^-1 >= 0 (its range), one gain or one per estimated parameter; then Lambda,
        K (or K_0, K_1) and the error dynamics as sampled (ModelBasedController.check)."""
        if values['allow_unstable']:
            self.check_reach(values)
            return
        gains = values['adaptation_gain']
        estimated = len(self._estimated_columns(values, self._regressor_for_check()))
        if len(gains) not in (1, estimated):
            raise GainError(f'adaptation_gain: {len(gains)} values for {estimated} estimated '
                            'parameters (give one, or one per parameter)')
        super().check(values)

    def positive_gains(self, values: Mapping[str, Any]) -> tuple[tuple[str, str], ...]:
        """Lambda and K for the passivity law, K_0 and K_1 for inverse dynamics."""
        if values['law'] == 'inverse_dynamics':
            return super().positive_gains(values)
        return (('Lambda', 'lam'), ('K', 'k'))

    def check_sampled(self, values: Mapping[str, Any]) -> None:
        """Inverse dynamics: as ModelBasedController; passivity: the equivalent PD below."""
        if values['law'] == 'inverse_dynamics':
            super().check_sampled(values)
            return
        kp, kd = self._equivalent_pd(values)
        theory.check_sampled_error_dynamics('Slotine-Li', list(kp), list(kd),
                                            self.robot.joint_names, self.robot.control_period)

    def _equivalent_pd(self, values: Mapping[str, Any]) -> tuple[np.ndarray, np.ndarray]:
        """With the model exact, M r' + C r + (K + B) r = 0 (B v is compensated, B q' is
        not), so per joint q~'' = -(Lambda + (K + B)/m) q~' - ((K + B) Lambda / m) q~, with m
        the least inertia the joint sees (its fastest loop, as PassivityController checks)."""
        model = self._model_for_check()
        if getattr(self, '_inertia_of', (None,))[0] is not model:
            self._inertia_of = (model, least_joint_inertias(model, self.robot.n_joints)[2])
        inertia = self._inertia_of[1]
        assert model.damping is not None  # a rigid robot
        lam = np.asarray(values['lam'], float)
        k = np.asarray(values['k'], float) + np.diag(model.damping)
        return k * lam / inertia, lam + k / inertia

    def _regressor_for_check(self) -> Regressor:
        """The running regressor, or one of the model the checks use (built once)."""
        model = self._model_for_check()
        regressor = self.__dict__.get('regressor') or self.__dict__.get('_check_regressor')
        if regressor is None or regressor.dynamics is not model:
            regressor = self._check_regressor = Regressor(model, friction=True)
        return regressor

    @staticmethod
    def _estimated_columns(values: Mapping[str, Any], regressor: Regressor) -> np.ndarray:
        """The columns of ``estimate`` (ConfigError naming an unknown or repeated parameter,
        or none at all: a name twice would count its column twice in the model)."""
        names = list(values['estimate'])
        if names == ['all']:
            return np.arange(regressor.p)
        if not names:
            raise ConfigError("estimate: name at least one parameter (or ['all']); to "
                              'estimate nothing, set adaptation_gain: [0]')
        repeated = sorted({n for n in names if names.count(n) > 1})
        if repeated:
            raise ConfigError(f'estimate: {", ".join(repeated)} given more than once (each '
                              'parameter is estimated once)')
        return regressor.indices(names)

    def configure(self, values: Mapping[str, Any]) -> None:
        """The regressor and the estimated columns once; P of eq 80; the gains."""
        previous = getattr(self, 'regressor', None)
        super().configure(values)
        if previous is None or previous.dynamics is not self.dynamics:
            self.regressor = Regressor(self.dynamics, friction=True)
            columns = self._estimated_columns(values, self.regressor)
            payload = all(n.startswith(f'{TOOL_BODY}.') for n in
                          np.asarray(self.regressor.names)[columns])
            self.split = self.regressor.split(columns)
            self.state_names = {'theta_hat': list(self.split.names)}
            self.theta_model = self.regressor.true_parameters[columns].copy()
            if values['estimate.start'] == 'zero':
                self.theta_model[:] = 0.0
            names = self.split.names
            self._mass = np.array([n.endswith('.m') for n in names])
            # |m c| <= m r on the payload; with every parameter, a link's m is often not
            # identifiable (it stays where it starts) while its m c is, so no bound by m there
            self._offset_of = {i: names.index(n.rsplit('.', 1)[0] + '.m')
                               for i, n in enumerate(names)
                               if payload and n.rsplit('.', 1)[1] in INERTIAL[1:4]}
            self.theta_hat = self.theta_model.copy()
        n = self.robot.n_joints
        self.gamma = np.broadcast_to(np.asarray(values['adaptation_gain'], float),
                                     self.theta_hat.shape)
        self.lam = np.asarray(values['lam'], float)
        self.k = np.asarray(values['k'], float)
        q_q, q_v = values['Q']
        A = theory.error_dynamics(np.diag(self.kp), np.diag(self.kd))
        self.PB = theory.lyapunov_matrix(A, np.diag([q_q] * n + [q_v] * n))[:, n:]

    def reset_state(self) -> None:
        """theta_hat back to the model's values; no previous velocity (for q'')."""
        if hasattr(self, 'theta_model'):
            self.theta_hat = self.theta_model.copy()
        self._previous_qd: np.ndarray | None = None
        self.frozen_steps = 0

    # -- the law --------------------------------------------------------------------------
    def update(self, measurement: Measurement, reference: ReferenceSample, dt: float
               ) -> np.ndarray:
        """One tick: u from theta_hat, then theta_hat one Euler step along eq 95 or 82."""
        q, qd = self.joint_positions(measurement)
        values = self.values
        error, error_dot = q - reference.position, qd - reference.velocity
        if values['law'] == 'passivity':
            v = reference.velocity - self.lam * error
            a = reference.acceleration - self.lam * error_dot
            r = error_dot + self.lam * error
            known, Y = self.split(q, qd, v, a)
            u = known + Y @ self.theta_hat - self.k * r
            rate = -self.gamma * (Y.T @ r)
            extra = {'r': r}
        else:
            a_q = reference.acceleration - self.kp * error - self.kd * error_dot
            known, Y = self.split(q, qd, qd, a_q)
            u = known + Y @ self.theta_hat
            qdd = (qd - self._previous_qd) / dt if self._previous_qd is not None \
                else np.zeros_like(qd)
            _, Y_measured = self.split(q, qd, qd, qdd)
            M_hat = self._mass_matrix(q, self.theta_hat)
            phi = np.linalg.solve(M_hat, Y_measured)  # eq 78
            rate = -self.gamma * (phi.T @ (self.PB.T @ np.concatenate(
                [error, error_dot])))
            extra = {'a_q': a_q}
        self._previous_qd = qd.copy()
        self._adapt(q, rate, error, dt)
        voltage, saturated = self.volts(u)
        self.last_state = {'error': error, 'error_dot': error_dot, **extra,
                           'theta_hat': self.theta_hat.copy(), 'voltage': voltage,
                           'saturated': saturated.astype(float),
                           'frozen_steps': np.array([float(self.frozen_steps)])}
        return voltage

    def _adapt(self, q: np.ndarray, rate: np.ndarray, error: np.ndarray, dt: float) -> None:
        """theta_hat += dt rate (+ sigma-modification), projected; frozen on a non-finite
        rate, inside the dead zone, or where M_hat would stop being positive definite."""
        values = self.values
        if not np.isfinite(rate).all():
            self.frozen_steps += 1
            return
        if np.linalg.norm(error) < values['dead_zone']:
            return
        rate = rate - values['sigma'] * (self.theta_hat - self.theta_model)
        candidate = self._projected(self.theta_hat + dt * rate)
        if values['law'] == 'inverse_dynamics':  # eq 78 needs M_hat^-1
            try:
                np.linalg.cholesky(self._mass_matrix(q, candidate))
            except np.linalg.LinAlgError:
                self.frozen_steps += 1
                return
        self.theta_hat = candidate

    def _projected(self, theta: np.ndarray) -> np.ndarray:
        """Masses in [0, max_mass]; each first moment within mass * max_offset."""
        values = self.values
        theta = theta.copy()
        theta[self._mass] = np.clip(theta[self._mass], 0.0, values['estimate.max_mass'])
        for i, mass in self._offset_of.items():
            bound = theta[mass] * values['estimate.max_offset']
            theta[i] = np.clip(theta[i], -bound, bound)
        return theta

    def _mass_matrix(self, q: np.ndarray, theta_est: np.ndarray) -> np.ndarray:
        """M_hat(q) with the estimate: the columns of Y(q, 0, 0, e_j) minus gravity."""
        n = self.robot.n_joints
        zero = np.zeros(n)
        g_known, g_est = self.split(q, zero, zero, zero)
        gravity = g_known + g_est @ theta_est
        columns = []
        for j in range(n):
            known, Y = self.split(q, zero, zero, np.eye(n)[j])
            columns.append(known + Y @ theta_est - gravity)
        return np.column_stack(columns)

    def true_values(self) -> np.ndarray:
        """The estimated parameters as the robot description itself has them -- the plant's
        truth, without the model's edits: for plots next to theta_hat; the law never uses it."""
        truth = Regressor(RigidBodyDynamics(self.robot), friction=True).true_parameters
        return truth[self.split.estimated]

    @property
    def estimated_names(self) -> list[str]:
        """What theta_hat holds, in order (e.g. 'tool.m', 'tool.mc_x', ...)."""
        return self.split.names

