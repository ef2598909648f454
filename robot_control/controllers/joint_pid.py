"""Independent joint P/PD/PID with feedforward and anti-windup (notes section 3.4-3.8).

Motor-shaft units, as in eq 16: theta = r q, u = K_m V / R [N.m] (``gains_at: joint`` takes the
gains at the joint instead, r^2 x these; ``design.omega_n`` / ``design.zeta`` design them through
design_pd / design_pid on the nominal model; ``~/state`` shows both sides). Per joint:

    e = theta_d - theta                                   (errata 5: e_ss = +D/k_p)
    u = k_p e + I + k_d D + u_ff,   D = -theta' (on measurement) or e' (on error)
    I = integral of k_i e                                 (stored, so k_i changes are bumpless)
    u_ff = J theta_d'' + B theta_d'                       (F = 1/G, eqs 36-38, errata 9)
    V = sat(R u / K_m, +-V_max)

Anti-windup: ``clamping`` bounds I to +-integral_limit, ``conditional`` stops integrating while
the output is saturated in the direction of the error, ``back_calculation`` feeds
k_t (u_sat - u) back into the integrator. Whatever the strategy, the integral is frozen on a
joint whose last output was not what the drive applied (``measurement.voltage``: e-stop,
watchdog, a rejected command, the current limit): ``overridden`` in the state. A gain set is
refused when the nominal closed loop is unstable (Routh-Hurwitz: k_p > 0, B + k_d > 0,
0 < k_i < k_p (B + k_d) / J, eq 30 and errata 8; the 4th/5th-order loop on a flexible joint),
unless ``allow_unstable`` is true.
"""

from __future__ import annotations

from typing import Any, Mapping

import numpy as np

from robot_control import analysis
from robot_control.controllers.base import Controller
from robot_control.errors import GainError
from robot_control.joint_model import (FlexibleJointModel, ReducedJointModel,
                                       flexible_joint_model, reduced_joint_models)
from robot_control.params import ParamSpec, table
from robot_control.references import REFERENCE_PARAMETERS
from robot_control.signals import Measurement, ReferenceSample

ANTI_WINDUP = ('none', 'clamping', 'conditional', 'back_calculation')

PID_PARAMETERS = table([
    ParamSpec('k_p', [0.003], 'N.m/rad', 'proportional gain (motor shaft, eq 18)',
              minimum=0.0, maximum=1e3, per_joint=True),
    ParamSpec('k_d', [0.0], 'N.m.s/rad', 'derivative gain (motor shaft, eq 23)', minimum=0.0,
              maximum=1e2, per_joint=True),
    ParamSpec('k_i', [0.0], 'N.m/(rad.s)', 'integral gain (eq 26); 0 = P/PD', minimum=0.0,
              maximum=1e5, per_joint=True),
    ParamSpec('derivative_on', 'measurement', '', 'derivative of -theta (no kick on steps) or '
              'of the error (needed for exact feedforward tracking)',
              choices=('measurement', 'error')),
    ParamSpec('derivative_filter_cutoff', 0.0, 'Hz', 'first-order low-pass on the derivative '
              'term (0 = none)', minimum=0.0, maximum=1e5),
    ParamSpec('anti_windup', 'clamping', '', 'integrator anti-windup strategy',
              choices=ANTI_WINDUP),
    ParamSpec('integral_limit', [0.0], 'N.m', 'clamp of I for anti_windup=clamping '
              '(0 = the torque K_m V_max / R)', minimum=0.0, maximum=1e3, per_joint=True),
    ParamSpec('back_calculation_gain', 100.0, '1/s', 'k_t of back-calculation anti-windup',
              minimum=0.0, maximum=1e6),
    ParamSpec('feedforward', False, '', "add u_ff = J theta_d'' + B theta_d' (eq 36-38)"),
    ParamSpec('feedback', 'joint', '', 'which encoder closes the loop: the joint (link side) '
              'or the motor (differs only on a flexible joint)', choices=('joint', 'motor'),
              runtime=False),
    ParamSpec('allow_unstable', False, '', 'accept gains the stability check refuses'),
    ParamSpec('gains_at', 'motor', '', "the side k_p, k_d, k_i are given at: the motor shaft "
              "(the notes' eq 16 form, N.m per motor rad) or the joint (N.m of joint torque per "
              'joint rad = r^2 x the motor-shaft gain)', choices=('motor', 'joint')),
    ParamSpec('design.omega_n', [0.0], 'rad/s', 'design the gains instead: the closed-loop '
              'natural frequency per joint (0 = use k_p, k_d, k_i as given)', minimum=0.0,
              maximum=1e5, per_joint=True),
    ParamSpec('design.zeta', [1.0], '', 'design: the damping ratio per joint', minimum=0.0,
              maximum=100.0, strict_minimum=True, per_joint=True),
    ParamSpec('design.integral', False, '', 'design: PID (a third pole at -pole_ratio omega_n, '
              'design_pid) instead of PD (design_pd)'),
    ParamSpec('design.pole_ratio', 1.0, '', "design: the integral's pole at -pole_ratio "
              'omega_n', minimum=0.0, maximum=100.0, strict_minimum=True),
    ParamSpec('model.inertia', [], 'kg.m^2', 'nominal J at the motor shaft ([] = from the '
              'robot: J_m + J_l / r^2)', minimum=0.0, per_joint=True),
    ParamSpec('model.damping', [], 'N.m.s/rad', 'nominal B at the motor shaft ([] = from the '
              'robot: B_m + K_b K_m / R + B_l / r^2)', minimum=0.0, per_joint=True),
    *REFERENCE_PARAMETERS,
])


class JointPID(Controller):
    """Per-joint PID in the notes' units, output in volts."""

    NODE_NAME = 'joint_pid_controller'
    PARAMETERS = PID_PARAMETERS
    STATE_FIELDS = ('error', 'integral', 'feedforward', 'voltage', 'saturated', 'overridden',
                    'k_p', 'k_d', 'k_i', 'k_p_joint', 'k_d_joint', 'k_i_joint')
    INTEGRATED = ('integral',)
    FREEZE_PER_JOINT = True  # one loop per joint: only an overridden joint's integral holds

    def __init__(self, robot, parameters=None) -> None:
        self._robot_models = reduced_joint_models(robot)
        self._flexible: FlexibleJointModel | None = (
            flexible_joint_model(robot) if robot.spring_stiffness > 0 else None)
        super().__init__(robot, parameters)

    # -- gains ------------------------------------------------------------------------------
    def nominal_models(self, values: Mapping[str, Any]) -> list[ReducedJointModel]:
        """The eq-16 models used for feedforward and the stability check."""
        models = []
        for j, model in enumerate(self._robot_models):
            inertia = values['model.inertia'][j] if values['model.inertia'] else model.inertia
            damping = values['model.damping'][j] if values['model.damping'] else model.damping
            models.append(ReducedJointModel(inertia, damping, model.gear_ratio,
                                            model.torque_per_volt))
        return models

    def gains(self, values: Mapping[str, Any]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(k_p, k_d, k_i) at the motor shaft, as the law runs them: designed from
        ``design.omega_n`` / ``design.zeta`` on the nominal model where omega_n > 0
        (design_pd, or design_pid with ``design.integral``), else as given (divided by r^2
        when ``gains_at`` is the joint)."""
        k_p = np.asarray(values['k_p'], float)
        k_d = np.asarray(values['k_d'], float)
        k_i = np.asarray(values['k_i'], float)
        if values['gains_at'] == 'joint':
            r2 = np.array([m.gear_ratio**2 for m in self._robot_models])
            k_p, k_d, k_i = k_p / r2, k_d / r2, k_i / r2
        omega = values['design.omega_n']
        if not any(w > 0 for w in omega):
            return k_p, k_d, k_i
        k_p, k_d, k_i = k_p.copy(), k_d.copy(), k_i.copy()
        for j, model in enumerate(self.nominal_models(values)):
            if omega[j] > 0:
                zeta = values['design.zeta'][j]
                if values['design.integral']:
                    k_p[j], k_d[j], k_i[j] = analysis.design_pid(
                        model.inertia, model.damping, omega[j], zeta, values['design.pole_ratio'])
                else:
                    (k_p[j], k_d[j]), k_i[j] = analysis.design_pd(
                        model.inertia, model.damping, omega[j], zeta), 0.0
        return k_p, k_d, k_i

    def check(self, values: Mapping[str, Any]) -> None:
        """Routh-Hurwitz on the nominal loop of every joint (refuses with the violated bound)."""
        if values['allow_unstable']:
            return
        overridden = bool(values['model.inertia'] or values['model.damping'])
        gains = self.gains(values)
        for j, model in enumerate(self.nominal_models(values)):
            k_p, k_d, k_i = gains[0][j], gains[1][j], gains[2][j]
            prefix = f'{self.robot.joint_names[j]}: ' if self.robot.n_joints > 1 else ''
            try:
                if self._flexible is not None and not overridden:
                    self._check_flexible(values, k_p, k_d, k_i)
                else:
                    analysis.check_pid_stable(model.inertia, model.damping, k_p, k_d, k_i)
                    self._check_sampled(model, k_p, k_d, k_i, values)
            except GainError as error:
                raise GainError(f'{prefix}{error} (set allow_unstable to override)') from None

    @staticmethod
    def sampled_loop(model: ReducedJointModel, k_p: float, k_d: float, k_i: float,
                     dt: float, cutoff: float) -> np.ndarray:
        """The digital loop on the eq-16 model exactly as ``update`` runs it (x_k+1 = Phi x_k)."""
        A = np.array([[0.0, 1.0], [0.0, -model.damping / model.inertia]])
        B = np.array([[0.0], [1.0 / model.inertia]])
        return analysis.sampled_pid_loop(A, B, 0, k_p, k_d, k_i, dt, cutoff)

    def _refuse_unstable_sampling(self, phi: np.ndarray, gains: str, continuous: str,
                                  dt: float) -> None:
        radius = analysis.spectral_radius(phi)
        if radius >= 1.0:
            raise GainError(f'{gains} pass Routh-Hurwitz ({continuous}) but the loop sampled '
                            f"every {dt:g} s (the plant's control period) is unstable "
                            f'(largest |z|={radius:.6g})')

    def _check_sampled(self, model: ReducedJointModel, k_p: float, k_d: float, k_i: float,
                       values: Mapping[str, Any]) -> None:
        """Routh assumes continuous time; the loop runs at the plant's control period. Check
        |z| < 1 too."""
        dt = self.robot.control_period
        phi = self.sampled_loop(model, k_p, k_d, k_i, dt, values['derivative_filter_cutoff'])
        bound = analysis.pid_stability_bound(model.inertia, model.damping, k_p, k_d)
        self._refuse_unstable_sampling(phi, f'k_p={k_p:g}, k_d={k_d:g}, k_i={k_i:g}',
                                       f'k_p(B+k_d)/J={bound:g}', dt)

    def _check_flexible(self, values: Mapping[str, Any], k_p: float, k_d: float,
                        k_i: float) -> None:
        """The loop around eqs 47-50, gains moved to the link side (x r^2): Routh, then sampled."""
        flex = self._flexible
        assert flex is not None  # only called for a flexible joint
        A, B = analysis.flexible_joint_ss(*flex.arguments)
        B = B.reshape(-1, 1)
        r2 = flex.gear_ratio**2
        row = 2 if values['feedback'] == 'motor' else 0
        position = np.zeros((1, 4))
        position[0, row] = 1.0
        rate = np.roll(position, 1, axis=1)
        closed = A - B @ (r2 * (k_p * position + k_d * rate))
        if k_i > 0:
            closed = np.block([[closed, r2 * k_i * B], [-position, np.zeros((1, 1))]])
        result = analysis.routh_hurwitz(np.poly(closed))
        where = 'motor' if row == 2 else 'load'
        gains = f'k_p={k_p:g}, k_d={k_d:g}, k_i={k_i:g}'
        if not result.is_hurwitz:
            raise GainError(f'PD/PID on the {where} angle of the flexible joint is unstable '
                            f'for {gains}: {result.reason}')
        dt = self.robot.control_period
        phi = analysis.sampled_pid_loop(A, B, row, r2 * k_p, r2 * k_d, r2 * k_i, dt,
                                        values['derivative_filter_cutoff'])
        self._refuse_unstable_sampling(phi, f'PD/PID on the {where} angle, {gains},',
                                       'the 4th-order flexible-joint loop', dt)

    def configure(self, values: Mapping[str, Any]) -> None:
        """Per-tick arrays."""
        models = self.nominal_models(values)
        self.gear = np.array([m.gear_ratio for m in models])
        self.torque_per_volt = np.array([m.torque_per_volt for m in models])
        self.inertia = np.array([m.inertia for m in models])
        self.damping = np.array([m.damping for m in models])
        self.k_p, self.k_d, self.k_i = self.gains(values)
        r2 = self.gear**2
        # what the law runs with, at the motor shaft and at the joint (r^2 x), in ~/state
        self.gain_state = {'k_p': self.k_p, 'k_d': self.k_d, 'k_i': self.k_i,
                           'k_p_joint': r2 * self.k_p, 'k_d_joint': r2 * self.k_d,
                           'k_i_joint': r2 * self.k_i}
        self.torque_limit = self.robot.voltage_limits * self.torque_per_volt
        limit = np.asarray(values['integral_limit'], float)
        self.integral_limit = np.where(limit > 0, limit, self.torque_limit)
        names = self.robot.motor_joint_names if values['feedback'] == 'motor' \
            else self.robot.joint_names
        self.feedback_index = np.array([self.robot.measured_names.index(n) for n in names])
        cutoff = values['derivative_filter_cutoff']
        self._filter_cutoff = cutoff

    def reset_state(self) -> None:
        """Zero integrator and derivative filter."""
        n = self.robot.n_joints
        self.integral = np.zeros(n)
        self.derivative = np.zeros(n)
        self._filter_primed = False

    # -- the law ----------------------------------------------------------------------------
    def update(self, measurement: Measurement, reference: ReferenceSample, dt: float
               ) -> np.ndarray:
        """One tick: volts for [t_k, t_k+1)."""
        v = self.values
        r = self.gear
        theta = r * measurement.position[self.feedback_index]
        theta_dot = r * measurement.velocity[self.feedback_index]
        theta_d, theta_d_dot = r * reference.position, r * reference.velocity
        error = theta_d - theta
        raw = (theta_d_dot - theta_dot) if v['derivative_on'] == 'error' else -theta_dot
        if self._filter_cutoff > 0 and self._filter_primed:
            alpha = 1.0 - np.exp(-2 * np.pi * self._filter_cutoff * dt)
            self.derivative = self.derivative + alpha * (raw - self.derivative)
        else:
            self.derivative = raw
            self._filter_primed = True
        feedforward = (self.inertia * r * reference.acceleration + self.damping * theta_d_dot
                       if v['feedforward'] else np.zeros_like(error))
        torque = self.k_p * error + self.integral + self.k_d * self.derivative + feedforward
        voltage = torque / self.torque_per_volt
        applied = self.saturate(voltage)
        self._wanted = voltage  # (before the limits: what bumpless_start balances)
        saturated = applied != voltage
        self._integrate(error, torque, applied * self.torque_per_volt, saturated, dt)
        self.last_state = {'error': error, 'integral': self.integral.copy(),
                           'feedforward': feedforward, 'voltage': applied,
                           'saturated': saturated.astype(float),
                           'overridden': self.override.astype(float), **self.gain_state}
        return applied

    def bumpless_start(self, measurement: Measurement, output: np.ndarray) -> np.ndarray:
        """The classic bumpless transfer: the integral takes the difference between the
        applied voltage and the law's output (its error is zero at the switch, so I = what
        the drive applied less the derivative and feedforward terms). A joint without an
        integral (k_i = 0), or the part beyond the clamp of anti_windup=clamping, goes to the
        base class's fading transfer offset."""
        applied = np.asarray(measurement.voltage, dtype=float)
        wanted = self.integral + (applied - self._wanted) * self.torque_per_volt
        if self.values['anti_windup'] == 'clamping':
            wanted = np.clip(wanted, -self.integral_limit, self.integral_limit)
        integral = np.where(self.k_i > 0, wanted, self.integral)
        output = self.saturate((self._wanted * self.torque_per_volt + integral - self.integral)
                               / self.torque_per_volt)
        self.integral = integral
        self.last_state['integral'] = integral.copy()
        self.last_state['voltage'] = output
        return super().bumpless_start(measurement, output)

    def _integrate(self, error: np.ndarray, torque: np.ndarray, torque_applied: np.ndarray,
                   saturated: np.ndarray, dt: float) -> None:
        strategy = self.values['anti_windup']
        increment = self.k_i * error * dt
        if strategy == 'clamping':
            self.integral = np.clip(self.integral + increment, -self.integral_limit,
                                    self.integral_limit)
        elif strategy == 'conditional':
            pushing = saturated & (np.sign(error) == np.sign(torque))
            self.integral = self.integral + np.where(pushing, 0.0, increment)
        elif strategy == 'back_calculation':
            gain = self.values['back_calculation_gain']
            self.integral = self.integral + increment + gain * (torque_applied - torque) * dt
        else:
            self.integral = self.integral + increment
