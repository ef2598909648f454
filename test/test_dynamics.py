"""Pinocchio and MuJoCo read the same MJCF and agree on M(q), g(q), C(q, qd) qd."""

import mujoco
import numpy as np
import pytest

from robot_control.dynamics import RigidBodyDynamics
from sim_bridge.plant import Plant


@pytest.fixture(scope='module', params=['two_link_arm', 'arm7', 'single_link'])
def engines(request):
    plant = Plant({'robot': request.param})
    return plant, RigidBodyDynamics(plant.description)


def mujoco_terms(plant, q, qd):
    model, data = plant.model, plant.data
    data.qpos[:] = q
    data.qvel[:] = qd
    mujoco.mj_forward(model, data)
    mass = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, mass)
    return mass, data.qfrc_bias.copy()


def test_mass_matrix_and_gravity_agree_to_1e9(engines):
    plant, pin = engines
    rng = np.random.default_rng(0)
    for _ in range(20):
        q = rng.uniform(-2.5, 2.5, plant.model.nq)
        mass, bias = mujoco_terms(plant, q, np.zeros(plant.model.nv))
        assert np.max(np.abs(pin.mass_matrix(q) - mass)) < 1e-9
        assert np.max(np.abs(pin.gravity(q) - bias)) < 1e-9


def test_reflected_rotor_inertia_is_in_both(engines):
    plant, pin = engines
    q = np.zeros(plant.model.nq)
    mass, _ = mujoco_terms(plant, q, q)
    for motor, joint in zip(plant.description.motors, plant.description.motor_joint_names):
        reflected = plant.description.reflected_rotor_inertia[joint]
        assert reflected == pytest.approx(motor.rotor_inertia * motor.gear_ratio**2)
        i = pin.velocity_index(joint)
        pin.model.armature[i] -= reflected  # without it Pinocchio misses exactly J_m r^2
        assert mass[i, i] - pin.mass_matrix(q)[i, i] == pytest.approx(reflected, rel=1e-9)
        pin.model.armature[i] += reflected


def test_coriolis_matches_mujoco_bias_and_mdot_minus_2c_is_skew(engines):
    plant, pin = engines
    rng = np.random.default_rng(1)
    q, qd = rng.uniform(-2, 2, plant.model.nq), rng.uniform(-3, 3, plant.model.nv)
    _, bias = mujoco_terms(plant, q, qd)
    assert pin.coriolis_matrix(q, qd) @ qd + pin.gravity(q) == pytest.approx(bias, abs=1e-9)
    eps = 1e-6
    mdot = (pin.mass_matrix(q + eps * qd) - pin.mass_matrix(q - eps * qd)) / (2 * eps)
    skew = mdot - 2 * pin.coriolis_matrix(q, qd)
    x = rng.normal(size=plant.model.nv)
    assert x @ skew @ x == pytest.approx(0.0, abs=1e-6)


def _mjcf_motor_damping(robot):
    """B_jj = r^2 (B_m + K_b K_m / R) + B_l per joint, read from the MJCF text itself (the
    robot file's dcmotor gear and class, the class's resistance and motorconst "K_t K_e" in
    motors.xml, the joint's damping; no actuator damping, so B_m = 0) -- not from the code."""
    import xml.etree.ElementTree as ElementTree
    from sim_bridge.robots import robot_path
    path = robot_path(robot)
    classes = {c.get('class'): c.find('dcmotor')
               for c in ElementTree.parse(path.parent / 'motors.xml').iter('default')
               if c.get('class')}
    root = ElementTree.parse(path).getroot()
    damping = {j.get('name'): float(j.get('damping', 0.0)) for j in root.iter('joint')}
    values = []
    for motor in root.find('actuator').iter('dcmotor'):
        spec = classes[motor.get('class')]
        k_t, k_e = (float(x) for x in spec.get('motorconst').split())
        gear = float(motor.get('gear', spec.get('gear')))
        values.append(gear**2 * (float(spec.get('damping', 0.0))
                                 + k_e * k_t / float(spec.get('resistance')))
                      + damping[motor.get('joint')])
    return np.diag(values)


def test_b_of_eq_55_is_the_formula_of_the_mjcfs_motor_constants_and_brakes_the_plant():
    """Eq 55's B = diag(r^2 (B_m + K_b K_m / R)) (+ the joints' own damping) from the MJCF's
    motor constants: 10.97 and 2.52 N.m.s/rad on the two-link arm (RE 30 and RE 25, 100:1),
    the model's B equal to it. On the plant at 0 V (the motor's back-EMF brakes it, gravity
    off) a joint velocity q'(0) dies out over q(inf) - q(0) = B^-1 M q'(0), within 1.5 %
    (measured -0.05 %, +0.05 %: Coriolis terms, the inductance), so B off by 2 fails there too."""
    plant = Plant({'robot': 'two_link_arm', 'gravity': False})
    dynamics = RigidBodyDynamics(plant.description)
    B = _mjcf_motor_damping('two_link_arm')
    assert np.diag(B) == pytest.approx([10.97, 2.52], abs=0.005)
    assert dynamics.damping == pytest.approx(B, rel=1e-9)  # K^2 = K_t K_e in MuJoCo
    start = plant.data.qpos.copy()
    velocity = np.array([0.4, -0.6])
    plant.data.qvel[:] = velocity
    plant.reset_sensors()
    for _ in range(300):  # 0.3 s: ~25 time constants of the slower joint
        plant.measure()
        plant.command(np.zeros(2))
        plant.step()
    assert np.abs(plant.data.qvel).max() < 1e-6 * np.abs(velocity).max()
    moved = plant.data.qpos - start
    expected = np.linalg.solve(B, dynamics.mass_matrix(start) @ velocity)
    print('displacement at 0 V [rad]:', moved, "B^-1 M q'(0):", expected)
    assert moved == pytest.approx(expected, rel=0.015)
