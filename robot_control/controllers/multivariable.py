"""Multivariable control (notes §5.1-5.5): PD and PD + gravity compensation, inverse dynamics in
joint and task space, robust inverse dynamics -- on the model of eq 55 that Pinocchio builds
from the MJCF the plant runs (made wrong on purpose with ``model.*``).

Eq 55: M(q) q'' + C(q, q') q' + B q' + g(q) = u, with u_k = r_k (K_m,k / R_k) V_k and
B = diag(r^2 (B_m + K_b K_m / R)) + the joints' own damping. The motor inversion
V = R u / (r K_m) -- equivalently R tau / (K_m r) + K_b r q' for the torque tau the motor
delivers -- neglects the inductance: the current lags the voltage by L/R = 0.11 ms on the
RE 25, a ninth of a 1 ms period (test_multivariable measures what that costs). Saturation at
+-V_max is reported in ``~/state``. Chapter 5's convention: q~ = q - q_d, e = (q~, q~').
"""

from __future__ import annotations

from typing import Any, Mapping

import numpy as np

from robot_control.analysis import multivariable as theory
from robot_control.controllers.base import Controller, Desired
from robot_control.dynamics import RigidBodyDynamics
from robot_control.errors import ConfigError, GainError
from robot_control.params import ParamSpec, table
from robot_control.references import REFERENCE_PARAMETERS, ReferenceSignal
from robot_control.signals import Measurement, ReferenceSample
from robot_control.task_space import TASK_AXES, TASK_PARAMETERS, TaskTarget

MODEL_PARAMETERS = (
    ParamSpec('model.payload_error', 0.0, 'kg', "mass the model adds at the tool beyond the "
              "plant's (negative: a payload the model does not know)", minimum=-100.0,
              maximum=100.0, runtime=False),
    ParamSpec('model.mass_scale', 1.0, '', 'factor on every link mass and inertia of the model',
              minimum=0.01, maximum=100.0, runtime=False),
)
PD_GAINS = (
    ParamSpec('kp', [50.0], 'N.m/rad', 'K_P = diag(kp), joint side, in the units of u (eq 55)',
              minimum=0.0, maximum=1e6, per_joint=True),
    ParamSpec('kd', [2.0], 'N.m.s/rad', 'K_D = diag(kd)', minimum=0.0, maximum=1e5,
              per_joint=True),
)
ACCELERATION_GAINS = (
    ParamSpec('kp', [400.0], '1/s^2', "K_P = diag(kp) of a_q = q_d'' - K_P q~ - K_D q~' "
              '(omega^2 for critical damping)', minimum=0.0, maximum=1e7, per_joint=True),
    ParamSpec('kd', [40.0], '1/s', 'K_D = diag(kd) (2 omega)', minimum=0.0, maximum=1e5,
              per_joint=True),
)
ALLOW_UNSTABLE = ParamSpec('allow_unstable', False, '', 'accept gains the checks refuse')


class ModelBasedController(Controller):
    """What every chapter-5 law shares: the model, B, the motor inversion, the gain checks."""

    def model(self, values: Mapping[str, Any]) -> RigidBodyDynamics:
        """The model ``model.*`` describe (read-only, so built once per pair), refused unless
        the robot is rigid."""
        key = (values['model.payload_error'], values['model.mass_scale'])
        models = self.__dict__.setdefault('_models_by_key', {})
        if key not in models:
            dynamics = RigidBodyDynamics(self.robot, *key)
            if not dynamics.rigid or dynamics.damping is None:
                raise ConfigError(f'{self.NODE_NAME}: robot {self.robot.name!r} is not rigid '
                                  '(eq 55 needs q = the link joints)')
            models[key] = dynamics
        return models[key]

    def configure(self, values: Mapping[str, Any]) -> None:
        """The model, the inversion's per-motor gains, K_P and K_D."""
        self.configure_model(values)
        self.kp = np.asarray(values['kp'], float)
        self.kd = np.asarray(values['kd'], float)

    def configure_model(self, values: Mapping[str, Any]) -> None:
        """The model (built once: model.* are read-only) and the inversion's per-motor gains."""
        self.dynamics = self.model(values)
        assert self.dynamics.damping is not None  # model() refuses a robot that is not rigid
        self.damping: np.ndarray = self.dynamics.damping
        self.input_per_volt = np.array([m.gear_ratio * m.torque_per_volt()
                                        for m in self.robot.motors])

    def positive_gains(self, values: Mapping[str, Any]) -> tuple[tuple[str, str], ...]:
        """(label, parameter) of the diagonal gains that must be positive definite."""
        return (('K_P', 'kp'), ('K_D', 'kd'))

    def check(self, values: Mapping[str, Any]) -> None:
        """The reference inside the joint limits (check_reach); the diagonal gains positive
        definite; the error dynamics stable sampled at the plant's period."""
        self.check_reach(values)
        if values['allow_unstable']:
            return
        for label, name in self.positive_gains(values):
            theory.check_positive_definite(label, values[name], self.robot.joint_names)
        self.check_sampled(values)

    def check_reach(self, values: Mapping[str, Any]) -> None:
        """GainError when the built-in joint reference leaves a joint's limits (the MJCF's
        ranges) or a task target is out of the arm's reach: nothing the model can tell is
        unreachable runs (allow_unstable does not lift this; it is no stability rule)."""
        model = self._model_for_check()
        if 'target.type' in values and values.get('space', 'task') == 'task':
            TaskTarget.check_reach(model, values)
            return
        low, high = ReferenceSignal(values).extremes()
        limits = model.joint_limits()
        for j, name in enumerate(self.robot.joint_names):
            if name in limits:
                lower, upper = limits[name]
                if low[j] < lower or high[j] > upper:
                    raise GainError(f'the reference takes {name} to [{low[j]:g}, {high[j]:g}] '
                                    f'rad, outside its limits [{lower:g}, {upper:g}]')

    def check_sampled(self, values: Mapping[str, Any]) -> None:
        """The per-joint error dynamics q~'' + K_D q~' + K_P q~ = 0, as sampled."""
        theory.check_sampled_error_dynamics('inverse dynamics', values['kp'], values['kd'],
                                            self.robot.joint_names, self.robot.control_period)

    def _model_for_check(self) -> RigidBodyDynamics:
        """The running model, or before configure the nominal one (built once)."""
        model = getattr(self, 'dynamics', None)
        if model is None:
            model = self.__dict__.get('_nominal')
            if model is None:
                model = self._nominal = RigidBodyDynamics(self.robot)
        return model

    def volts(self, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """V = R u / (r K_m) per motor, saturated at +-V_max; (volts, saturated mask)."""
        wanted = u / self.input_per_volt
        applied = self.saturate(wanted)
        return applied, applied != wanted

    def inverse_dynamics(self, q: np.ndarray, qd: np.ndarray, a_q: np.ndarray, hold: float
                         ) -> np.ndarray:
        """u = M_hat a_q + C_hat q' + B_hat (q' + h a_q) + g_hat (RNEA plus B of eq 55), h =
        ``hold``, the period the command is held over (0: a law evaluated in continuous time).

        B is cancelled with the velocity the joints will have over the hold interval, not the
        measured one: the encoder's count-difference velocity is half a period old at t_k and
        the command acts until t_k + h, so B q' alone lags by h -- an extra inertia h B the
        law would leave in (13 % on the impedance tool at 1 ms). The law asks for q'' = a_q,
        so q' + h a_q is that velocity, to first order in h."""
        return self.dynamics.inverse_dynamics(q, qd, a_q) + self.damping @ (qd + hold * a_q)

    def reset_state(self) -> None:
        """No state: these laws are static maps of the measurement and the reference."""


class GravityPD(ModelBasedController):
    """PD (§5.1) and PD + g_hat(q) (§5.2): u = -K_P q~ - K_D q' (+ g_hat(q))."""

    NODE_NAME = 'gravity_pd_controller'
    PARAMETERS = table([
        *PD_GAINS,
        ParamSpec('gravity_compensation', True, '', 'add g_hat(q) (§5.2); without it the arm '
                  'settles where K_P (q_d - q) = g(q)'),
        ALLOW_UNSTABLE, *MODEL_PARAMETERS, *REFERENCE_PARAMETERS,
    ])

    def check_sampled(self, values: Mapping[str, Any]) -> None:
        """Each joint's loop J_jj q'' + B_jj q' = u - K_P q~ - K_D q' as sampled, with J_jj the
        largest inverse inertia M^-1 at q = 0 (the most demanding)."""
        dt = self.robot.control_period
        model = self._model_for_check()  # before configure: one nominal model, built once
        stiffest = 1.0 / np.max(np.linalg.eigvalsh(np.linalg.inv(
            model.mass_matrix(np.zeros(self.robot.n_joints)))))
        damping = model.damping
        assert damping is not None  # a rigid robot (configure refuses others)
        for j, (p, d) in enumerate(zip(values['kp'], values['kd'])):
            b = damping[j, j] / stiffest
            radius = theory.spectral_radius(theory.sampled_pid_loop(
                np.array([[0.0, 1.0], [0.0, -b]]), np.array([[0.0], [1.0 / stiffest]]), 0, p,
                d, 0.0, dt))
            if radius >= 1.0:
                raise GainError(f'PD {self.robot.joint_names[j]}: kp={p:g}, kd={d:g} sampled '
                                f"every {dt:g} s (the plant's control period) are unstable "
                                f'(largest |z|={radius:.6g})')

    def update(self, measurement: Measurement, reference: ReferenceSample, dt: float
               ) -> np.ndarray:
        """One tick of eq 56-57's law."""
        q, qd = self.joint_positions(measurement)
        error = q - reference.position
        u = -self.kp * error - self.kd * qd
        gravity = self.dynamics.gravity(q) if self.values['gravity_compensation'] \
            else np.zeros_like(q)
        voltage, saturated = self.volts(u + gravity)
        self.last_state = {'error': error, 'gravity': gravity, 'u': u + gravity,
                           'voltage': voltage, 'saturated': saturated.astype(float)}
        return voltage


class InverseDynamics(ModelBasedController):
    """Inverse dynamics (computed torque) in joint space (§5.3) or task space (§5.4)."""

    NODE_NAME = 'inverse_dynamics_controller'
    PARAMETERS = table([
        ParamSpec('space', 'joint', '', 'joint: a_q = q_d'" - K_P q~ - K_D q~'; task: the same "
                  "law on the tool, a_q = J+ (a_x - J' q') (damped least squares)",
                  choices=('joint', 'task'), runtime=False),
        *ACCELERATION_GAINS, ALLOW_UNSTABLE, *MODEL_PARAMETERS, *REFERENCE_PARAMETERS,
        *TASK_PARAMETERS,
    ])

    def configure(self, values: Mapping[str, Any]) -> None:
        """The model, and the task target when in task space."""
        super().configure(values)
        self.task = TaskTarget(self.dynamics, values).keeping(getattr(self, 'task', None)) \
            if values['space'] == 'task' else None

    def check(self, values: Mapping[str, Any]) -> None:
        """Joint gains as the base checks them; in task space the task gains too."""
        super().check(values)
        if values['space'] == 'task' and not values['allow_unstable']:
            TaskTarget.check(values, self.robot.control_period)

    def update(self, measurement: Measurement, reference: ReferenceSample, dt: float
               ) -> np.ndarray:
        """u = M_hat a_q + C_hat q' + B_hat q' + g_hat with a_q from the joint or task law."""
        q, qd = self.joint_positions(measurement)
        if self.task is None:
            error, error_dot = q - reference.position, qd - reference.velocity
            a_q = reference.acceleration - self.kp * error - self.kd * error_dot
            state = {'error': error, 'error_dot': error_dot}
        else:
            a_q, state = self.task.joint_acceleration(measurement.time, q, qd)
        voltage, saturated = self.volts(self.inverse_dynamics(q, qd, a_q, dt))
        self.last_state = {**state, 'a_q': a_q, 'voltage': voltage,
                           'saturated': saturated.astype(float)}
        return voltage

    def desired(self, time: float, reference: ReferenceSample) -> Desired:
        """In task space the tool target (TaskTarget.desired), else the joint reference."""
        if self.task is None:
            return super().desired(time, reference)
        return Desired(TASK_AXES[:self.task.rows], ReferenceSample(*self.task.desired(time)),
                       np.zeros(0), 'world')

    def reset_state(self) -> None:
        """The task target starts again from the pose at the first tick."""
        task: TaskTarget | None = getattr(self, 'task', None)
        if task is not None:
            task.reset()

    @property
    def singularity_warning(self) -> str:
        """In task space, the first pass near a singularity (§5.4); '' when none."""
        task: TaskTarget | None = getattr(self, 'task', None)
        return task.singularity_warning if task is not None else ''

    @property
    def warning(self) -> str:
        """What a person should know (WARN in the node's status): the singularity warning."""
        return self.singularity_warning


class RobustInverseDynamics(ModelBasedController):
    """Robust inverse dynamics (§5.5): a_q = q_d'' - K_0 q~ - K_1 q~' + delta_a, delta_a of
    eq 69 (discontinuous) or eq 73 (boundary layer eps), rho of eq 71; M_hat of eq 72 on ask."""

    NODE_NAME = 'robust_controller'
    PARAMETERS = table([
        *ACCELERATION_GAINS,
        ParamSpec('law', 'continuous', '', 'discontinuous: eq 69; continuous: eq 73',
                  choices=('discontinuous', 'continuous')),
        ParamSpec('epsilon', 0.05, 'rad/s', 'boundary layer of eq 73 on |w| = |B^T P e|',
                  minimum=0.0, maximum=1e3, strict_minimum=True),
        ParamSpec('alpha', 0.0, '', '|E| = |M^-1 M_hat - I| bound (eq 70), < 1', minimum=0.0,
                  maximum=0.999),
        ParamSpec('gamma', [0.0, 0.0, 5.0], '', 'gamma_1..3 of eq 70: |eta| <= alpha|delta_a| '
                  '+ gamma_1|e| + gamma_2|e|^2 + gamma_3 [rad/s^2 per |e|, per |e|^2, rad/s^2]',
                  minimum=0.0, maximum=1e6, length=3),
        ParamSpec('Q', [400.0, 1.0], '', 'Q = diag(Q_q I, Q_v I) of A^T P + P A = -Q: weights '
                  'of the position and velocity errors', minimum=0.0, maximum=1e9,
                  strict_minimum=True, length=2),
        ParamSpec('constant_inertia', False, '', 'M_hat = 2/(M_upper + M_lower) I (eq 72), the '
                  'bounds of M^-1 sampled over the joint ranges of the model'),
        ALLOW_UNSTABLE, *MODEL_PARAMETERS, *REFERENCE_PARAMETERS,
    ])

    def check_sampled(self, values: Mapping[str, Any]) -> None:
        """The error dynamics as sampled, inside the boundary layer too, where delta_a =
        -(rho/eps) B^T P e adds (rho/eps) P_12 and (rho/eps) P_22 to K_0 and K_1 (rho at e = 0)."""
        super().check_sampled(values)
        if values['law'] != 'continuous':
            return
        q_q, q_v = values['Q']
        rho = theory.robust_bound(values['alpha'], values['gamma'], 0.0)
        for j, (k0, k1) in enumerate(zip(values['kp'], values['kd'])):
            P = theory.lyapunov_matrix(theory.error_dynamics(np.array([[k0]]), np.array([[k1]])),
                                       np.diag([q_q, q_v]))
            gain = rho / values['epsilon']
            theory.check_sampled_error_dynamics(
                f'robust (boundary layer rho/eps={gain:g})', [k0 + gain * P[0, 1]],
                [k1 + gain * P[1, 1]], [self.robot.joint_names[j]], self.robot.control_period)

    @staticmethod
    def layer(values: Mapping[str, Any]) -> float:
        """The boundary layer eps of eq 73, 0 for the discontinuous law (eq 69)."""
        return float(values['epsilon']) if values['law'] == 'continuous' else 0.0

    def configure(self, values: Mapping[str, Any]) -> None:
        """P from the Lyapunov equation; the constant M_hat when asked."""
        super().configure(values)
        n = self.robot.n_joints
        self.A = theory.error_dynamics(np.diag(self.kp), np.diag(self.kd))
        q_q, q_v = values['Q']  # > 0, like eps > 0 and alpha < 1: their declared ranges
        self.Q = np.diag([q_q] * n + [q_v] * n)
        self.P = theory.lyapunov_matrix(self.A, self.Q)
        self.PB = self.P[:, n:]  # P B with B = [0; I]
        # the ball of §5.5.1 is the boundary layer's: the discontinuous law (eq 69) has
        # V' <= -e^T Q e and no ball (it reported the continuous law's radius before)
        self._radius_per_sqrt_rho = theory.ultimate_bound(self.P, self.Q, 1.0,
                                                          self.layer(values))[1]
        self.inertia = None
        if values['constant_inertia']:
            samples = np.random.default_rng(0).uniform(-np.pi, np.pi, (64, n))
            lower, upper = theory.inverse_inertia_bounds(self.dynamics.mass_matrix, samples)
            self.inertia = theory.constant_inertia_estimate(lower, upper) * np.eye(n)

    def update(self, measurement: Measurement, reference: ReferenceSample, dt: float
               ) -> np.ndarray:
        """One tick of eqs 67-73."""
        q, qd = self.joint_positions(measurement)
        v = self.values
        error, error_dot = q - reference.position, qd - reference.velocity
        e = np.concatenate([error, error_dot])
        w = self.PB.T @ e
        norm_e = float(np.linalg.norm(e))
        rho = theory.robust_bound(v['alpha'], v['gamma'], norm_e)
        epsilon = self.layer(v)
        delta_a = theory.robust_correction(w, rho, epsilon)
        a_q = reference.acceleration - self.kp * error - self.kd * error_dot + delta_a
        if self.inertia is None:
            u = self.inverse_dynamics(q, qd, a_q, dt)
        else:
            u = self.inertia @ a_q + self.inverse_dynamics(q, qd, np.zeros_like(a_q), dt)
        voltage, saturated = self.volts(u)
        radius = self._radius_per_sqrt_rho * np.sqrt(rho)  # ultimate_bound, P fixed
        self.last_state = {
            'error': error, 'error_dot': error_dot, 'delta_a': delta_a,
            'w_norm': np.array([np.linalg.norm(w)]), 'rho': np.array([rho]),
            'boundary_layer': np.array([float(epsilon > 0 and np.linalg.norm(w) <= epsilon)]),
            'predicted_radius': np.array([radius]), 'error_norm': np.array([norm_e]),
            'voltage': voltage, 'saturated': saturated.astype(float)}
        return voltage
