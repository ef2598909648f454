"""``robot-control``: the embedded mode (no ROS needed).

    robot-control run CONFIG.yaml [--duration S] [--record OUT.mcap] [--plot OUT.png]
    robot-control robots
    robot-control replay BAG.mcap --params CONFIG.yaml [--tolerance 1e-9]
    robot-control plan CONFIG.yaml [--planner P] [--goal Q...] [--plot OUT.png] [--run]
    robot-control plot BAG [--scenario CONFIG.yaml] [--output OUT.png]
    robot-control study STUDY.yaml --out RESULTS.parquet | study show | study plot
"""

from __future__ import annotations

import argparse
import math
import os
import sys
from pathlib import Path
from typing import Sequence

from robot_control.errors import ConfigError, RobotControlError


PLOT_FORMATS = ('.png', '.pdf', '.svg')
LOG_ROWS = 20_000  # what the plot and the summary keep of a long run (memory stays flat)


def _writable(path: Path, what: str) -> None:
    """Refuse an output path that is a directory or cannot be written, before any work."""
    if path.is_dir():
        raise ConfigError(f'--{what} {path}: is a directory; give a file name')
    parent = path.parent if str(path.parent) else Path('.')
    probe = parent
    while not probe.exists():
        probe = probe.parent
    if not probe.is_dir() or not os.access(probe, os.W_OK) or \
            (path.exists() and not os.access(path, os.W_OK)):
        raise ConfigError(f'--{what} {path}: cannot write there')


def _check_run_outputs(args: argparse.Namespace, period: float) -> None:
    """Every bad argument of ``run`` refused in one line before the simulation starts."""
    duration = args.duration
    if not math.isfinite(duration) or duration <= 0.0:
        raise ConfigError(f'--duration {duration:g}: give a finite number of seconds > 0')
    if duration < period:
        raise ConfigError(f'--duration {duration:g}: shorter than one control period '
                          f'({period:g} s): nothing would run')
    outputs = {'record': args.record, 'plot': args.plot}
    config = Path(args.config).resolve()
    for what, value in outputs.items():
        if value is None:
            continue
        path = Path(value)
        if path.resolve() == config:
            raise ConfigError(f'--{what} {path}: is the parameter file; an input is never '
                              'overwritten')
        _writable(path, what)
    if args.record and args.plot and Path(args.record).resolve() == Path(args.plot).resolve():
        raise ConfigError(f'--record and --plot are the same file ({args.record})')
    if args.plot and Path(args.plot).suffix.lower() not in PLOT_FORMATS:
        raise ConfigError(f'--plot {args.plot}: the name must end in one of '
                          f'{", ".join(PLOT_FORMATS)}')


def _run(args: argparse.Namespace) -> int:
    from robot_control.plotting import final_error, plot_run
    from robot_control.replay import sim_parameters
    from robot_control.runner import run
    from robot_control.scenario import load_scenario
    if args.record:  # the bag's writer process starts while this one loads the scenario
        from robot_control.bag_blocks import start_writer_process
        start_writer_process()
    scenario = load_scenario(args.config)
    sim = sim_parameters(scenario)
    if sim['mode'] != 'lockstep':
        raise ConfigError(f'{args.config}: sim_bridge mode={sim["mode"]!r}: the embedded runner '
                          'runs lockstep only (realtime pacing needs the ROS graph: ros2 launch '
                          'robot_control sim.launch.py mode:=realtime)')
    _check_run_outputs(args, sim['control_period'])
    log = run(scenario, args.duration, record=args.record, max_log_rows=LOG_ROWS)
    ticks = int(round(args.duration / sim['control_period']))
    ran = f' (stopped after {log.ticks} of {ticks} ticks)' if log.ticks < ticks else ''
    print(f'ran {scenario.controller_name} on {scenario.sim.get("robot", "single_link")} for '
          f'{args.duration:g} s of sim time ({ticks} ticks){ran}')
    state = log.final_state
    if 'position_error' in state:  # task space: the tool's error, not the joints'
        print('final tool position error x - x_d [m]: '
              + ' '.join(f'{e:+.6f}' for e in state['position_error']))
    else:
        print('final error [rad]: ' + ' '.join(f'{e:+.5f}' for e in final_error(log)))
    if 'measured_wrench' in state:
        print('final wrench F_e (tared, compliance frame) [N, N.m]: '
              + ' '.join(f'{f:+.4f}' for f in state['measured_wrench']))
    if log.rejected_commands:
        print(f'rejected commands: {log.rejected_commands}')
    if log.measurement_faults:
        print(f'non-finite measurements: {log.measurement_faults} (the controller held its '
              'output, then zero volts)')
    if log.recording_error:
        print(f'robot-control: warning: {log.recording_error}; the bag up to then is readable '
              f'(robot-control bag recover {args.record} FIXED.mcap completes it)',
              file=sys.stderr)
    if args.record:
        print(f'bag:  {Path(args.record).resolve()}')
    if args.plot:
        print(f'plot: {plot_run(log, args.plot, Path(args.config).stem).resolve()}')
    if log.fault:
        print(f'robot-control: fault: {log.fault}', file=sys.stderr)
        return 1
    return 0


def _robots(args: argparse.Namespace) -> int:
    from sim_bridge.robots import ROBOTS, build_robot
    for name in ROBOTS:
        _, description = build_robot(name)
        motors = ', '.join(f'r={m.gear_ratio:g}' for m in description.motors)
        print(f'{name:15s} joints={",".join(description.joint_names)} motors: {motors}'
              f'{"  F/T sensor" if description.has_ft_sensor else ""}')
    return 0


def _replay(args: argparse.Namespace) -> int:
    from robot_control.replay import replay
    report = replay(args.bag, args.params, args.tolerance)
    for line in report.lines():
        print(line)
    return 0 if report.ok else 1


def _plot(args: argparse.Namespace) -> int:
    from robot_control.plotting import plot_bag
    bag = Path(args.bag)
    output = Path(args.output) if args.output else bag.with_suffix('.png')
    if output.suffix.lower() not in PLOT_FORMATS:
        raise ConfigError(f'--output {output}: the name must end in one of '
                          f'{", ".join(PLOT_FORMATS)}')
    inputs = [bag] + ([Path(args.scenario)] if args.scenario else [])
    if any(output.resolve() == p.resolve() for p in inputs):
        raise ConfigError(f'--output {output}: is an input; an input is never overwritten')
    _writable(output, 'output')
    for line in plot_bag(bag, output, args.scenario, args.joint).lines():
        print(line)
    return 0


def _bag_recover(args: argparse.Namespace) -> int:
    from robot_control.bag import recover_bag
    written, contents = recover_bag(args.bag, args.output)
    print(f'recovered {written} messages into {Path(args.output).resolve()}')
    if contents.truncated:
        print(f'the source ended mid-record ({contents.problem}): that part is lost')
    for chunk in contents.corrupt:
        print(f'corrupt chunk dropped: {chunk.describe()}')
    return 0


def _analyze(args: argparse.Namespace) -> int:
    from robot_control.scenario import load_scenario
    for name, value in (('--omega-n', args.omega_n), ('--zeta', args.zeta)):
        if value is not None and not (math.isfinite(value) and value > 0.0):
            raise ConfigError(f'{name} {value:g}: must be a finite number > 0')
    from robot_control.tuning import analyze
    for line in analyze(load_scenario(args.config), args.omega_n, args.zeta):
        print(line)
    return 0


def _plan(args: argparse.Namespace) -> int:
    """Plan the scenario's ``planner`` section (notes end of §4); plot it; run it."""
    from robot_control.planning.request import plan, resolve
    from robot_control.replay import robot_description
    from robot_control.scenario import PLANNER_SECTION, load_scenario
    from sim_bridge.parameters import SIM_BRIDGE_PARAMETERS
    scenario = load_scenario(args.config)
    if args.plot:
        _writable(Path(args.plot), 'plot')
    robot = robot_description(scenario)
    values = dict(scenario.extra.get(PLANNER_SECTION, {}))
    for name in ('planner', 'seed'):
        if getattr(args, name) is not None:
            values[name] = getattr(args, name)
    if args.goal:
        values['goal'] = list(args.goal)
    values = resolve(values, robot.n_joints)
    sim = SIM_BRIDGE_PARAMETERS.resolve(dict(scenario.sim), robot.n_joints)
    start = values['start'] or sim['initial_position'] or [0.0] * robot.n_joints
    outcome = plan(robot.name, robot.joint_names, values, start)
    for line in outcome.lines():
        print(line)
    if not outcome.result.success:
        return 1
    if args.plot:
        from robot_control.planning.collision import CollisionChecker
        from robot_control.planning.plotting import plot_plan
        checker = CollisionChecker(robot.name, outcome.scene)
        print(f'plot: {plot_plan(outcome.result, checker, args.plot)}')
    if args.run:
        import numpy as np

        from robot_control.runner import run, run_parameters
        seen = {}

        def keep(plant, controller, k) -> None:  # noqa: ARG001
            seen['plant'] = plant
        scene = {'scene': sim['scene'] or outcome.scene, 'paused': False}
        log = run(run_parameters(scenario, sim=scene), outcome.followed.t_end + 0.5,
                  trajectory=outcome.followed, on_tick=keep)
        error = np.abs(np.asarray(log.position)[:, :robot.n_joints]
                       - np.asarray(log.desired)).max()
        print(f'run: {scenario.controller_name} followed it to t={log.time[-1]:.3f} s; largest '
              f'|q - q_d| = {error:.3g} rad; obstacle contacts (MuJoCo): '
              f'{seen["plant"].contact_ticks} ticks')
        return 0 if outcome.followed_free and seen['plant'].contact_ticks == 0 else 1
    return 0 if outcome.followed_free else 1


def _params(args: argparse.Namespace) -> int:
    from robot_control.docs import all_parameter_tables
    print(all_parameter_tables())
    return 0


def _study(args: argparse.Namespace) -> int:
    from robot_control.study.cli import main as study_main
    return study_main((['-h'] if args.study_help else []) + args.arguments)


def parser() -> argparse.ArgumentParser:
    """The command line."""
    top = argparse.ArgumentParser(prog='robot-control', description=__doc__.splitlines()[0])
    sub = top.add_subparsers(dest='command', required=True)
    run_p = sub.add_parser('run', help='run a scenario (plant + controller) in lockstep')
    run_p.add_argument('config', help='ROS 2 parameter file (config/*.yaml)')
    run_p.add_argument('--duration', type=float, default=2.0, help='sim seconds (default 2)')
    run_p.add_argument('--record', help='write an MCAP bag here')
    run_p.add_argument('--plot', help='write a PNG plot here')
    run_p.set_defaults(func=_run)
    robots_p = sub.add_parser('robots', help='list the robots')
    robots_p.set_defaults(func=_robots)
    analyze_p = sub.add_parser('analyze', help='poles, bounds and errors the theory predicts '
                               "for a scenario's gains")
    analyze_p.add_argument('config')
    analyze_p.add_argument('--omega-n', type=float, help='also design gains for this omega_n')
    analyze_p.add_argument('--zeta', type=float, default=0.7, help='... and this zeta')
    analyze_p.set_defaults(func=_analyze)
    params_p = sub.add_parser('params', help='every node parameter (markdown, as in README)')
    params_p.set_defaults(func=_params)
    replay_p = sub.add_parser('replay', help='feed a bag through a controller, no simulator, '
                              'and compare its commands with the recorded ones')
    replay_p.add_argument('bag', help='MCAP bag (robot-control run --record, or ros2 bag)')
    replay_p.add_argument('--params', required=True,
                          help='ROS 2 parameter file configuring the controller (config/*.yaml)')
    replay_p.add_argument('--tolerance', type=float, default=1e-9,
                          help='largest allowed |replayed - recorded| (default 1e-9)')
    replay_p.set_defaults(func=_replay)
    plan_p = sub.add_parser('plan', help="plan the scenario's planner section: a collision-"
                            'free timed path (potential field, PRM, RRT, RRT-Connect)')
    plan_p.add_argument('config', help='parameter file with a planner section')
    plan_p.add_argument('--planner', choices=('rrt_connect', 'rrt', 'prm', 'potential_field'))
    plan_p.add_argument('--goal', type=float, nargs='+', help='goal joint angles [rad]')
    plan_p.add_argument('--seed', type=int)
    plan_p.add_argument('--plot', help='C-space and workspace picture (PNG)')
    plan_p.add_argument('--run', action='store_true', help='then follow it in the embedded '
                        'simulation (obstacles present) and count contacts')
    plan_p.set_defaults(func=_plan)
    plot_p = sub.add_parser('plot', help='plot a bag (joints, commands, wrench, controller '
                            'state) with its step metrics, and the predicted step response')
    plot_p.add_argument('bag', help='MCAP bag (robot-control run --record, the recorder node, '
                        'or the directory of ros2 bag record -s mcap)')
    plot_p.add_argument('--scenario', help='parameter file (config/*.yaml) of a PID/PD step: '
                        'overlay the closed-loop step response the analysis predicts')
    plot_p.add_argument('--output', help='the image to write (default: the bag with .png)')
    plot_p.add_argument('--joint', help='plot and measure this joint only')
    plot_p.set_defaults(func=_plot)
    bag_p = sub.add_parser('bag', help='bag tools')
    bag_sub = bag_p.add_subparsers(dest='bag_command', required=True)
    recover_p = bag_sub.add_parser('recover', help='write a complete bag (summary, footer) from '
                                   'one a crash left, or a truncated or corrupt one')
    recover_p.add_argument('bag', help='the damaged MCAP file (or ros2 bag directory)')
    recover_p.add_argument('output', help='the complete MCAP to write')
    recover_p.set_defaults(func=_bag_recover)
    study_p = sub.add_parser('study', add_help=False, help='many runs: sweeps, Monte Carlo, '
                             'robustness maps (robot-control study -h; docs/studies.md)')
    study_p.add_argument('-h', '--help', action='store_true', dest='study_help')
    study_p.add_argument('arguments', nargs=argparse.REMAINDER)
    study_p.set_defaults(func=_study)
    return top


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point; errors of the user's making print one line and exit 2."""
    args = parser().parse_args(argv)
    try:
        return args.func(args)
    except RobotControlError as error:
        print(f'robot-control: error: {error}', file=sys.stderr)
        return 2
    except BrokenPipeError:  # `robot-control replay ... | head -2`: the reader left, fine
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0


if __name__ == '__main__':
    sys.exit(main())
