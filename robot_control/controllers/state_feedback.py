"""Flexible-joint state feedback with an optional Luenberger observer (notes section 4).

State x = (theta_l, theta_l', theta_m, theta_m') on the link side (eqs 47-50, errata 11),
u = -k^T x + N r (eq 51). The law runs at the control period dt with the command held, so k
and N are computed on the exact ZOH discretisation (A_d, B_d) with the requested s-plane
poles mapped to z = exp(p dt): the sampled closed loop then has exactly the poles asked for
(a continuous-time k applied through a 1 kHz hold moved the checklist's {-30..-45} to
{-6, -94} on the RE 25 flexible joint). With the observer on, x is reconstructed from the
motor or the link encoder alone by the discrete Luenberger observer with eig(A_d - l_d C) =
exp(observer poles dt); by the separation principle the loop has both sets of poles.
"""

from __future__ import annotations

from typing import Any, Mapping

import numpy as np

from robot_control import analysis
from robot_control.controllers.base import Controller
from robot_control.errors import GainError
from robot_control.joint_model import flexible_joint_model
from robot_control.params import ParamSpec, table
from robot_control.references import REFERENCE_PARAMETERS
from robot_control.signals import Measurement, ReferenceSample

OUTPUT_ROW = {'load': 0, 'motor': 2}


def complex_poles(real: list[float], imag: list[float]) -> np.ndarray:
    """Poles from real and imaginary parts; complex ones must come in conjugate pairs."""
    poles = np.asarray(real, float) + 1j * np.asarray(imag, float)
    if not np.allclose(np.sort_complex(poles), np.sort_complex(poles.conj())):
        raise GainError(f'poles {poles.tolist()} are not closed under conjugation')
    return poles


class StateFeedbackController(Controller):
    """Pole placement on the flexible joint, full state from encoders or from an observer."""

    NODE_NAME = 'state_feedback_controller'
    PARAMETERS = table([
        ParamSpec('poles', [-10.0, -20.0, -30.0, -40.0], '1/s', 'real parts of the closed-loop '
                  'poles eig(A - B k^T)', minimum=-1e5, maximum=1e5, length=4),
        ParamSpec('poles_imag', [0.0, 0.0, 0.0, 0.0], '1/s', 'imaginary parts (conjugate '
                  'pairs)', minimum=-1e5, maximum=1e5, length=4),
        ParamSpec('observer.enabled', False, '', 'estimate x from one encoder instead of '
                  'reading all four states'),
        ParamSpec('observer.measurement', 'motor', '', 'the encoder the observer sees',
                  choices=('motor', 'load')),
        ParamSpec('observer.poles', [-80.0, -90.0, -100.0, -110.0], '1/s',
                  'observer poles eig(A - l C) (real)', minimum=-1e6, maximum=0.0, length=4),
        ParamSpec('allow_unstable', False, '', 'accept right-half-plane poles'),
        *REFERENCE_PARAMETERS,
    ])
    STATE_FIELDS = ('theta_l', 'theta_l_dot', 'theta_m', 'theta_m_dot', 'torque', 'voltage',
                    'overridden')

    def __init__(self, robot, parameters=None) -> None:
        self.flex = flexible_joint_model(robot)
        self.A, B = analysis.flexible_joint_ss(*self.flex.arguments)
        self.B = B.reshape(-1, 1)
        self.C_load = np.array([[1.0, 0.0, 0.0, 0.0]])
        super().__init__(robot, parameters)

    def check(self, values: Mapping[str, Any]) -> None:
        """Conjugate pairs, and left-half-plane poles unless allow_unstable."""
        poles = complex_poles(values['poles'], values['poles_imag'])
        if not values['allow_unstable'] and np.any(poles.real >= 0):
            worst = poles[np.argmax(poles.real)]
            raise GainError(f'pole {worst:g} is not in the open left half plane '
                            '(set allow_unstable to override)')
        if len(set(np.round(poles, 9))) < len(poles):
            raise GainError(f'poles {poles.tolist()} repeat: place distinct poles')
        if values['observer.enabled'] and len(set(values['observer.poles'])) < 4:
            raise GainError('observer.poles repeat: place distinct poles')

    def configure(self, values: Mapping[str, Any]) -> None:
        """Remember the poles; the gains are designed for the dt of the first tick."""
        self._poles = complex_poles(values['poles'], values['poles_imag'])
        self._design_dt: float | None = None
        self.observer: analysis.DiscreteObserver | None = None
        names = (self.robot.joint_names[0], self.robot.motor_joint_names[0])
        self._load_index, self._motor_index = (self.robot.measured_names.index(n)
                                               for n in names)

    def design(self, dt: float) -> None:
        """k, N (and the observer) for sampling period ``dt``."""
        K = analysis.place_poles_discrete(self.A, self.B, self._poles, dt).reshape(1, -1)
        N = analysis.discrete_reference_gain(self.A, self.B, self.C_load, K, dt)
        self.law = analysis.StateFeedback(K, N)
        estimate = None if self.observer is None else self.observer.x_hat
        self.observer = None
        if self.values['observer.enabled']:
            C = np.zeros((1, 4))
            C[0, OUTPUT_ROW[self.values['observer.measurement']]] = 1.0
            self.observer = analysis.DiscreteObserver(self.A, self.B, C,
                                                      np.asarray(self.values['observer.poles']),
                                                      dt)
            self._observed = self.values['observer.measurement']
            if estimate is not None:
                self.observer.reset(estimate)  # a gain change keeps the estimate
        self._design_dt = dt

    def reset_state(self) -> None:
        """Forget the estimate; the first sample initialises the observer's positions."""
        self._initialised = False
        if self.observer is not None:
            self.observer.reset()

    def measured_state(self, measurement: Measurement) -> np.ndarray:
        """x from both encoders (positions and count-difference velocities)."""
        p, v = measurement.position, measurement.velocity
        return np.array([p[self._load_index], v[self._load_index],
                         p[self._motor_index], v[self._motor_index]])

    def update(self, measurement: Measurement, reference: ReferenceSample, dt: float
               ) -> np.ndarray:
        """u = -k^T x + N r on x (both encoders) or x_hat; volts = u / (r K_m / R), saturated."""
        if self._design_dt != dt:
            self.design(dt)
        measured = self.measured_state(measurement)
        overridden = bool(self.override.any())
        if overridden and self.observer is not None:
            # the prediction assumed our last output; the drive applied something else (e-stop,
            # watchdog, current limit): x_hat is linear in u, so correct it by B_d du
            du = (measurement.voltage - self._last_output) * self.flex.torque_per_volt
            self.observer.x_hat = self.observer.x_hat + self.observer.B_d @ du
        if self.observer is None:
            state = measured
        else:
            if not self._initialised:
                self.observer.reset(np.array([measured[0], 0.0, measured[2], 0.0]))
                self._initialised = True
            state = self.observer.x_hat.copy()
        torque = float(self.law.command(state, reference.position[:1])[0])
        voltage = self.saturate(np.array([self.flex.volts(torque)]))
        if self.observer is not None:  # predict x_hat at t_k+1 from this tick's u and y
            applied = voltage[0] * self.flex.torque_per_volt
            self.observer.update([applied], [measured[OUTPUT_ROW[self._observed]]])
        self.last_state = {'theta_l': state[0:1], 'theta_l_dot': state[1:2],
                           'theta_m': state[2:3], 'theta_m_dot': state[3:4],
                           'torque': np.array([torque]), 'voltage': voltage,
                           'overridden': np.array([float(overridden)])}
        return voltage
