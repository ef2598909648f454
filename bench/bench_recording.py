"""Recording overhead and memory of the embedded 1 kHz loop, short and long runs, and replay
throughput, same run.

    .venv/bin/python bench/bench_recording.py [SECONDS ...]   (default: 10 600)

For each duration, ``robot-control run config/single_link_step.yaml`` with and without
``--record``, each in a fresh process: wall time, the overhead of recording, and the peak
resident memory (ru_maxrss) -- which stays flat when the log keeps a bounded number of rows
and the writer keeps no growing state. Then ``robot-control replay`` of the shortest bag, in
ticks per second, next to reading and decoding the same bag with mcap's reader alone.
"""

from __future__ import annotations

import gc
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from bench_embedded_loop import runner_loop
from table import Row

REPO = Path(__file__).resolve().parents[1]
CONFIG = REPO / 'config' / 'single_link_step.yaml'
PROBE = '''
import os, resource, sys
from robot_control.cli import main
code = main(sys.argv[1:])
try:  # the bag writer leaves on its own once the bag is whole: waited for, so it is counted
    while True:
        os.wait()
except ChildProcessError:
    pass
print('maxrss', max(resource.getrusage(who).ru_maxrss
                    for who in (resource.RUSAGE_SELF, resource.RUSAGE_CHILDREN)))
sys.exit(code)
'''


def measure(seconds: float, record: Path | None) -> tuple[float, float]:
    """(wall seconds, peak memory MB: the run's process or the bag writer's, the larger) of
    one run in a fresh process."""
    command = [sys.executable, '-c', PROBE, 'run', str(CONFIG), '--duration', f'{seconds:g}']
    if record is not None:
        command += ['--record', str(record)]
    start = time.perf_counter()
    output = subprocess.run(command, cwd=REPO, capture_output=True, text=True, check=True)
    wall = time.perf_counter() - start
    rss = next(int(line.split()[1]) for line in output.stdout.splitlines()
               if line.startswith('maxrss'))
    return wall, rss / 1024.0


def replay_rates(bag: Path) -> tuple[float, float, float]:
    """(ticks, replay ticks/s, bare read+decode ticks/s) of a recorded bag."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    from robot_control.replay import replay
    start = time.perf_counter()
    report = replay(bag, CONFIG)
    ours = time.perf_counter() - start
    start = time.perf_counter()
    with open(bag, 'rb') as stream:
        for _ in make_reader(stream, decoder_factories=[DecoderFactory()]) \
                .iter_decoded_messages(log_time_order=False):
            pass
    bare = time.perf_counter() - start
    return report.ticks, report.ticks / ours, report.ticks / bare


def paired_tick_cost(ticks: int, folder: Path, block: int = 1000) -> tuple[float, float]:
    """(plain, recorded) microseconds per tick of the runner's loop body, two copies of the
    scenario stepped in turn in this process, ``block`` ticks at a time, each copy recorded
    on every other block (into its own bag: the ticks of its recorded blocks) -- so that the
    recorded and the plain ticks are the same code on the same data, seen by the machine at
    the same moments: the cost of recording without the drift between runs, and without
    the difference between two copies of one loop (up to ~5 % here, from where their
    objects lie)."""
    from robot_control.bag_blocks import start_writer_process
    from robot_control.runner import BagRecorder, build
    from robot_control.scenario import load_scenario
    scenario = load_scenario(CONFIG)
    loops, recorders = [], []
    for copy in range(2):
        plant, controller = build(scenario)
        robot, dt = plant.description, plant.parameters['control_period']
        start_writer_process()
        recorder = BagRecorder(folder / f'paired{copy}.mcap', scenario.controller_name, dt,
                               robot.joint_names, robot.motor_joint_names,
                               robot.ft_frame if robot.has_ft_sensor else None)
        recorders.append(recorder)
        loops.append(runner_loop(plant, controller, dt))
    spent = {False: 0.0, True: 0.0}  # by recorded
    clock = time.perf_counter
    gc.disable()  # as runner.run does
    try:
        for number, start in enumerate(range(0, ticks, block)):
            for copy, steps in enumerate(loops):
                recorded = (number + copy) % 2 == 1
                began = clock()
                steps(min(block, ticks - start), recorders[copy] if recorded else None)
                spent[recorded] += clock() - began
        began = clock()
        for recorder in recorders:
            recorder.close()
        spent[True] += clock() - began
    finally:
        gc.enable()
    return spent[False] / ticks * 1e6, spent[True] / ticks * 1e6


def rows(quick: bool = False, durations: list[float] | None = None) -> list[Row]:
    durations = durations or ([10.0, 60.0] if quick else [10.0, 600.0])
    out, memory = [], []
    with tempfile.TemporaryDirectory() as folder:
        for seconds in durations:
            bag = Path(folder) / f'run{seconds:g}.mcap'
            # alternated: this machine's speed drifts by 10-30 % within minutes (other
            # tenants), more than the overhead measured. Short runs (start-up mostly): the
            # best of five each. Long runs, whose pairs drift apart less than the best of
            # each does: the pair of the median ratio of three adjacent pairs
            if seconds <= 60:
                runs = [(measure(seconds, None), measure(seconds, bag)) for _ in range(5)]
                plain = min(p[0] for p, _ in runs)
                recorded = min(r[0] for _, r in runs)
            else:
                runs = [(measure(seconds, None), measure(seconds, bag)) for _ in range(3)]
                (plain, _), (recorded, _) = sorted(runs, key=lambda pr: pr[0][0] / pr[1][0])[1]
            recorded_mb = max(r[1] for _, r in runs)
            memory.append(recorded_mb)
            out.append(Row('recording, embedded 1 kHz', f'{seconds:g} s of sim',
                           f'{recorded:.2f} s wall', f'{plain:.2f} s wall unrecorded',
                           plain / recorded, '>= 0.95 (<= 5 % overhead)'))
        out.append(Row('peak memory, recorded run', f'{durations[-1]:g} s vs {durations[0]:g} s',
                       f'{memory[-1]:.0f} MB', f'{memory[0]:.0f} MB', memory[0] / memory[-1],
                       '>= 0.83 (within 20 %)'))
        paired = durations[-1]
        plain_us, recorded_us = paired_tick_cost(int(round(paired / 0.001)), Path(folder))
        out.append(Row('recording, one tick', f'paired in one process, {paired:g} s of sim',
                       f'{recorded_us:.1f} us', f'{plain_us:.1f} us unrecorded',
                       plain_us / recorded_us, '>= 0.95 (<= 5 % overhead)'))
        ticks, ours, bare = replay_rates(Path(folder) / f'run{durations[0]:g}.mcap')
        out.append(Row('replay', f'{durations[0]:g} s bag, {ticks} ticks',
                       f'{ours:.0f} ticks/s', f'{bare:.0f} ticks/s (mcap read + decode)',
                       ours / bare))
    return out


def main() -> None:
    durations = [float(a) for a in sys.argv[1:]] or [10.0, 600.0]
    with tempfile.TemporaryDirectory() as folder:
        print(f'{"sim s":>6s} {"plain s":>8s} {"recorded s":>10s} {"overhead":>9s} '
              f'{"MB plain":>9s} {"MB recorded":>11s} {"bag MB":>7s}')
        for seconds in durations:
            bag = Path(folder) / f'run{seconds:g}.mcap'
            plain, plain_mb = measure(seconds, None)
            recorded, recorded_mb = measure(seconds, bag)
            print(f'{seconds:6g} {plain:8.2f} {recorded:10.2f} '
                  f'{100 * (recorded - plain) / plain:8.1f}% {plain_mb:9.0f} {recorded_mb:11.0f} '
                  f'{bag.stat().st_size / 1e6:7.1f}')


if __name__ == '__main__':
    main()
