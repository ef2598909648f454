"""Instructions per tick, counted by callgrind: the embedded loop against the bare libraries,
and a recorded tick against an unrecorded one -- numbers that do not drift with the machine.

    .venv/bin/python bench/bench_instructions.py [--ticks N]     (needs valgrind)

Wall-clock ratios on a shared machine swing by 10-30 % within minutes, more than a 5 % effect;
an instruction count does not (it weighs every instruction alike, so it is a cross-check of
the wall-clock rows, not a replacement). Each case runs in a fresh process under
``valgrind --tool=callgrind --toggle-collect=functools_reduce``: its ticks run inside one
``functools.reduce`` call, so only they are counted, after 200 ticks of warm-up; with
PYTHONHASHSEED=0 and OPENBLAS_NUM_THREADS=1 (idle OpenBLAS threads spin, and callgrind counts
them) two runs agree to a few instructions. The cases: the loop ``bench_embedded_loop`` times
(measure, reference, the controller's step, command, plant step) and its floor (mj_step plus
the bare numpy law) per robot; ``config/single_link_step.yaml``'s loop with and without its
``BagRecorder`` (the recording rows of ``bench_recording``).
"""

from __future__ import annotations

import argparse
import functools
import os
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Callable

from table import Row, markdown

REPO = Path(__file__).resolve().parents[1]
ROBOTS = ('single_link', 'two_link_arm', 'arm7')
WARM_UP = 200


def _loop_steps(robot: str, bare: bool) -> Callable[[int], None]:
    """``steps(count)``: ticks of the embedded loop on ``robot`` (sine PD, no gravity), the
    loop ``bench_embedded_loop`` times, or of its floor."""
    import mujoco
    import numpy as np
    from bench_embedded_loop import loop_objects, runner_loop
    plant, controller = loop_objects(robot)
    if bare:
        model, data, n = plant.model, mujoco.MjData(plant.model), plant.description.n_joints
        kp, kd, limit = controller.kp, controller.kd, plant.description.voltage_limits
        q, qd, q_d = np.zeros(n), np.zeros(n), np.full(n, 0.1)

        def steps(count: int) -> None:
            for _ in range(count):
                data.ctrl[:n] = np.minimum(np.maximum(kp * (q_d - q) - kd * qd, -limit), limit)
                mujoco.mj_step(model, data, plant.substeps)
        return steps
    loop = runner_loop(plant, controller, 0.001)
    return lambda count: loop(count, None)


def _run_steps(recorded: bool, folder: str) -> Callable[[int], None]:
    """``steps(count)``: ticks of ``runner.run``'s loop on single_link_step
    (``bench_recording``'s), recorded or not."""
    from bench_embedded_loop import runner_loop
    from bench_recording import CONFIG

    from robot_control.bag_blocks import start_writer_process
    from robot_control.runner import BagRecorder, build
    from robot_control.scenario import load_scenario
    scenario = load_scenario(CONFIG)
    plant, controller = build(scenario)
    robot, dt = plant.description, plant.parameters['control_period']
    recorder = None
    if recorded:
        start_writer_process()
        recorder = BagRecorder(Path(folder) / 'counted.mcap', scenario.controller_name, dt,
                               robot.joint_names, robot.motor_joint_names, None)
    loop = runner_loop(plant, controller, dt)
    return lambda count: loop(count, recorder)


def _count(case: str, ticks: int) -> float:
    """Instructions per tick of ``case``, counted by callgrind in a fresh process."""
    environment = dict(os.environ, PYTHONHASHSEED='0', OPENBLAS_NUM_THREADS='1')
    command = ['valgrind', '--tool=callgrind', '--callgrind-out-file=/dev/null',
               '--toggle-collect=functools_reduce', sys.executable, __file__,
               '--case', case, '--ticks', str(ticks)]
    done = subprocess.run(command, cwd=REPO, env=environment, capture_output=True, text=True,
                          check=True)
    counted = re.search(r'Collected : (\d+)', done.stderr)
    if counted is None:
        raise RuntimeError(f'callgrind counted nothing for {case}: {done.stderr[-500:]}')
    return int(counted.group(1)) / ticks


def _serve(case: str, ticks: int) -> None:
    """The counted process: build the case, warm up, then the ticks inside one reduce call."""
    sys.path.insert(0, str(REPO))
    kind, _, name = case.partition(':')
    with tempfile.TemporaryDirectory() as folder:
        steps = (_loop_steps(name, kind == 'bare') if kind in ('loop', 'bare')
                 else _run_steps(kind == 'recorded', folder))
        import gc
        gc.disable()  # (as runner.run does)
        steps(WARM_UP)
        functools.reduce(lambda _, __: steps(ticks), range(1), None)


def rows(quick: bool = False, ticks: int | None = None) -> list[Row]:
    """The rows, or none where valgrind is not installed (``bench/run`` goes on without)."""
    from concurrent.futures import ThreadPoolExecutor
    if shutil.which('valgrind') is None:
        return []
    ticks = ticks or (500 if quick else 2000)
    cases = [f'{kind}:{robot}' for robot in ROBOTS for kind in ('loop', 'bare')]
    cases += ['plain:', 'recorded:']
    with ThreadPoolExecutor(os.cpu_count() or 1) as pool:  # (counts do not depend on load)
        counts = dict(zip(cases, pool.map(lambda case: _count(case, ticks), cases)))
    out = []
    for robot in ROBOTS:
        ours, bare = counts[f'loop:{robot}'], counts[f'bare:{robot}']
        out.append(Row('embedded loop, instructions a tick', robot, f'{ours / 1e3:.1f}k',
                       f'{bare / 1e3:.1f}k (mj_step + numpy law)', bare / ours))
    plain, recorded = counts['plain:'], counts['recorded:']
    out.append(Row('recording, instructions a tick', 'single_link_step',
                   f'{recorded / 1e3:.1f}k', f'{plain / 1e3:.1f}k unrecorded',
                   plain / recorded))
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--ticks', type=int, default=2000, help='ticks counted per case')
    parser.add_argument('--case', help=argparse.SUPPRESS)  # (the counted process)
    args = parser.parse_args()
    if args.case is not None:
        _serve(args.case, args.ticks)
        return
    if shutil.which('valgrind') is None:
        sys.exit('bench_instructions: needs valgrind (apt install valgrind)')
    print(markdown(rows(ticks=args.ticks)))


if __name__ == '__main__':
    main()
