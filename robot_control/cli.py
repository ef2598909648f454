"""``robot-control``: the embedded mode (no ROS needed).

    robot-control run CONFIG.yaml [--duration S] [--record OUT.mcap] [--plot OUT.png]
    robot-control robots
    robot-control replay BAG.mcap --params CONFIG.yaml [--tolerance 1e-9]
    robot-control plan CONFIG.yaml [--planner P] [--goal Q...] [--plot OUT.png] [--run]
    robot-control plot BAG [--scenario CONFIG.yaml] [--output OUT.png]
    robot-control urdf ROBOT [-o FILE]
    robot-control video BAG [-o OUT.mp4|.gif|.png] [--params CONFIG.yaml] [--at S] [--size WxH]
    robot-control study STUDY.yaml --out RESULTS.parquet | study show | study plot
    robot-control tune TUNE.yaml --out DIR [--engine pool|ray] [--workers N] [--resume]
"""

from __future__ import annotations

import argparse
import errno
import math
import os
import sys
import tempfile
import warnings
from pathlib import Path
from typing import TYPE_CHECKING, Any, Mapping, Sequence

from robot_control.errors import ConfigError, RobotControlError
from robot_control.outputs import same_file

if TYPE_CHECKING:
    from robot_control.scenario import Scenario


PLOT_FORMATS = ('.png', '.pdf', '.svg')
PLAN_TRACKING_TOLERANCE = 0.05  # rad: `plan --run` off the path by more: it did not follow
LOG_ROWS = 20_000  # what the plot and the summary keep of a long run (memory stays flat)
DESIGN_ZETA = 0.7  # analyze --omega-n without --zeta
LONGEST_RUN = 2**31 - 1  # s: the last sim time a ROS stamp holds (builtin_interfaces/Time.sec)
PROBE_TICKS = 1000  # a recorded run this long measures the bytes a tick of the bag takes
LARGE_BAG = 1 << 30  # bytes: a bag estimated larger is announced before the run


def _writable(path: Path, what: str, inputs: Mapping[Path, str] | None = None,
              replace: bool = True) -> None:
    """Refuse an output path, before any work, that is a directory, one of ``inputs`` (path ->
    what it is; by identity: a hard or symbolic link to one too), an existing file when not
    ``replace``, or a place this process cannot create a file in (tried: a probe file made
    and removed)."""
    label = f'{what} {path}' if what else str(path)
    if path.is_dir():
        raise ConfigError(f'{label}: is a directory; give a file name')
    for source, description in (inputs or {}).items():
        if same_file(path, source):
            raise ConfigError(f'{label}: is {description}; an input is never overwritten')
    if os.path.lexists(path) and not replace:
        raise ConfigError(f'{label}: exists; give another name (or --force to replace it)')
    target = Path(os.path.realpath(path))
    if target.exists() and not target.is_file():  # a device or a pipe: written as it is
        return
    if target.exists() and not os.access(target, os.W_OK):
        raise ConfigError(f'{label}: cannot write there (a read-only file)')
    probe = target.parent
    while not probe.exists():
        probe = probe.parent
    try:
        if not probe.is_dir():
            raise NotADirectoryError(errno.ENOTDIR, os.strerror(errno.ENOTDIR))
        handle, name = tempfile.mkstemp(prefix=f'.{target.name}.probe-', dir=probe)
        os.close(handle)
        os.unlink(name)
    except OSError as error:
        raise ConfigError(f'{label}: cannot write there ({error.strerror or error})') from None


def _plot_output(path: Path, what: str, inputs: Mapping[Path, str] | None = None) -> None:
    """``_writable``, and a name ending in one of PLOT_FORMATS."""
    if path.suffix.lower() not in PLOT_FORMATS:
        raise ConfigError(f'{what} {path}: the name must end in one of '
                          f'{", ".join(PLOT_FORMATS)}')
    _writable(path, what, inputs)


def _scenario(path: str) -> Scenario:
    """The scenario of parameter file ``path``, refused in one line where its controller cannot
    run on its robot (checks the controllers' own models would make with a traceback)."""
    from robot_control.controllers import CONTROLLERS, StateFeedbackController
    from robot_control.controllers.multivariable import ModelBasedController
    from robot_control.replay import robot_description
    from robot_control.scenario import load_scenario
    scenario = load_scenario(path)
    robot = robot_description(scenario)
    law, name = CONTROLLERS[scenario.controller_name], scenario.controller_name
    flexible = robot.spring_stiffness > 0
    if issubclass(law, StateFeedbackController) and not (flexible and robot.n_joints == 1):
        raise ConfigError(f'{path}: {name}: robot {robot.name!r} has no flexible joint (the '
                          'state feedback of notes section 4 is designed for flexible_joint)')
    if issubclass(law, ModelBasedController) and flexible:
        raise ConfigError(f'{path}: {name}: robot {robot.name!r} is not rigid (eq 55 needs '
                          'q = the link joints)')
    _check_sections(path, scenario, robot.n_joints)
    return scenario


def _check_sections(path: str, scenario: Scenario, n_joints: int) -> None:
    """The recorder and planner sections checked against their nodes' ParamSpecs (what
    ``ros2 run`` with this file would refuse), whichever command reads the file."""
    from robot_control.bag import RECORDER_PARAMETERS
    from robot_control.planning.request import resolve
    from robot_control.scenario import PLANNER_SECTION, RECORDER_SECTION
    try:
        if RECORDER_SECTION in scenario.extra:
            RECORDER_PARAMETERS.resolve(dict(scenario.extra[RECORDER_SECTION]),
                                        where=RECORDER_SECTION)
        if PLANNER_SECTION in scenario.extra:
            resolve(scenario.extra[PLANNER_SECTION], n_joints)
    except RobotControlError as error:
        raise ConfigError(f'{path}: {error}') from None


def recorder_output(scenario: Scenario) -> str | None:
    """Where the scenario's recorder section says to write the bag (its ``output``, the
    recorder node's default when the section leaves it out); None without a section."""
    from robot_control.bag import RECORDER_PARAMETERS
    from robot_control.scenario import RECORDER_SECTION
    if RECORDER_SECTION not in scenario.extra:
        return None
    values = RECORDER_PARAMETERS.resolve(dict(scenario.extra[RECORDER_SECTION]),
                                         where=RECORDER_SECTION)
    return str(values['output'])


def _check_run_outputs(args: argparse.Namespace, period: float) -> None:
    """Every bad argument of ``run`` refused in one line before the simulation starts."""
    duration = args.duration
    if not math.isfinite(duration) or duration <= 0.0:
        raise ConfigError(f'--duration {duration:g}: give a finite number of seconds > 0')
    if duration < period:
        raise ConfigError(f'--duration {duration:g}: shorter than one control period '
                          f'({period:g} s): nothing would run')
    if duration > LONGEST_RUN:
        raise ConfigError(f'--duration {duration:g}: beyond the last sim time a ROS stamp holds '
                          f'({LONGEST_RUN} s)')
    config = {Path(args.config): 'the parameter file'}
    if args.record:
        _writable(Path(args.record), '--record', config)
    if args.plot:
        _plot_output(Path(args.plot), '--plot', config)
    if args.record and args.plot and same_file(args.record, args.plot):
        raise ConfigError(f'--record and --plot are the same file ({args.record})')
    if args.video:
        from robot_control.video import check_output
        _writable(Path(args.video), '--video', config)
        check_output(args.video)
        for other, flag in ((args.record, '--record'), (args.plot, '--plot')):
            if other and same_file(other, args.video):
                raise ConfigError(f'--video and {flag} are the same file ({args.video})')


def _size(count: float) -> str:
    """Bytes for a person: '1.6 TB', '300 kB' (powers of 1000, as df -H)."""
    for unit, scale in (('TB', 1e12), ('GB', 1e9), ('MB', 1e6), ('kB', 1e3)):
        if count >= scale:
            return f'{count / scale:.3g} {unit}'
    return f'{count:.0f} B'


def _check_bag_size(args: argparse.Namespace, scenario: Scenario, period: float) -> None:
    """Refuse, before the run, a recording the free disk cannot hold; announce a large one.
    The bytes a tick takes are measured, not guessed: the scenario recorded for PROBE_TICKS
    ticks by the same writer (to a temporary directory), its size over its ticks (the bag's
    fixed part included: an estimate on the high side) times the run's ticks. Runs of fewer
    than 4 x PROBE_TICKS ticks are not probed (a few MB at most)."""
    import shutil
    from robot_control.runner import run
    ticks = int(round(args.duration / period))
    if ticks <= 4 * PROBE_TICKS:
        return
    with tempfile.TemporaryDirectory(prefix='robot-control-probe-') as folder:
        probe = Path(folder) / 'probe.mcap'
        probed = run(scenario, PROBE_TICKS * period, record=probe)
        per_tick = probe.stat().st_size / max(probed.ticks, 1)  # (a fault may end it early)
    estimate = per_tick * ticks
    target = Path(os.path.realpath(args.record)).parent
    while not target.exists():
        target = target.parent
    free = shutil.disk_usage(target).free
    how = (f'{ticks} ticks x {per_tick:.0f} B a tick, measured on a {PROBE_TICKS}-tick '
           'recording')
    if estimate > free:
        raise ConfigError(f'--record {args.record}: the bag would take about '
                          f'{_size(estimate)} ({how}); {target} has {_size(free)} free')
    if estimate > LARGE_BAG:
        print(f'bag: about {_size(estimate)} estimated ({how}; {_size(free)} free)')


def _file_identity(path: str) -> tuple[int, int, int] | None:
    """(device, inode, mtime) of ``path``, None where there is none: a new file differs."""
    try:
        stat = os.stat(path)
    except OSError:
        return None
    return stat.st_dev, stat.st_ino, stat.st_mtime_ns


def _run(args: argparse.Namespace) -> int:
    from robot_control.plotting import final_error, plot_run
    from robot_control.replay import sim_parameters
    from robot_control.runner import run
    if args.record:  # the bag's writer process starts while this one loads the scenario
        from robot_control.bag_blocks import start_writer_process
        start_writer_process()
    if args.video:  # (before MuJoCo is imported: it reads MUJOCO_GL once; where no OpenGL
        # renders, one line says what to install -- before the run, not after it)
        from robot_control.video import INSTALL_HINT, VideoUnavailable, renders, select_gl
        chosen = os.environ.get('MUJOCO_GL')  # (the user's: select_gl does not probe it)
        backend = select_gl()
        if chosen and not renders(backend):
            raise VideoUnavailable(f'MUJOCO_GL={backend} cannot render here; {INSTALL_HINT}')
    scenario = _scenario(args.config)
    sim = sim_parameters(scenario)
    if sim['mode'] != 'lockstep':
        raise ConfigError(f'{args.config}: sim_bridge mode={sim["mode"]!r}: the embedded runner '
                          'runs lockstep only (realtime pacing needs the ROS graph: ros2 launch '
                          'robot_control sim.launch.py mode:=realtime)')
    if not args.record:  # the file's recorder section records as the graph's recorder does
        args.record = recorder_output(scenario)
    _check_run_outputs(args, sim['control_period'])
    if args.record:
        _check_bag_size(args, scenario, sim['control_period'])
    before = _file_identity(args.record) if args.record else None
    try:
        log = run(scenario, args.duration, record=args.record, max_log_rows=LOG_ROWS,
                  warn=lambda line: print(f'robot-control: warning: {line}', file=sys.stderr,
                                          flush=True))
    except KeyboardInterrupt:  # (the runner has closed the bag: complete up to here)
        bag = ''
        if args.record and _file_identity(args.record) not in (None, before):
            from robot_control.bag import bag_topics
            from robot_control.messages import TOPIC_JOINT_STATES
            ticks = bag_topics(args.record).get(TOPIC_JOINT_STATES, 0)
            bag = f'; the bag {Path(args.record).resolve()} is complete ({ticks} ticks)'
        print(f'robot-control: interrupted{bag}', file=sys.stderr)
        return 130
    ticks = int(round(args.duration / sim['control_period']))
    ran = f' (stopped after {log.ticks} of {ticks} ticks)' if log.ticks < ticks else ''
    print(f'ran {scenario.controller_name} on {scenario.sim.get("robot", "single_link")} for '
          f'{args.duration:g} s of sim time ({ticks} ticks){ran}')
    for at, left, taken in log.switches:
        print(f'switch at t={at:.6f} s: the drives from {left} to {taken} (bumpless)')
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
    if args.record and not log.recording_error:
        print(f'bag:  {Path(args.record).resolve()}')
    if args.plot:
        print(f'plot: {plot_run(log, args.plot, Path(args.config).stem).resolve()}')
    if args.video:  # from the run's own log: no bag needed
        from robot_control.video import render_tracks, tracks_of_log
        positions, wrench = tracks_of_log(log)
        for line in render_tracks(positions, wrench, args.video, scenario).lines():
            print(f'video: {line}')
    if log.fault:
        print(f'robot-control: fault: {log.fault}', file=sys.stderr)
    if log.recording_error:  # (the run went on; the writer removed the unfinished bag)
        print(f'robot-control: error: --record {args.record}: {log.recording_error}; no bag '
              'written', file=sys.stderr)
    return 1 if log.fault or log.recording_error else 0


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
    report = replay(args.bag, _scenario(args.params), args.tolerance)
    for line in report.lines():
        print(line)
    return 0 if report.ok else 1


def _plot(args: argparse.Namespace) -> int:
    from robot_control.bag import bag_files
    from robot_control.plotting import plot_bag
    bag = Path(args.bag)
    scenario = _scenario(args.scenario) if args.scenario else None
    output = Path(args.output) if args.output else bag.with_suffix('.png')
    inputs = {file: 'a file of the bag' for file in bag_files(bag)}
    if args.scenario:
        inputs[Path(args.scenario)] = 'the parameter file'
    _plot_output(output, '--output', {bag: 'the bag', **inputs})
    result = plot_bag(bag, output, scenario, args.joint)
    for line in result.lines():
        print(line)
    for line in result.warnings:  # (after the summary: the last word the user sees)
        print(f'robot-control: warning: {line}', file=sys.stderr)
    return 0


def _bag_recover(args: argparse.Namespace) -> int:
    from robot_control.bag import bag_files, recover_bag
    output = Path(args.output)
    _writable(output, '', {file: 'the bag to recover' for file in bag_files(args.bag)},
              replace=args.force)
    written, contents = recover_bag(args.bag, output, replace=args.force)
    print(f'recovered {written} messages into {output.resolve()}')
    if contents.truncated:
        print(f'the source ended mid-record ({contents.problem}): that part is lost')
    for chunk in contents.corrupt:
        print(f'corrupt chunk dropped: {chunk.describe()}')
    return 0


def _analyze(args: argparse.Namespace) -> int:
    from robot_control.controllers import JointPID
    from robot_control.errors import GainError
    for name, value in (('--omega-n', args.omega_n), ('--zeta', args.zeta)):
        if value is not None and not (math.isfinite(value) and value > 0.0):
            raise ConfigError(f'{name} {value:g}: must be a finite number > 0')
    if args.zeta is not None and args.omega_n is None:
        raise ConfigError(f'--zeta {args.zeta:g}: give --omega-n too (a design places omega_n '
                          'and zeta together)')
    scenario = _scenario(args.config)
    zeta = DESIGN_ZETA if args.zeta is None else args.zeta
    if args.omega_n is not None:
        if scenario.controller_name != JointPID.NODE_NAME:
            raise ConfigError(f'--omega-n: the gain design is for {JointPID.NODE_NAME}; '
                              f'{args.config} runs {scenario.controller_name}')
        for option, name, value in (('--omega-n', 'design.omega_n', args.omega_n),
                                    ('--zeta', 'design.zeta', zeta)):
            try:  # the range the controller's own design parameters take
                JointPID.PARAMETERS[name].validate(value)
            except GainError as error:
                raise ConfigError(f'{option} {value:g}: {error}') from None
    from robot_control.tuning import analyze
    for line in analyze(scenario, args.omega_n, zeta if args.omega_n is not None else None):
        print(line)
    return 0


def _plan(args: argparse.Namespace) -> int:
    """Plan the scenario's ``planner`` section (notes end of §4); plot it; run it."""
    from robot_control.planning.request import plan, resolve
    from robot_control.replay import robot_description
    from robot_control.scenario import PLANNER_SECTION
    from sim_bridge.parameters import SIM_BRIDGE_PARAMETERS
    scenario = _scenario(args.config)
    if args.plot:
        _plot_output(Path(args.plot), '--plot', {Path(args.config): 'the parameter file'})
    robot = robot_description(scenario)
    if PLANNER_SECTION not in scenario.extra and not args.goal:
        raise ConfigError(f'{args.config}: no {PLANNER_SECTION} section: nothing says where to '
                          f'go (add {PLANNER_SECTION}: ros__parameters: goal: [...], or --goal)')
    values = dict(scenario.extra.get(PLANNER_SECTION, {}))
    for name in ('planner', 'seed'):
        if getattr(args, name) is not None:
            values[name] = getattr(args, name)
    if args.goal:
        values['goal'] = list(args.goal)
    sim = SIM_BRIDGE_PARAMETERS.resolve(dict(scenario.sim), robot.n_joints)
    # plan in the world the simulation runs: sim_bridge's scene, unless the planner names it
    if sim['scene'] and values.get('scene') and values['scene'] != sim['scene']:
        raise ConfigError(f'{args.config}: {PLANNER_SECTION}.scene {values["scene"]!r} is not '
                          f'the scene sim_bridge runs ({sim["scene"]!r}): a plan there says '
                          'nothing of this world')
    if sim['scene'] and not values.get('scene'):
        values['scene'] = sim['scene']
    values = resolve(values, robot.n_joints)
    start = values['start'] or sim['initial_position'] or [0.0] * robot.n_joints
    outcome = plan(robot.name, robot.joint_names, values, start)
    if not outcome.result.success:  # (one line: what failed)
        print(f'robot-control: error: {outcome.lines()[0]}', file=sys.stderr)
        return 1
    for line in outcome.lines():
        print(line)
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
        contacts = seen['plant'].contact_ticks
        print(f'run: {scenario.controller_name} followed it to t={log.time[-1]:.3f} s; largest '
              f'|q - q_d| = {error:.3g} rad; obstacle contacts (MuJoCo): {contacts} ticks')
        # the search kept `clearance` from every obstacle: tracking off the path by more
        # than what that clearance allows at the links is not following it
        strayed = error > PLAN_TRACKING_TOLERANCE
        if contacts or strayed:
            print('robot-control: error: the run left the plan ('
                  + (f'{contacts} ticks in contact' if contacts else
                     f'|q - q_d| reached {error:.3g} rad > {PLAN_TRACKING_TOLERANCE:g} rad')
                  + f'): {scenario.controller_name} does not follow the path', file=sys.stderr)
            return 1
        return 0 if outcome.followed_free else 1
    return 0 if outcome.followed_free else 1


def _params(args: argparse.Namespace) -> int:
    from robot_control.docs import all_parameter_tables
    print(all_parameter_tables())
    return 0


def _urdf(args: argparse.Namespace) -> int:
    from sim_bridge.urdf import robot_urdf
    text = robot_urdf(args.robot)
    if args.output:
        from robot_control.outputs import written
        _writable(Path(args.output), 'output')
        with written(args.output) as target:  # (no partial file on a failure)
            target.write_text(text)
    else:
        sys.stdout.write(text)
    return 0


def _video(args: argparse.Namespace) -> int:
    from robot_control.video import render_bag, select_gl
    select_gl()  # (before MuJoCo is imported: it reads MUJOCO_GL once)
    bag = Path(args.bag)
    output = Path(args.output) if args.output else bag.with_suffix('.mp4')
    from robot_control.bag import bag_files
    inputs = {file: 'a file of the bag' for file in bag_files(bag)}
    if args.params:
        inputs[Path(args.params)] = 'the parameter file'
    _writable(output, '--output', {bag: 'the bag', **inputs})
    width, _, height = args.size.partition('x')
    if not (width.isdigit() and height.isdigit()):
        raise ConfigError(f'--size {args.size}: give WIDTHxHEIGHT in pixels, e.g. 640x480')
    for line in render_bag(bag, output, args.params, args.at, int(width), int(height)).lines():
        print(line)
    return 0


def _study(args: argparse.Namespace) -> int:
    from robot_control.study.cli import main as study_main
    return study_main((['-h'] if args.study_help else []) + args.arguments)


def _tune(args: argparse.Namespace) -> int:
    from robot_control.tune.cli import main as tune_main
    return tune_main((['-h'] if args.tune_help else []) + args.arguments)


def parser() -> argparse.ArgumentParser:
    """The command line."""
    top = argparse.ArgumentParser(prog='robot-control', description=__doc__.splitlines()[0])
    sub = top.add_subparsers(dest='command', required=True)
    run_p = sub.add_parser('run', help='run a scenario (plant + controller) in lockstep')
    run_p.add_argument('config', help='ROS 2 parameter file (config/*.yaml)')
    run_p.add_argument('--duration', type=float, default=2.0, help='sim seconds (default 2)')
    run_p.add_argument('--record', help="write an MCAP bag here (default: the file's "
                       'recorder.output, where it has a recorder section; as OUT.partial-PID '
                       'until it is complete: a crash leaves that file, bag recover completes '
                       'it)')
    run_p.add_argument('--plot', help='write a PNG plot here')
    run_p.add_argument('--video', help='render the run here with MuJoCo, offscreen (.mp4, .gif '
                       'or a .png still of the end; as robot-control video)')
    run_p.set_defaults(func=_run)
    robots_p = sub.add_parser('robots', help='list the robots')
    robots_p.set_defaults(func=_robots)
    analyze_p = sub.add_parser('analyze', help='poles, bounds and errors the theory predicts '
                               "for a scenario's gains")
    analyze_p.add_argument('config')
    analyze_p.add_argument('--omega-n', type=float, help='also design gains for this omega_n')
    analyze_p.add_argument('--zeta', type=float, help=f'... and this zeta (default '
                           f'{DESIGN_ZETA:g})')
    analyze_p.set_defaults(func=_analyze)
    params_p = sub.add_parser('params', help='every node parameter (docs/parameters.md)')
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
    urdf_p = sub.add_parser('urdf', help="a robot's URDF, generated from its MJCF")
    urdf_p.add_argument('robot', help='robot name (robot-control robots lists them)')
    urdf_p.add_argument('-o', '--output', help='write it here (default: standard output)')
    urdf_p.set_defaults(func=_urdf)
    video_p = sub.add_parser('video', help="render a bag's run with MuJoCo (offscreen): "
                             'MP4, GIF, or a PNG still')
    video_p.add_argument('bag', help='MCAP bag (robot-control run --record, or ros2 bag)')
    video_p.add_argument('-o', '--output', help='.mp4, .gif or .png (default: the bag with '
                         '.mp4)')
    video_p.add_argument('--params', help='the parameter file the bag was made from (the '
                         'environment: wall, table, rail, push, obstacles)')
    video_p.add_argument('--at', type=float, help='sim time of the still (.png; default: the '
                         'end)')
    video_p.add_argument('--size', default='640x480', help='WIDTHxHEIGHT in pixels (default '
                         '640x480)')
    video_p.set_defaults(func=_video)
    bag_p = sub.add_parser('bag', help='bag tools')
    bag_sub = bag_p.add_subparsers(dest='bag_command', required=True)
    recover_p = bag_sub.add_parser('recover', help='write a complete bag (summary, footer) from '
                                   'one a crash left, or a truncated or corrupt one')
    recover_p.add_argument('bag', help='the damaged MCAP file (or ros2 bag directory; or the '
                           'OUT.partial-PID a crashed run --record left)')
    recover_p.add_argument('output', help='the complete MCAP to write (a new file)')
    recover_p.add_argument('--force', action='store_true',
                           help='replace OUTPUT if it exists (never one of the inputs)')
    recover_p.set_defaults(func=_bag_recover)
    study_p = sub.add_parser('study', add_help=False, help='many runs: sweeps, Monte Carlo, '
                             'robustness maps (robot-control study -h; docs/studies.md)')
    study_p.add_argument('-h', '--help', action='store_true', dest='study_help')
    study_p.add_argument('arguments', nargs=argparse.REMAINDER)
    study_p.set_defaults(func=_study)
    tune_p = sub.add_parser('tune', add_help=False, help='search gains with Optuna inside the '
                            "controller's stability check (robot-control tune -h; "
                            'docs/tuning.md)')
    tune_p.add_argument('-h', '--help', action='store_true', dest='tune_help')
    tune_p.add_argument('arguments', nargs=argparse.REMAINDER)
    tune_p.set_defaults(func=_tune)
    return top


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point. Errors of the user's making print one line and exit 2; a write that fails
    (a full disk, standard output included) one line and exit 1; Ctrl-C one line and 130."""
    args = parser().parse_args(argv)
    showwarning, warnings.showwarning = warnings.showwarning, _one_line_warning
    stdout, sys.stdout = sys.stdout, _StandardOutput(sys.stdout)
    try:
        code = args.func(args)
        sys.stdout.flush()  # (a full device says so here, not in the interpreter's exit)
        return code
    except RobotControlError as error:
        return _error(str(error), 2)
    except KeyboardInterrupt:
        return _error('interrupted', 130, 'robot-control: ')
    except BrokenPipeError:  # `robot-control replay ... | head -2`: the reader left, fine
        _drop_stdout(stdout)
        return 0
    except _StandardOutputError as error:
        _drop_stdout(stdout)
        return _error(f'cannot write to standard output: {error.strerror or error}', 1)
    except OSError as error:
        where = f'{error.filename}: ' if error.filename else ''
        return _error(f'{where}{error.strerror or error}', 1)
    finally:
        sys.stdout, warnings.showwarning = stdout, showwarning


def _error(text: str, code: int, prefix: str = 'robot-control: error: ') -> int:
    print(f'{prefix}{text}', file=sys.stderr)
    return code


class _StandardOutputError(OSError):
    """Standard output cannot take what is printed (a full device)."""


class _StandardOutput:
    """``sys.stdout`` while a command runs: an error writing it is told apart from an error
    writing a file (a BrokenPipeError, the reader gone, stays what it is)."""

    def __init__(self, stream: Any) -> None:
        self._stream = stream

    def write(self, text: str) -> int:
        return self._call(self._stream.write, text)

    def flush(self) -> None:
        self._call(self._stream.flush)

    @staticmethod
    def _call(method: Any, *args: Any) -> Any:
        try:
            return method(*args)
        except BrokenPipeError:
            raise
        except OSError as error:
            raise _StandardOutputError(error.errno, error.strerror) from None

    def __getattr__(self, name: str) -> Any:
        return getattr(self._stream, name)


def _drop_stdout(stream: Any) -> None:
    """What is still buffered for standard output goes nowhere (no second error at exit)."""
    os.dup2(os.open(os.devnull, os.O_WRONLY), stream.fileno())


def _one_line_warning(message: Warning | str, category: type[Warning], filename: str,
                      lineno: int, file: Any = None, line: str | None = None) -> None:
    """A library's warning as one line of ours (not its source line)."""
    print(f'robot-control: warning: {message} ({category.__name__}, '
          f'{Path(filename).name}:{lineno})', file=sys.stderr)


if __name__ == '__main__':
    sys.exit(main())
