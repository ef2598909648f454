"""Embedded loop per tick vs a bare ``mj_step`` loop plus the bare numpy law, same run.

    .venv/bin/python bench/bench_embedded_loop.py [--quick]

Per robot at 1 kHz control and a 1 ms physics step: microseconds per tick of the loop the
runner runs (measure, reference, the controller's step, command, plant step) against the
floor -- a bare loop of the same compiled model (set ctrl, mj_step) plus the same PD law as a
bare numpy expression on preallocated arrays. Ratio = floor / ours (goal >= 0.5 on the
two-link arm, >= 0.4 on arm7).
"""

from __future__ import annotations

import argparse
import time
from typing import Any, Callable

import mujoco
import numpy as np

from robot_control.controllers import JointPD
from sim_bridge.plant import Plant
from table import Row, markdown

ROBOTS = ('single_link', 'two_link_arm', 'arm7')
GOALS = {'two_link_arm': '>= 0.5', 'arm7': '>= 0.4'}


def best_us(work, ticks: int, repeat: int = 3) -> float:
    """Microseconds per tick, best of ``repeat``."""
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        work()
        times.append(time.perf_counter() - start)
    return min(times) / ticks * 1e6


def loop_objects(robot: str, physics_step: float = 0.001) -> tuple[Plant, JointPD]:
    """The plant (no gravity, 1 kHz control) and the sine PD the embedded loop runs."""
    plant = Plant({'robot': robot, 'physics_step': physics_step, 'control_period': 0.001,
                   'gravity': False})
    return plant, JointPD(plant.description, {'reference.type': 'sine', 'kp': [2.0],
                                              'kd': [0.1]})


def runner_loop(plant: Any, controller: Any, dt: float
                ) -> Callable[[int, Any], None]:
    """``steps(count, recorder)``: ``count`` ticks of ``runner.run``'s loop body (measure,
    reference, the controller's step, command, plant step), each recorded into ``recorder``
    (a BagRecorder) unless it is None."""
    def steps(count: int, recorder: Any) -> None:
        for _ in range(count):
            measurement = plant.measure()
            reference = controller.reference(measurement.time)
            command = controller.step(measurement, reference, dt)
            plant.command(command)
            if recorder is not None:
                recorder.tick(measurement, reference, command, controller.last_state)
            plant.step()
    return steps


def measure(robot: str, seconds: float, physics_step: float = 0.001) -> tuple[float, float,
                                                                                float]:
    """(ours, bare mj_step, bare law) in microseconds per 1 ms tick."""
    plant, controller = loop_objects(robot, physics_step)
    model, data = plant.model, mujoco.MjData(plant.model)
    ticks = int(round(seconds / 0.001))
    substeps = plant.substeps
    n = plant.description.n_joints

    def bare_step() -> None:
        for _ in range(ticks):
            data.ctrl[:n] = 1.0
            mujoco.mj_step(model, data, substeps)

    kp, kd, limit = controller.kp, controller.kd, plant.description.voltage_limits
    q, qd, q_d = np.zeros(n), np.zeros(n), np.full(n, 0.1)

    def bare_law() -> None:
        for _ in range(ticks):
            np.minimum(np.maximum(kp * (q_d - q) - kd * qd, -limit), limit)

    steps = runner_loop(plant, controller, 0.001)

    def ours() -> None:
        plant.reset()
        steps(ticks, None)

    bare_step()  # warm up
    return best_us(ours, ticks), best_us(bare_step, ticks), best_us(bare_law, ticks)


def rows(quick: bool = False) -> list[Row]:
    out = []
    for robot in ROBOTS:
        ours, step, law = measure(robot, 0.5 if quick else 2.0)
        out.append(Row('embedded loop, 1 kHz, 1 ms physics', robot, f'{ours:.1f} us/tick',
                       f'{step:.1f} (mj_step) + {law:.1f} (numpy law) us', (step + law) / ours,
                       GOALS.get(robot, '')))
    return out


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument('--quick', action='store_true')
    print(markdown(rows(parser.parse_args().quick)))


if __name__ == '__main__':
    main()
