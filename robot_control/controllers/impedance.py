"""Force and impedance control (notes §6-7, eqs 103-111; errata 23-25), pure.

Eq 103: M(q) q'' + C q' + B q' + g + J^T F_e = u, with F_e the wrench the robot exerts on the
environment (what sim_bridge's ``wrench`` reports, tared, filtered and turned to world axes
by ``WrenchFilter``). Every mode but ``admittance`` applies eq 104 with the force fed back,
a_f = F_e, and a_q = J+ (a_X - J' q') (eq 106), so that the tool obeys X'' = a_X (eq 109)
whatever it touches; the modes choose a_X, per axis of the compliance frame (world axes turned
by ``compliance_frame``), with e = X - X_d:

- ``impedance`` (§7.4, eq 111 as errata 24 corrects it): a_X = X_d'' - M_d^-1 (B_d e' + K_d e
  + F_e), so M_d e'' + B_d e' + K_d e = -F_e (eq 110 about the trajectory X_d). Against a wall of
  stiffness k_e and a target p beyond it the springs K_d and k_e act in series. M_d is also the
  apparent inertia the tool shows (Example 2: force feedback shapes it).
- ``admittance``: the wrench drives a reference, M_d d'' + B_d d' + K_d d = -F_e for the offset
  d of X_r = X_d + d (integrated exactly, zero-order hold), which a stiff task-space inverse
  dynamics loop (``task.kp_*``, ``task.kd_*``) tracks with no force feedback -- the form of
  most industrial arms.
- ``hybrid_impedance`` (§7.5): on an axis with ``selection`` 0 (a capacitive environment,
  Z_e(0) = inf) the robot is a Thevenin source F_d behind Z_r = M_d s + B_d (non-capacitive):
  M_d X'' + B_d X' = F_d - F_e, so F_e -> F_d; on an axis with ``selection`` 1 (an inertial or
  free environment) it is the impedance law above (Z_r = M_d s + B_d + K_d/s, non-inertial),
  so the motion follows X_d.
- ``hybrid_force_position`` (§6.3): S = diag(selection) in the compliance frame picks the
  free directions, where the tool tracks X_d with the task gains (the natural constraints
  there are forces, cancelled by the feedback); I - S the constrained ones, where force is
  regulated: M_d X'' + B_d X' = (F_d - F_e) + K_I int (F_d - F_e).
"""

from __future__ import annotations

from typing import Any, Mapping

import numpy as np
import pinocchio as pin
import scipy.linalg
import scipy.linalg.lapack

from robot_control.analysis import multivariable as theory
from robot_control.analysis.sampled import sampled_pid_loop
from robot_control.controllers.base import Desired
from robot_control.controllers.inputs import ServiceInput, TopicInput
from robot_control.controllers.multivariable import MODEL_PARAMETERS, ModelBasedController
from robot_control.errors import ConfigError, GainError
from robot_control.force_sensing import WrenchFilter
from robot_control.params import ParamSpec, table
from robot_control.references import REFERENCE_PARAMETERS
from robot_control.signals import Measurement, ReferenceSample
from robot_control.task_space import TASK_AXES, TASK_PARAMETERS, TaskTarget, quaternion_matrix

MODES = ('impedance', 'admittance', 'hybrid_impedance', 'hybrid_force_position')
AXES = ('x', 'y', 'z', 'rx', 'ry', 'rz')
SIX = 'per task axis x, y, z (translation) then rx, ry, rz (rotation)'

IMPEDANCE_PARAMETERS = (
    ParamSpec('mode', 'impedance', '', 'impedance: eq 111 with force feedback; admittance: '
              'the wrench moves the reference a stiff loop tracks; hybrid_impedance: force '
              'source on selection-0 axes, impedance on the others (§7.5); '
              'hybrid_force_position: force on selection-0 axes, position on the others',
              choices=MODES, runtime=False),
    ParamSpec('impedance.mass', [1.0, 1.0, 1.0, 0.05, 0.05, 0.05], 'kg | kg.m^2',
              f'M_d, the target inertia {SIX}', minimum=0.0, maximum=1e4, length=6),
    ParamSpec('impedance.damping', [40.0, 40.0, 40.0, 2.0, 2.0, 2.0], 'N.s/m | N.m.s/rad',
              f'B_d, the target damping {SIX}', minimum=0.0, maximum=1e6, length=6),
    ParamSpec('impedance.stiffness', [400.0, 400.0, 400.0, 20.0, 20.0, 20.0],
              'N/m | N.m/rad', f'K_d, the target stiffness {SIX} (>= 0; unused on force axes)',
              minimum=0.0, maximum=1e7, length=6),
    ParamSpec('selection', [1.0] * 6, '', f'diag of S {SIX} in the compliance frame: 1 = '
              'motion controlled (free), 0 = force controlled (naturally constrained); the '
              'hybrid modes only', minimum=0.0, maximum=1.0, length=6),
    ParamSpec('compliance_frame', [1.0, 0.0, 0.0, 0.0], '', 'orientation of the compliance '
              'frame in the world, unit quaternion w, x, y, z', minimum=-1.0, maximum=1.0,
              length=4),
    ParamSpec('force.target', [0.0] * 6, 'N | N.m', 'F_d, the wrench to exert on the '
              'environment on force axes (compliance frame; also ~/target_wrench)',
              minimum=-1e4, maximum=1e4, length=6),
    ParamSpec('force.integral_gain', [5.0] * 6, '1/s', 'K_I of hybrid_force_position on the '
              'force error', minimum=0.0, maximum=1e4, length=6),
    ParamSpec('force.integral_limit', 10.0, 'N', 'anti-windup: |K_I int (F_d - F_e)| at most '
              'this (the approach in free space winds the integral up)', minimum=0.0,
              maximum=1e4),
    ParamSpec('wrench.filter_cutoff', 0.0, 'Hz', 'first-order low-pass on the F/T reading '
              '(0 = none)', minimum=0.0, maximum=1e5),
    ParamSpec('wrench.tare_at_start', True, '', 'zero the F/T reading on the first tick '
              '(before contact; refused, with a warning, when the reading says the tool is '
              'in contact or wrench.offset is given); ~/tare zeroes it at any time'),
    ParamSpec('wrench.offset', [0.0] * 6, 'N | N.m', 'the F/T bias taken off every reading '
              '(force; moment, sensor frame): what a tare measured (~/tare and tare_at_start '
              'set it, so param get shows it; give it to a restarted node)',
              minimum=-1e4, maximum=1e4, length=6),
    ParamSpec('wrench.contact_force', 1.0, 'N', 'a reading above this |F| at the first tick '
              'means contact: tare_at_start refuses to tare there', minimum=0.0,
              maximum=1e4),
)


def _damping_only_radius(mass: float, damping: float, dt: float) -> float:
    """Largest |z| but the rigid-body pole z = 1 of X'' = -(B/M) X' sampled every ``dt``."""
    A = np.array([[0.0, 1.0], [0.0, 0.0]])
    poles = np.linalg.eigvals(sampled_pid_loop(A, np.array([[0.0], [1.0]]), 0, 0.0,
                                               damping / mass, 0.0, dt))
    rest = [abs(p) for p in poles if abs(p - 1.0) > 1e-9]
    return max(rest) if rest else 0.0


def admittance_transition(mass: np.ndarray, damping: np.ndarray, stiffness: np.ndarray,
                          dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Per axis, the exact zero-order-hold step of M d'' + B d' + K d = f: (Phi (n x 2 x 2),
    Gamma (n x 2)) with (d, d')_{k+1} = Phi (d, d')_k + Gamma f_k."""
    phis, gammas = [], []
    for m, b, k in zip(mass, damping, stiffness):
        augmented = np.zeros((3, 3))
        augmented[:2, :2] = [[0.0, 1.0], [-k / m, -b / m]]
        augmented[1, 2] = 1.0 / m
        step = scipy.linalg.expm(augmented * dt)
        phis.append(step[:2, :2])
        gammas.append(step[:2, 2])
    return np.array(phis), np.array(gammas)


def target_wrench_parameters(message: Any) -> dict[str, Any]:
    """``~/target_wrench`` (geometry_msgs/WrenchStamped) as the parameter ``force.target``:
    F_d on the compliance frame's axes; another frame_id is refused (ValueError)."""
    frame = message.header.frame_id
    if frame not in ('', 'world', 'compliance'):
        raise ValueError(f"frame_id {frame!r}: give F_d in the compliance frame ('' or "
                         "'compliance')")
    f, n = message.wrench.force, message.wrench.torque
    return {'force.target': [float(v) for v in (f.x, f.y, f.z, n.x, n.y, n.z)]}


class ImpedanceController(ModelBasedController):
    """Impedance, admittance, hybrid impedance and hybrid force/position control (§6-7)."""

    NODE_NAME = 'impedance_controller'
    # the admittance offset (d, d') and the force integral: held while the drives override
    INTEGRATED = ('offset', 'force_integral')
    INPUTS = (
        ServiceInput('~/tare', 'tare', 'F/T zeroed at the tick after t={t:.6f} s',
                     'zero the F/T reading at the next tick (its bias becomes wrench.offset)'),
        TopicInput('~/target_wrench', 'geometry_msgs/msg/WrenchStamped',
                   target_wrench_parameters, 'F_d (force.target) on the compliance axes'),
    )
    RESET_KEEPS = '; the tare (wrench.offset) is kept'
    PARAMETERS = table([
        *IMPEDANCE_PARAMETERS,
        ParamSpec('allow_unstable', False, '', 'accept gains the checks refuse'),
        *MODEL_PARAMETERS, *REFERENCE_PARAMETERS, *TASK_PARAMETERS,
    ])

    def __init__(self, robot: Any, parameters: Mapping[str, Any] | None = None) -> None:
        if not robot.has_ft_sensor:
            raise ConfigError(f'impedance_controller: robot {robot.name!r} has no F/T sensor '
                              '(ft_site)')
        self.started = False  # the first tick came (tare_at_start): not undone by a reset
        super().__init__(robot, parameters)

    # -- gains ---------------------------------------------------------------------------
    def _rows(self, values: Mapping[str, Any]) -> int:
        return 6 if values['task.orientation'] else 3

    def positive_gains(self, values: Mapping[str, Any]) -> tuple[tuple[str, str], ...]:
        """M_d and B_d must be positive definite (K_d >= 0 is its declared range)."""
        return (('M_d', 'impedance.mass'), ('B_d', 'impedance.damping'))

    def check(self, values: Mapping[str, Any]) -> None:
        """M_d, B_d > 0; S a projector; a unit compliance-frame quaternion; the target
        impedance (and in admittance and hybrid_force_position the task loop) stable as
        sampled at the plant's period."""
        rows = self._rows(values)
        selection = np.asarray(values['selection'], float)
        if not np.all((selection == 0.0) | (selection == 1.0)):
            raise GainError(f'selection={selection.tolist()} is not a selection matrix: S = '
                            'diag(selection) must be a projector (S^2 = S), entries 0 or 1')
        quaternion_matrix(values['compliance_frame'], 'compliance_frame')
        self.check_reach(values)
        if values['allow_unstable']:
            return
        labels = AXES[:rows]
        for label, name in self.positive_gains(values):
            theory.check_positive_definite(label, values[name][:rows], labels)
        dt = self.robot.control_period
        for j in range(rows):
            m, b = values['impedance.mass'][j], values['impedance.damping'][j]
            k = values['impedance.stiffness'][j]
            force_axis = values['mode'] in MODES[2:] and selection[j] == 0.0
            if k > 0.0 and not force_axis:
                theory.check_sampled_error_dynamics('target impedance (K_d/M_d, B_d/M_d)',
                                                    [k / m], [b / m], [labels[j]], dt)
            elif _damping_only_radius(m, b, dt) >= 1.0:
                raise GainError(f'target impedance {labels[j]}: B_d/M_d={b / m:g} 1/s sampled '
                                f'every {dt:g} s is unstable')
        if values['mode'] in ('admittance', 'hybrid_force_position'):
            TaskTarget.check(values, dt)

    def configure(self, values: Mapping[str, Any]) -> None:
        """The model, the task target, the per-axis arrays, the admittance step."""
        self.configure_model(values)
        rows = self.rows = self._rows(values)
        self.task = TaskTarget(self.dynamics, values).keeping(getattr(self, 'task', None))
        self.mass = np.asarray(values['impedance.mass'][:rows], float)
        self.damping_d = np.asarray(values['impedance.damping'][:rows], float)
        self.stiffness = np.asarray(values['impedance.stiffness'][:rows], float)
        self.free = np.asarray(values['selection'][:rows], float)
        self.force_target = np.asarray(values['force.target'][:rows], float)
        self.integral_gain = np.asarray(values['force.integral_gain'][:rows], float)
        frame = quaternion_matrix(values['compliance_frame'], 'compliance_frame')
        self.frame = scipy.linalg.block_diag(frame, frame)[:rows, :rows] if rows == 6 \
            else frame
        # the world's axes (the default): R_c^T x = x, so the products with R_c are skipped
        self.rotated = not np.array_equal(self.frame, np.eye(rows))
        self.phi, self.gamma = admittance_transition(self.mass, self.damping_d,
                                                     self.stiffness, self.robot.control_period)
        # per tick, what these parameters fix: the columns of the admittance step, 1 - S,
        # the windup limit, and the reported desired wrench and apparent stiffness
        self.phi_columns = tuple(self.phi[:, i, j].copy() for i in (0, 1) for j in (0, 1))
        self.gamma_columns = (self.gamma[:, 0].copy(), self.gamma[:, 1].copy())
        hybrid = values['mode'] in MODES[2:]
        self.constrained = 1.0 - self.free
        self.integral_limit = values['force.integral_limit'] / np.maximum(self.integral_gain,
                                                                          1e-12)
        self.desired_wrench = self.force_target * (1.0 - self.free if hybrid else 0.0)
        stiffness = self.stiffness.copy()
        if values['mode'] == 'hybrid_force_position':
            stiffness = np.where(self.free == 1.0, np.inf, 0.0)
        self.apparent_stiffness = np.where(self.free == 1.0, stiffness, 0.0) if hybrid \
            else stiffness
        # flat index of the upper-triangle twin of each entry (i, j) of an n x n matrix
        rows_n, columns_n = np.indices((self.dynamics.nv,) * 2)
        self.symmetric = np.minimum(rows_n, columns_n) * self.dynamics.nv \
            + np.maximum(rows_n, columns_n)
        self.kp_task = np.array([values['task.kp_position']] * 3
                                + [values['task.kp_orientation']] * 3)[:rows]
        self.kd_task = np.array([values['task.kd_position']] * 3
                                + [values['task.kd_orientation']] * 3)[:rows]
        if getattr(self, 'sensor', None) is None:
            self.sensor = WrenchFilter(values['wrench.filter_cutoff'], self.robot.control_period)
        else:  # a new cutoff keeps the bias and the filter's state
            self.sensor.retune(values['wrench.filter_cutoff'], self.robot.control_period)
        offset = [float(v) for v in values['wrench.offset']]
        if offset != getattr(self, '_offset', None):  # given or changed: the bias it is
            self.sensor.bias, self._offset = np.array(offset), offset

    def reset_state(self) -> None:
        """The target from the next tick's pose, no admittance offset, no force integral, no
        filter history. The tare (``wrench.offset``) is kept: a reset never tares again (the
        tool may be in contact); only ~/tare and a first tick with tare_at_start do."""
        self.task.reset()
        bias = self.sensor.bias
        self.sensor.reset()
        self.sensor.bias = bias
        self.offset = np.zeros((self.rows, 2))  # admittance (d, d') per axis
        self.force_integral = np.zeros(self.rows)
        self.tare_refused = ''  # why tare_at_start did not tare ('' when it did or was off)
        self.tared: np.ndarray | None = None  # a new bias for wrench.offset, once

    def tare(self) -> None:
        """Zero the F/T reading at the next tick (its bias is ``tared`` after that tick)."""
        self.sensor.tare()

    def parameter_updates(self) -> dict[str, Any]:
        """A tare's bias, once: ``wrench.offset`` (``param get`` shows it, and it can be
        given back to a restarted node)."""
        if self.tared is None:
            return {}
        bias, self.tared = self.tared, None
        return {'wrench.offset': [float(v) for v in bias]}

    @property
    def warning(self) -> str:
        """Why tare_at_start did not tare ('' when it did), else the task-space warning."""
        return self.tare_refused or super().warning

    def _tare_at_start(self, reading: np.ndarray) -> None:
        """The first tick: tare, unless an offset is given or the reading says contact."""
        values = self.values
        force = float(np.linalg.norm(reading[:3] - self.sensor.bias[:3]))
        if any(values['wrench.offset']):
            return  # a tare measured before (a restart): wrench.offset is the bias
        if force > values['wrench.contact_force']:
            self.tare_refused = (f'tare_at_start refused: the F/T reads |F| = {force:.3g} N > '
                                 f'wrench.contact_force {values["wrench.contact_force"]:g} N '
                                 '(the tool is in contact); the reading is used as it is '
                                 '(set wrench.offset, or ~/tare once out of contact)')
            return
        self.sensor.tare()

    # -- the law -------------------------------------------------------------------------
    def update(self, measurement: Measurement, reference: ReferenceSample, dt: float
               ) -> np.ndarray:
        """One tick: the wrench, a_X of the mode, a_q (eq 106), u (eq 104)."""
        q, qd = self.joint_positions(measurement)
        rows = self.rows
        errors = self.task.errors(measurement.time, q, qd)
        assert measurement.wrench is not None  # the robot has the sensor (__init__)
        if not self.started and self.values['wrench.tare_at_start']:
            self._tare_at_start(measurement.wrench)
        self.started = True
        taring = self.sensor.tare_pending
        wrench = self.sensor.update(measurement.wrench, errors.rotation)[:rows]
        if taring:
            self.tared = self.sensor.bias.copy()
        if rows == 3:
            e, e_dot, xdd_d = errors.position, errors.velocity, errors.xdd_d
        else:
            stacked = np.concatenate([errors.position, errors.orientation, errors.velocity,
                                      errors.angular_velocity, errors.xdd_d, errors.wd_d])
            e, e_dot, xdd_d = stacked[:6], stacked[6:12], stacked[12:]
        if self.rotated:  # the compliance frame's axes: e_c = R_c^T e
            frame_t = self.frame.T
            e_c, e_dot_c, f_c = frame_t @ e, frame_t @ e_dot, frame_t @ wrench
            xdd_c = frame_t @ xdd_d
        else:
            e_c, e_dot_c, f_c, xdd_c = e, e_dot, wrench, xdd_d
        force_error = self.force_target - f_c
        mode = self.values['mode']
        mass, damping = self.mass, self.damping_d
        if mode == 'impedance':
            a_c = xdd_c - (damping * e_dot_c + self.stiffness * e_c + f_c) / mass
        elif mode == 'admittance':
            # (d, d') of the offset at this tick, then its exact step to the next one
            offset, rate = self.offset[:, 0].copy(), self.offset[:, 1].copy()
            push = -f_c
            accel = (push - damping * rate - self.stiffness * offset) / mass
            a_c = xdd_c + accel - self.kp_task * (e_c - offset) - self.kd_task * (e_dot_c - rate)
            phi_00, phi_01, phi_10, phi_11 = self.phi_columns
            gamma_0, gamma_1 = self.gamma_columns
            self.offset[:, 0] = phi_00 * offset + phi_01 * rate + gamma_0 * push
            self.offset[:, 1] = phi_10 * offset + phi_11 * rate + gamma_1 * push
        else:
            velocity_c = errors.twist[:rows]
            if self.rotated:
                velocity_c = self.frame.T @ velocity_c
            if mode == 'hybrid_impedance':
                force_law = (force_error - damping * velocity_c) / mass
                motion_law = xdd_c - (damping * e_dot_c + self.stiffness * e_c + f_c) / mass
            else:
                limit = self.integral_limit
                self.force_integral = np.minimum(np.maximum(
                    self.force_integral + self.constrained * force_error * dt, -limit), limit)
                force_law = (force_error + self.integral_gain * self.force_integral
                             - damping * velocity_c) / mass
                motion_law = xdd_c - self.kp_task * e_c - self.kd_task * e_dot_c
            a_c = self.free * motion_law + self.constrained * force_law
        a_x = self.frame @ a_c if self.rotated else a_c
        a_q, state = self.task.resolve(a_x, errors, q, qd)
        u = self.inverse_dynamics(q, qd, a_q, dt)
        if mode != 'admittance':  # a_f = F_e (eq 104): the tool obeys X'' = a_X (eq 109)
            u = u + errors.jacobian[:rows].T @ wrench
        voltage, saturated = self.volts(u)
        state.update({
            'measured_wrench': f_c, 'desired_wrench': self.desired_wrench.copy(),
            'force_error': force_error, 'apparent_stiffness': self.apparent_stiffness.copy(),
            'natural_inertia': self._natural_inertia(q, errors.jacobian[:rows]),
            'admittance_offset': self.offset[:, 0].copy(), 'a_q': a_q, 'voltage': voltage,
            'saturated': saturated.astype(float)})
        self.last_state = state
        return voltage

    def desired(self, time: float, reference: ReferenceSample) -> Desired:
        """The tool target the law follows (TaskTarget.desired: X_d, X_d', X_d'', world
        axes) and, as its effort, F_d (the wrench to exert on force axes, compliance frame;
        zero on motion axes) -- not the joint reference, which no mode uses."""
        return Desired(TASK_AXES[:self.rows], ReferenceSample(*self.task.desired(time)),
                       self.desired_wrench.copy(), 'world')

    def held_state(self) -> dict[str, np.ndarray]:
        """The admittance offset, as held."""
        return {'admittance_offset': self.offset[:, 0].copy()}

    def _natural_inertia(self, q: np.ndarray, jacobian: np.ndarray) -> np.ndarray:
        """diag of Lambda = (J M^-1 J^T)^-1 (pseudo-inverse where J loses rank): the inertia the
        tool would show without force feedback, against the M_d it shows with it.

        M^-1 from Pinocchio (upper triangle, mirrored); the mobility J M^-1 J^T is symmetric
        positive semi-definite, so its pseudo-inverse is Q diag(1/w) Q^T over the eigenvalues
        w above 1e-9 of the largest (what pinv(rcond=1e-9) keeps), and its diagonal
        (Q * Q) (1/w); exactly 0 on an axis the tool cannot move along."""
        dynamics = self.dynamics
        inverse = pin.computeMinverse(dynamics.model, dynamics.data, q).take(self.symmetric)
        mobility = jacobian @ inverse @ jacobian.T
        w, Q, info = scipy.linalg.lapack.dsyevd(mobility)  # w ascending
        if info != 0:  # pragma: no cover - LAPACK's symmetric eigensolver did not converge
            return np.diag(np.linalg.pinv(mobility, rcond=1e-9)).copy()
        values = w.tolist()
        cutoff = 1e-9 * max(abs(values[0]), abs(values[-1]))
        inertia = (Q * Q) @ np.array([1.0 / x if x > cutoff else 0.0 for x in values])
        for axis, mobile in enumerate(mobility.diagonal().tolist()):
            if mobile == 0.0:  # an axis J cannot move along (the planar arm's normal)
                inertia[axis] = 0.0
        return inertia
