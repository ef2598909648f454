"""Encoders: quantised angles, velocity from counts, seeded noise."""

import numpy as np
import pytest

from sim_bridge.plant import Plant


def test_angle_is_a_multiple_of_the_count_at_the_joint():
    plant = Plant({'robot': 'single_link', 'gravity': False, 'encoder_counts_per_rev': 4096})
    r = plant.description.gear_ratios[0]
    quantum = 2 * np.pi / (4096 * r)
    plant.command([3.0])
    for _ in range(137):
        plant.step()
        measured = plant.measure().position[0]
        counts = measured / quantum
        assert counts == pytest.approx(round(counts), abs=1e-6)
    true_angle = plant.data.qpos[0]
    assert 0.0 <= true_angle - measured < quantum  # floor: never ahead of the truth


def test_velocity_comes_from_counts_not_from_the_simulator():
    plant = Plant({'robot': 'single_link', 'gravity': False})
    dt = plant.parameters['control_period']
    plant.command([6.0])
    previous = plant.measure().position[0]
    for _ in range(50):
        plant.step()
        sample = plant.measure()
        assert sample.velocity[0] == pytest.approx((sample.position[0] - previous) / dt,
                                                   abs=1e-9)
        previous = sample.position[0]
    true_speed = plant.data.qvel[0]
    assert sample.velocity[0] != true_speed
    assert sample.velocity[0] == pytest.approx(true_speed, rel=0.05)


def test_velocity_filter_smooths_the_count_difference():
    raw = Plant({'robot': 'single_link', 'gravity': False})
    smooth = Plant({'robot': 'single_link', 'gravity': False, 'velocity_filter_cutoff': 50.0})
    spreads = []
    for plant in (raw, smooth):
        plant.command([0.4])
        values = []
        for _ in range(400):
            plant.step()
            values.append(plant.measure().velocity[0])
        spreads.append(np.std(np.diff(values[200:])))
    assert spreads[1] < 0.5 * spreads[0]


def test_noise_is_seeded():
    def trace(seed):
        plant = Plant({'robot': 'single_link', 'gravity': False, 'encoder_noise_counts': 2.0,
                       'current_noise': 0.01, 'seed': seed})
        plant.command([2.0])
        out = []
        for _ in range(50):
            plant.step()
            sample = plant.measure()
            out.append(np.concatenate([sample.position, sample.current]))
        return np.array(out)
    assert np.array_equal(trace(3), trace(3))
    assert not np.array_equal(trace(3), trace(4))
