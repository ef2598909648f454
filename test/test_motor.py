"""CHECKLIST section 3 motor (RE 25) on MuJoCo's dcmotor: eqs 11-17 reproduced by simulation."""

import numpy as np
import pytest

from robot_control.errors import CommandError
from sim_bridge.plant import Plant

# CHECKLIST section 3, datasheet values.
R, L, K_M, K_B, J_M = 2.18, 0.238e-3, 23.4e-3, 0.02346, 1.03e-6


def motor_plant(**overrides) -> Plant:
    return Plant({'robot': 'dc_motor', **overrides})


def run_constant(plant: Plant, voltage: float, seconds: float) -> None:
    plant.command([voltage])
    for _ in range(int(round(seconds / plant.parameters['control_period']))):
        plant.step()


def test_parameters_read_back_from_the_mjcf():
    motor = motor_plant().description.motors[0]
    assert motor.resistance == pytest.approx(R)
    assert motor.inductance == pytest.approx(L, rel=1e-9)
    # MuJoCo's dcmotor keeps one constant K = sqrt(K_t K_e).
    assert motor.torque_constant == pytest.approx(np.sqrt(K_M * K_B), rel=1e-9)
    assert motor.rotor_inertia == pytest.approx(J_M)


def test_no_load_speed_at_12_volts():
    plant = motor_plant()
    run_constant(plant, 12.0, 0.05)
    assert plant.motor_speed()[0] == pytest.approx(12.0 / K_B, rel=3e-3)  # 511.5 rad/s
    assert plant.motor_speed()[0] == pytest.approx(511.0, rel=3e-3)


def test_stall_current_and_torque():
    # Hold the rotor: a huge inertia on its shaft keeps it (almost) at rest for 2 ms.
    def block_rotor(spec):
        spec.joint('motor').armature = 1e3
    plant = Plant({'robot': 'dc_motor', 'physics_step': 1e-4, 'control_period': 1e-4},
                  edit=block_rotor)
    run_constant(plant, 12.0, 0.002)  # 18 electrical time constants
    current = plant.motor_current()[0]
    assert current == pytest.approx(5.50, abs=0.01)
    torque = plant.description.motors[0].torque_constant * current
    assert torque == pytest.approx(0.129, abs=0.001)


def test_step_response_matches_the_poles_of_eq_14():
    """Identify x_{k+1} = Phi x_k + Gamma V from a simulated run; compare log eig / h."""
    h = 1e-5
    plant = motor_plant(physics_step=h, control_period=h)
    rng = np.random.default_rng(1)
    states, inputs, voltage = [], [], 0.0
    for k in range(4000):
        if k % 50 == 0:
            voltage = rng.uniform(-12, 12)
        states.append([plant.motor_current()[0], plant.motor_speed()[0]])
        inputs.append(voltage)
        plant.command([voltage])
        plant.step()
    x, u = np.array(states), np.array(inputs)
    solution, *_ = np.linalg.lstsq(np.hstack([x[:-1], u[:-1, None]]), x[1:], rcond=None)
    identified = np.sort(np.log(np.linalg.eigvals(solution[:2].T).real) / h)
    predicted = plant.description.motors[0].characteristic_poles()
    assert predicted[0] == 0.0  # the angle integrates the speed: the pole at 0
    for pole in (-251.38, -8908.3):  # CHECKLIST §3.1-3.2 (the "about -253" was 0.65 % off)
        match = identified[np.argmin(abs(identified - pole))]
        assert match == pytest.approx(pole, rel=2e-3)
    assert np.sort(predicted.real[1:]) == pytest.approx(identified, rel=1e-3)


def test_reduced_model_pole_is_within_a_few_percent_of_eq_14():
    motor = motor_plant().description.motors[0]
    slow = motor.characteristic_poles()[1].real
    reduced = -motor.reduced_damping / motor.reduced_inertia
    assert reduced == pytest.approx(slow, rel=0.035)


@pytest.mark.parametrize('viscous', [0.0, 2e-6, 1e-5])
def test_steady_speed_is_km_over_r_v_over_b(viscous):
    plant = motor_plant(motor_viscous_friction=viscous)
    run_constant(plant, 6.0, 0.05)
    motor = plant.description.motors[0]
    expected = (motor.torque_constant / motor.resistance) * 6.0 / motor.reduced_damping
    assert plant.motor_speed()[0] == pytest.approx(expected, rel=1e-4)
    assert motor.no_load_speed(6.0) == pytest.approx(expected)


def test_stiff_electrical_pole_is_stable_at_1ms():
    plant = motor_plant()
    speeds = []
    for k in range(200):
        plant.command([12.0 if (k // 20) % 2 == 0 else -12.0])
        plant.step()
        speeds.append(plant.motor_speed()[0])
    assert np.all(np.isfinite(speeds))
    assert np.max(np.abs(speeds)) < 12.0 / K_B * 1.01


def test_voltage_saturates_at_v_max():
    plant = motor_plant()
    run_constant(plant, 100.0, 0.05)
    assert plant.measure().voltage[0] == pytest.approx(12.0)
    assert plant.motor_speed()[0] == pytest.approx(12.0 / plant.description.motors[0]
                                                   .back_emf_constant, rel=1e-4)
    plant = motor_plant(voltage_limit=6.0)
    run_constant(plant, -100.0, 0.05)
    assert plant.measure().voltage[0] == pytest.approx(-6.0)


def test_current_limit_holds():
    plant = Plant({'robot': 'single_link', 'gravity': False, 'current_limit': 2.0})
    peak = 0.0
    plant.command([100.0])
    for _ in range(300):
        plant.step()
        peak = max(peak, abs(plant.motor_current()[0]))
    assert peak <= 2.0 * 1.001
    assert peak > 1.9  # the limit, not something lower, is what binds
    # without the limit the same command draws the stall current
    free = Plant({'robot': 'single_link', 'gravity': False})
    free.command([12.0])
    free.step()
    assert free.motor_current()[0] > 5.0


def test_current_limit_window_binds_only_the_motors_that_have_a_limit():
    """V in [K_b w - R I_max, K_b w + R I_max] on a limited motor; an unlimited one passes
    its voltage through (the mixed case, and every motor limited)."""
    from sim_bridge.motors import DriveArrays, current_limited_voltage
    mixed = DriveArrays(voltage_limit=np.full(2, 12.0), current_limit=np.array([2.0, 0.0]),
                        resistance=np.full(2, 2.0), back_emf_constant=np.full(2, 0.5))
    speed, volts = np.array([4.0, 4.0]), np.array([10.0, 10.0])
    assert current_limited_voltage(volts, speed, mixed).tolist() == [0.5 * 4.0 + 4.0, 10.0]
    assert current_limited_voltage(-volts, speed, mixed).tolist() == [0.5 * 4.0 - 4.0, -10.0]
    both = DriveArrays(voltage_limit=np.full(2, 12.0), current_limit=np.full(2, 2.0),
                       resistance=np.full(2, 2.0), back_emf_constant=np.full(2, 0.5))
    assert (mixed.all_current_limited, both.all_current_limited) == (False, True)
    assert current_limited_voltage(volts, speed, both).tolist() == [6.0, 6.0]
    assert current_limited_voltage(np.array([3.0, 1.0]), speed, both).tolist() == [3.0, 1.0]


@pytest.mark.parametrize('bad, reason', [
    ([float('nan')], 'motor_voltage[0]=nan is not finite'),
    ([float('inf')], 'motor_voltage[0]=inf is not finite'),
    ([1.0, 2.0], 'motor_voltage has 2 values, expected 1 (one per motor: motor)'),
    ('abc', 'motor_voltage is not a vector of numbers'),
])
def test_bad_commands_are_rejected_counted_and_the_last_safe_one_held(bad, reason):
    plant = motor_plant()
    plant.command([3.0])
    with pytest.raises(CommandError) as error:
        plant.command(bad)
    assert str(error.value).startswith(reason)
    assert plant.rejected_commands == 1
    assert plant.last_rejection == str(error.value)
    plant.step()
    assert plant.measure().voltage[0] == pytest.approx(3.0)


def test_a_command_is_held_as_a_copy_within_each_drives_own_limit():
    plant = Plant({'robot': 'arm7', 'gravity': False})  # V_max 12 V and 24 V
    v_max = np.array([m.voltage_limit for m in plant.description.motors])
    inside = np.linspace(-11.0, 11.0, 7)
    held = plant.command(inside)
    assert np.array_equal(held, inside) and held is not inside
    inside[0] = 5.0  # the caller's array changes; the drives hold what they were given
    assert plant._command[0] == -11.0
    beyond = np.full(7, 20.0)  # inside the 24 V drives' limits, beyond the 12 V ones'
    assert np.array_equal(plant.command(beyond), np.minimum(beyond, v_max))
    assert np.array_equal(plant.command(-2 * v_max), -v_max)
    assert np.array_equal(plant.command(np.arange(7)), np.arange(7.0))  # ints: converted
    for bad in (np.full(7, np.nan), np.full(7, np.inf), np.zeros(6)):
        with pytest.raises(CommandError):
            plant.command(bad)
    assert plant.rejected_commands == 3
    assert np.array_equal(plant._command, np.arange(7.0))  # the last good one is kept


def test_a_controller_clamps_to_each_drives_own_limit_and_keeps_nan():
    from robot_control.controllers import JointPD
    plant = Plant({'robot': 'arm7', 'gravity': False})  # V_max 12 V and 24 V
    v_max = np.array([m.voltage_limit for m in plant.description.motors])
    controller = JointPD(plant.description, {})
    inside = np.linspace(-11.0, 11.0, 7)
    assert controller.saturate(inside) is inside  # inside every limit: its own clamp
    beyond = np.full(7, 20.0)  # inside the 24 V drives' limits, beyond the 12 V ones'
    assert np.array_equal(controller.saturate(beyond), np.minimum(beyond, v_max))
    assert np.array_equal(controller.saturate(-2 * v_max), -v_max)
    for at in (0, 3):  # (Python's min and max pass over a NaN that is not first)
        odd = inside.copy()
        odd[at] = np.nan
        out = controller.saturate(odd)
        assert np.isnan(out[at]) and np.array_equal(np.delete(out, at), np.delete(odd, at))
