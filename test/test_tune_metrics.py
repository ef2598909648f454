"""The metrics tunes minimise, against their closed forms on signals made for the purpose."""

from __future__ import annotations

import math

import numpy as np
import pytest

from robot_control.study.metrics import METRICS, RunRecord


def record(time: np.ndarray, error: np.ndarray | None = None, force: np.ndarray | None = None,
           options: dict | None = None) -> RunRecord:
    n = len(time)
    error = np.zeros(n) if error is None else error
    desired = np.ones((n, 1))
    position = desired - error[:, None]
    wrench = None if force is None else np.column_stack([force, np.zeros((n, 5))])
    return RunRecord(time=time, position=position, velocity=np.zeros((n, 1)), desired=desired,
                     command=np.zeros((n, 1)), current=np.zeros((n, 1)), wrench=wrench,
                     states={}, final_state={}, joint_names=('joint1',),
                     voltage_limits=np.array([12.0]), dt=float(time[1] - time[0]),
                     full_time=time, full_position=position, full_desired=desired,
                     options=options or {})


def test_itae_of_an_exponential_error_is_its_closed_form():
    # e(t) = exp(-(t - t0)/tau) from t0: ITAE over [t0, t1] = tau^2 (1 - e^-x (1 + x)), x = T/tau
    dt, tau, t0, t1 = 1e-4, 0.05, 0.2, 0.6
    time = np.arange(0.0, 1.0, dt)
    error = np.where(time >= t0, np.exp(-(time - t0) / tau), 0.3)
    run = record(time, error, options={'itae_segments': {'step': [t0, t1]}})
    x = (t1 - t0) / tau
    exact = tau**2 * (1.0 - math.exp(-x) * (1.0 + x))
    value = METRICS['itae'].function(run)['step']
    assert value == pytest.approx(exact, rel=5e-3)
    whole = METRICS['itae'].function(record(time, np.ones(len(time))))  # |e| = 1: T^2 / 2
    assert whole == pytest.approx(time[-1]**2 / 2, rel=2e-3)


def test_force_overshoot_settling_and_dropouts_of_a_damped_contact():
    # |F| = F_ss (1 - e^-a t cos w t) from contact: peak at t = pi/w (the first maximum of
    # -e^-at cos wt near there), overshoot e^(-a pi/w) x 100 %
    dt, a, w, steady = 1e-4, 8.0, 60.0, 7.0
    time = np.arange(0.0, 1.5, dt)
    force = steady * (1.0 - np.exp(-a * time) * np.cos(w * time))
    run = record(time, force=force)
    peak = np.max(force)
    assert METRICS['force_overshoot'].function(run) == pytest.approx(
        (peak - steady) / steady * 100.0, rel=1e-4)  # (F_ss: the mean of the last tenth)
    assert METRICS['force_overshoot'].function(run) == pytest.approx(
        100.0 * math.exp(-a * math.pi / w), rel=0.02)
    # settled within 5 %: the envelope e^-at < 0.05 from t = ln 20 / a
    settled = METRICS['force_settling_time'].function(run)
    assert settled <= math.log(20.0) / a + 1e-9
    assert METRICS['force_dropouts'].function(run) == 0.0
    bouncing = force.copy()
    bouncing[(time > 0.1) & (time < 0.12)] = 0.0  # the tool leaves the wall once
    assert METRICS['force_dropouts'].function(record(time, force=bouncing)) == 1.0
