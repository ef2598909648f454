"""Task-space targets and the task-space inverse dynamics law (notes §5.4, eqs 60-62), pure.

The tool's position error e_p = x - x_d and, on SO(3) (no Euler angles), the orientation error
e_o = log(R R_d^T) (the rotation vector taking R_d to R, world axes); the same linear error law
as in joint space, a_x = x_d'' - K_P e - K_D e', then a_q = J+ (a_x - J' q') with the damped
least squares inverse J+ = J^T (J J^T + lambda^2 I)^-1, which stays bounded where J loses rank
(the two-link arm's q_2 -> 0). On a redundant arm the null space of J holds a posture:
(I - J+ J)(-k (q - q_0) - d q'). The targets are time-parameterised: a circle through the start
position, and quintic point-to-point moves in position and in orientation (along the geodesic
R_0 exp(s w)).
"""

from __future__ import annotations

import math
from typing import Any, Mapping, NamedTuple

import numpy as np

from robot_control.analysis import multivariable as theory
from robot_control.errors import GainError
from robot_control.params import ParamSpec
from robot_control.trajectories import (quintic_acceleration_shape, quintic_velocity_shape,
                                         smoothstep)

PLANES = {'xz': (0, 2), 'xy': (0, 1), 'yz': (1, 2)}
TASK_AXES = ('x', 'y', 'z', 'rx', 'ry', 'rz')  # ~/desired of a task-space law: world axes

TASK_PARAMETERS = (
    ParamSpec('task.kp_position', 400.0, '1/s^2', 'K_P on the tool position error',
              minimum=0.0, maximum=1e6),
    ParamSpec('task.kd_position', 40.0, '1/s', 'K_D on the tool velocity error', minimum=0.0,
              maximum=1e4),
    ParamSpec('task.orientation', False, '', 'also control the tool orientation (full pose; '
              'needs 6 joints or more)', runtime=False),
    ParamSpec('task.kp_orientation', 400.0, '1/s^2', 'K_P on the orientation error log(R R_d^T)',
              minimum=0.0, maximum=1e6),
    ParamSpec('task.kd_orientation', 40.0, '1/s', 'K_D on the angular velocity error',
              minimum=0.0, maximum=1e4),
    ParamSpec('task.damping', 0.02, '', 'lambda of the damped least squares inverse of J',
              minimum=0.0, maximum=10.0),
    ParamSpec('task.posture_gain', 25.0, '1/s^2', 'null-space pull towards the start posture',
              minimum=0.0, maximum=1e6),
    ParamSpec('task.posture_damping', 10.0, '1/s', 'null-space joint damping', minimum=0.0,
              maximum=1e4),
    ParamSpec('target.type', 'hold', '', 'hold the start pose; a circle through the start '
              'position; or a move to target.position / target.orientation',
              choices=('hold', 'circle', 'pose')),
    ParamSpec('target.start_time', 0.0, 's', 'when the circle or the move starts', minimum=0.0),
    ParamSpec('target.duration', 2.0, 's', 'pose: time of the quintic move', minimum=1e-3,
              maximum=1e4),
    ParamSpec('target.position', [0.3, 0.0, 0.3], 'm', 'pose: tool position (world)',
              minimum=-10.0, maximum=10.0, length=3),
    ParamSpec('target.orientation', [1.0, 0.0, 0.0, 0.0], '', 'pose: tool orientation, unit '
              'quaternion w, x, y, z (world)', minimum=-1.0, maximum=1.0, length=4),
    ParamSpec('target.radius', 0.05, 'm', 'circle radius', minimum=0.0, maximum=5.0),
    ParamSpec('target.period', 2.0, 's', 'circle period (after a half-period speed ramp)',
              minimum=1e-2, maximum=1e4),
    ParamSpec('target.plane', 'xz', '', 'circle plane (world axes)', choices=tuple(PLANES)),
)


# §5.4's warning near a singularity: sigma_min(J) < SINGULAR_DAMPING lambda (the damped
# inverse then tracks < 90 % along the weakest direction), or cond(J) > SINGULAR_CONDITION
SINGULAR_DAMPING = 3.0
SINGULAR_CONDITION = 1e3


def _vector(x: np.ndarray) -> str:
    return '[' + ', '.join(f'{v:.3g}' for v in x) + ']'


class TaskErrors(NamedTuple):
    """One tick of the tool against its target (world axes; chapter 5's sign: e = x - x_d)."""

    tool_position: np.ndarray
    rotation: np.ndarray
    jacobian: np.ndarray  # 6 x n, LOCAL_WORLD_ALIGNED
    bias: np.ndarray  # J' q'
    twist: np.ndarray  # J q'
    position: np.ndarray  # x - x_d
    velocity: np.ndarray  # x' - x_d'
    xdd_d: np.ndarray
    orientation: np.ndarray  # log(R R_d^T)
    angular_velocity: np.ndarray  # omega - omega_d
    wd_d: np.ndarray
    desired_position: np.ndarray


def quaternion_matrix(wxyz: Any, name: str = 'target.orientation') -> np.ndarray:
    """Rotation matrix of a unit quaternion (w, x, y, z); GainError (naming the parameter
    ``name``) if it is not unit."""
    w, x, y, z = (float(v) for v in wxyz)
    norm = np.sqrt(w * w + x * x + y * y + z * z)
    if abs(norm - 1.0) > 1e-6:
        raise GainError(f'{name}={list(wxyz)} is not a unit quaternion '
                        f'(norm {norm:.6g})')
    w, x, y, z = w / norm, x / norm, y / norm, z / norm
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


class TaskTarget:
    """The tool target x_d(t), R_d(t) and the law that turns its error into a_q."""

    def __init__(self, dynamics: Any, values: Mapping[str, Any]) -> None:
        self.dynamics = dynamics
        self.values = dict(values)
        self.rows = 6 if values['task.orientation'] else 3
        if self.rows == 6 and dynamics.nv < 6:
            raise GainError(f'task.orientation needs 6 joints or more; the robot has '
                            f'{dynamics.nv}')
        self.goal = (np.asarray(values['target.position'], float),
                     quaternion_matrix(values['target.orientation']))
        self.reset()

    @staticmethod
    def check(values: Mapping[str, Any], dt: float) -> None:
        """Positive gains, error dynamics stable as sampled, a unit quaternion."""
        gains = [('position', values['task.kp_position'], values['task.kd_position'])]
        if values['task.orientation']:
            gains.append(('orientation', values['task.kp_orientation'],
                          values['task.kd_orientation']))
        for axis, kp, kd in gains:
            theory.check_positive_definite(f'task K_P ({axis})', [kp], [axis])
            theory.check_positive_definite(f'task K_D ({axis})', [kd], [axis])
            theory.check_sampled_error_dynamics('task space', [kp], [kd], [axis], dt)
        quaternion_matrix(values['target.orientation'])

    @staticmethod
    def check_reach(dynamics: Any, values: Mapping[str, Any]) -> None:
        """GainError when the target is one the arm cannot reach: a pose beyond its reach, a
        circle wider than it (a circle through the start needs radius <= the reach)."""
        kind = values['target.type']
        if kind == 'pose':
            centre, radius = dynamics.reach()
            distance = float(np.linalg.norm(np.asarray(values['target.position'], float)
                                            - centre))
            if distance > radius:
                raise GainError(f'target.position {list(values["target.position"])} is out '
                                f'of reach: {distance:.3g} m from the first joint, the arm '
                                f'reaches {radius:.3g} m')
        elif kind == 'circle':
            _, radius = dynamics.reach()
            if values['target.radius'] > radius:
                raise GainError(f'target.radius {values["target.radius"]:g} m: a circle wider '
                                f'than the arm reaches ({radius:.3g} m)')

    def reset(self) -> None:
        """Forget the start pose; the next tick's pose becomes it, and the next tick's time
        the origin of the target's timeline (``target.start_time`` counts from when the law
        starts controlling: a late start or a restart still makes the whole approach)."""
        self.start: tuple[np.ndarray, np.ndarray] | None = None
        self.origin = 0.0
        self.posture: np.ndarray | None = None
        # (t0, duration, p0, dp, R0, axis, v0 duration, a0 duration^2)
        self.move: tuple[float, float, np.ndarray, np.ndarray, np.ndarray, np.ndarray,
                         np.ndarray, np.ndarray] | None = None
        self.singularity_warning = ''  # the first pass near a singularity ('' when none)

    def keeping(self, previous: TaskTarget | None) -> TaskTarget:
        """This target with ``previous``'s start pose, posture and move (a gain change between
        two ticks must not re-anchor a ``hold`` at a deflected pose); itself."""
        if previous is not None:
            self.start, self.posture, self.move = previous.start, previous.posture, previous.move
            self.origin = previous.origin
            self.singularity_warning = previous.singularity_warning
        return self

    def check_goal(self, position: Any) -> np.ndarray:
        """``position`` as a float array if the tool can get there; GainError if it is not
        finite or lies beyond the arm's reach (RigidBodyDynamics.reach)."""
        goal = np.asarray(position, float)
        if goal.shape != (3,) or not np.isfinite(goal).all():
            raise GainError(f'target position {goal.tolist()} is not three finite numbers')
        centre, radius = self.dynamics.reach()
        distance = float(np.linalg.norm(goal - centre))
        if distance > radius:
            raise GainError(f'target position {goal.tolist()} is out of reach: '
                            f'{distance:.3g} m from the first joint, the arm reaches '
                            f'{radius:.3g} m')
        return goal

    def move_to(self, time: float, position: np.ndarray, rotation: np.ndarray,
                duration: float) -> bool:
        """A move from the pose desired at ``time`` to (position, rotation) over
        ``duration``: the position a quintic from the desired position, velocity and
        acceleration then (a new target while a move runs goes on smoothly), the rotation
        along the geodesic; False (nothing changes) when it is the goal already moved to."""
        goal = self.check_goal(position)
        if self.move is not None and np.array_equal(goal, self.move[2] + self.move[3]) and \
                np.allclose(rotation, self.move[4] @ self.dynamics.rotation_exp(self.move[5]),
                            atol=1e-12):
            return False
        p0, v0, a0, R0, _, _ = self.sample(time)
        axis = self.dynamics.rotation_log(R0.T @ rotation)
        self.move = (time, duration, p0, goal - p0, R0, axis, v0 * duration,
                     a0 * duration**2)
        return True

    def sample(self, time: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray,
                                           np.ndarray, np.ndarray]:
        """(x_d, x_d', x_d'', R_d, omega_d, omega_d') at ``time`` (world axes)."""
        assert self.start is not None
        x0, R0 = self.start
        zero = np.zeros(3)
        v = self.values
        if self.move is not None:
            t0, duration, p0, dp, Rs, axis, v0, a0 = self.move
            tau = min(max((time - t0) / duration, 0.0), 1.0)
            s, sd, sdd = smoothstep(tau)
            # the quintic from (0, v0, a0) to (dp, 0, 0) in normalised time: smoothstep for
            # dp plus the two terms that carry the start's velocity and acceleration
            h1, h1d, h1dd = quintic_velocity_shape(tau)
            h2, h2d, h2dd = quintic_acceleration_shape(tau)
            position = p0 + s * dp + h1 * v0 + h2 * a0
            velocity = (sd * dp + h1d * v0 + h2d * a0) / duration
            acceleration = (sdd * dp + h1dd * v0 + h2dd * a0) / duration**2
            sd, sdd = sd / duration, sdd / duration**2
            rotation = Rs @ self.dynamics.rotation_exp(s * axis)
            return (position, velocity, acceleration, rotation, Rs @ axis * sd,
                    Rs @ axis * sdd)
        tau = time - self.origin - v['target.start_time']
        if v['target.type'] == 'hold' or tau < 0.0:
            return x0, zero, zero, R0, zero, zero
        if v['target.type'] == 'circle':
            return self._circle(tau) + (R0, zero, zero)
        position, rotation = self.goal
        s, sd, sdd = smoothstep(tau / v['target.duration'])
        sd, sdd = sd / v['target.duration'], sdd / v['target.duration']**2
        axis = self.dynamics.rotation_log(R0.T @ rotation) if self.rows == 6 else zero
        dp = position - x0
        return (x0 + s * dp, sd * dp, sdd * dp, R0 @ self.dynamics.rotation_exp(s * axis),
                R0 @ axis * sd, R0 @ axis * sdd)

    def desired(self, time: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(x_d, x_d', x_d'') at ``time``, world axes, with the orientation's rotation vector
        log(R_d), omega_d and omega_d' after them when the law controls it (6 rows): the
        target the law follows. NaN before its first tick (the start pose is not known)."""
        if self.start is None:
            unknown = np.full(self.rows, np.nan)
            return unknown, unknown.copy(), unknown.copy()
        sampled = self.__dict__.get('_sampled')
        x_d, xd_d, xdd_d, R_d, w_d, wd_d = sampled[1] if sampled is not None and \
            sampled[0] == time else self.sample(time)
        if self.rows == 3:
            return x_d, xd_d, xdd_d
        return (np.concatenate([x_d, self.dynamics.rotation_log(R_d)]),
                np.concatenate([xd_d, w_d]), np.concatenate([xdd_d, wd_d]))

    def _circle(self, tau: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """A circle through the start position: phi ramps to full speed over half a period."""
        assert self.start is not None
        v = self.values
        radius, omega = v['target.radius'], 2 * np.pi / v['target.period']
        ramp = 0.5 * v['target.period']
        s = tau / ramp
        if s < 1.0:  # phi' = omega smoothstep(s): phi = omega ramp (2.5 s^4 - 3 s^5 + s^6)
            phi = omega * ramp * (2.5 * s**4 - 3 * s**5 + s**6)
            phi_d = omega * smoothstep(s)[0]
            phi_dd = omega * smoothstep(s)[1] / ramp
        else:
            phi, phi_d, phi_dd = omega * (0.5 * ramp + tau - ramp), omega, 0.0
        i, j = PLANES[v['target.plane']]
        p, pd, pdd = np.zeros(3), np.zeros(3), np.zeros(3)
        c, sn = np.cos(phi), np.sin(phi)
        p[i], p[j] = radius * (c - 1.0), radius * sn
        pd[i], pd[j] = -radius * sn * phi_d, radius * c * phi_d
        pdd[i] = -radius * (c * phi_d**2 + sn * phi_dd)
        pdd[j] = radius * (-sn * phi_d**2 + c * phi_dd)
        return self.start[0] + p, pd, pdd

    def errors(self, time: float, q: np.ndarray, qd: np.ndarray) -> TaskErrors:
        """The tool's pose, J, J' q', and its errors against the target at ``time``."""
        x, R, J, bias = self.dynamics.frame_kinematics(q, qd)
        if self.start is None:
            self.start, self.posture, self.origin = (x, R), q.copy(), time
        x_d, xd_d, xdd_d, R_d, w_d, wd_d = target = self.sample(time)
        self._sampled = (time, target)  # (what ``desired`` reports for this tick)
        twist = J @ qd
        return TaskErrors(x, R, J, bias, twist, x - x_d, twist[:3] - xd_d, xdd_d,
                          self.dynamics.rotation_log(R @ R_d.T), twist[3:] - w_d, wd_d, x_d)

    def _warn_near_singularity(self, e: TaskErrors, sigma: list[float], lam: float) -> None:
        """§5.4: say (once) when J is near a singularity -- sigma_min(J) < 3 lambda, where the
        damped least squares inverse gives less than 90 % of a_x along J's weakest direction
        (s^2/(s^2 + lambda^2)), or with lambda = 0 cond(J) > SINGULAR_CONDITION."""
        if not sigma:
            return
        low = min(sigma)
        if lam > 0.0 and low < SINGULAR_DAMPING * lam:
            share = low**2 / (low**2 + lam**2)
            self.singularity_warning = (
                f'near a singularity: sigma_min(J) = {low:.3g} < {SINGULAR_DAMPING:g} lambda = '
                f'{SINGULAR_DAMPING * lam:.3g} (the tool at {_vector(e.tool_position)} m); '
                f'the damped least squares inverse gives {share:.0%} of the task '
                'acceleration along its weakest direction, and the task error grows there')
        elif lam == 0.0 and max(sigma) > SINGULAR_CONDITION * low:
            self.singularity_warning = (
                f'near a singularity: cond(J) = {max(sigma) / low:.3g} > '
                f'{SINGULAR_CONDITION:g} (the tool at {_vector(e.tool_position)} m) with '
                'task.damping = 0: the joint accelerations grow as 1/sigma_min(J)')

    def joint_acceleration(self, time: float, q: np.ndarray, qd: np.ndarray
                           ) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """a_q of eq 61 (damped least squares, null-space posture) and the state to report."""
        v = self.values
        e = self.errors(time, q, qd)
        a_x = e.xdd_d - v['task.kp_position'] * e.position - v['task.kd_position'] * e.velocity
        if self.rows == 6:
            a_x = np.concatenate([a_x, e.wd_d - v['task.kp_orientation'] * e.orientation
                                  - v['task.kd_orientation'] * e.angular_velocity])
        return self.resolve(a_x, e, q, qd)

    def resolve(self, a_x: np.ndarray, e: TaskErrors, q: np.ndarray, qd: np.ndarray
                ) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """a_q = J+ (a_x - J' q') (eq 106, damped least squares) plus the null-space posture on
        a redundant arm; and the state to report."""
        v = self.values
        Jt = e.jacobian[:self.rows]
        lam = v['task.damping']
        # damped least squares through the SVD: J+ = V diag(s / (s^2 + lam^2)) U^T
        U, sigma, Vt = np.linalg.svd(Jt, full_matrices=False)
        pinv = (Vt.T * (sigma / (sigma**2 + lam**2))) @ U.T
        a_q = pinv @ (a_x - e.bias[:self.rows])
        n = q.shape[0]
        if n > self.rows:  # a redundant arm: hold the posture in the null space of J
            assert self.posture is not None
            identity = self.__dict__.get('_identity')
            if identity is None or identity.shape[0] != n:
                identity = self._identity = np.eye(n)  # made once, never written
            null = identity - pinv @ Jt
            a_q = a_q + null @ (-v['task.posture_gain'] * (q - self.posture)
                                - v['task.posture_damping'] * qd)
        # a planar arm's J has a zero row (the normal axis): its sigma is left out
        moving = [s for s in sigma.tolist() if s > 1e-12]
        if not self.singularity_warning:
            self._warn_near_singularity(e, moving, lam)
        return a_q, {'position_error': e.position, 'orientation_error': e.orientation,
                     'sigma_min': np.array([min(moving) if moving else 0.0]),
                     'manipulability': np.array([math.prod(moving, start=1.0)]),
                     'tool_position': e.tool_position, 'desired_position': e.desired_position}
