"""Flexible joint (eqs 39-40): two hinges joined by the tendon spring."""

import numpy as np
import pytest

from robot_control.dynamics import RigidBodyDynamics
from sim_bridge.plant import Plant


def free_oscillation(stiffness: float, seconds: float = 0.25, h: float = 1e-4):
    """Release a deflected spring with B = 0 (no damping and an open-circuit motor)."""
    def no_damping(spec):
        spec.joint('joint1').damping = [0.0, 0.0, 0.0]
    plant = Plant({'robot': 'flexible_joint', 'physics_step': h, 'control_period': h,
                   'flexible.stiffness': stiffness}, edit=no_damping)
    plant.model.actuator_gainprm[0, 1] = 0.0  # K = 0: no back-EMF braking, no torque
    link = plant.model.jnt_qposadr[plant.model.joint('joint1').id]
    plant.data.qpos[link] = 0.01
    plant.reset_sensors()
    deflection = []
    for _ in range(int(seconds / h)):
        sample = plant.measure()
        motor, load = sample.select(('joint1_motor', 'joint1'))[0]
        deflection.append(load - motor)
        plant.step()
    return plant, np.array(deflection), h


def measured_frequency(signal: np.ndarray, h: float) -> float:
    centred = signal - signal.mean()
    crossings = np.flatnonzero(np.diff(np.sign(centred)) > 0)
    # sub-sample interpolation of each upward zero crossing
    times = [(k + centred[k] / (centred[k] - centred[k + 1])) * h for k in crossings]
    return 2 * np.pi / np.mean(np.diff(times))


@pytest.mark.parametrize('stiffness', [5000.0, 500.0])
def test_oscillation_frequency_matches_sqrt_k_jl_plus_jm_over_jl_jm(stiffness):
    plant, deflection, h = free_oscillation(stiffness)
    mass = RigidBodyDynamics(plant.description).mass_matrix(np.zeros(2))
    j_m, j_l = mass[0, 0], mass[1, 1]  # rotor (J_m r^2 reflected) and link
    assert mass[0, 1] == 0.0
    predicted = np.sqrt(stiffness * (j_l + j_m) / (j_l * j_m))
    assert measured_frequency(deflection, h) == pytest.approx(predicted, rel=0.01)


def test_backlash_is_a_dead_band_of_the_spring():
    plant = Plant({'robot': 'flexible_joint', 'flexible.backlash': 0.02})
    link = plant.model.jnt_qposadr[plant.model.joint('joint1').id]
    for offset, expected_torque in ((0.009, 0.0), (0.015, -5000.0 * 0.005)):
        plant.data.qpos[:] = 0.0
        plant.data.qpos[link] = offset
        plant.data.qvel[:] = 0.0
        import mujoco
        mujoco.mj_forward(plant.model, plant.data)
        assert plant.data.qfrc_spring[plant.model.joint('joint1').dofadr[0]] == \
            pytest.approx(expected_torque, abs=1e-9)
