"""The sim_bridge node's parameters, declared once (used by the node and the embedded runner)."""

from __future__ import annotations

from robot_control.params import ParamSpec, table
from sim_bridge.robots import DEFAULT_CONTROL_PERIOD, ROBOTS

SIM_BRIDGE_PARAMETERS = table([
    ParamSpec('robot', 'single_link', '', 'robot model (MJCF under sim_bridge/assets)',
              choices=tuple(ROBOTS), runtime=False),
    ParamSpec('scene', '', '', "obstacles in the robot's world (sim_bridge/assets/scenes/<name>"
              ".xml, path planning) that the links touch for real: contacts are counted in "
              "~/status; '' = none", runtime=False),
    ParamSpec('physics_step', 0.001, 's', 'MuJoCo integration step', minimum=1e-6,
              maximum=0.01, runtime=False),
    ParamSpec('control_period', DEFAULT_CONTROL_PERIOD, 's',
              'measurement/command period; an integer multiple of physics_step',
              minimum=1e-6, maximum=1.0, runtime=False),
    ParamSpec('mode', 'lockstep', '', 'lockstep waits for each command; realtime paces to '
              'the wall clock and holds the last command', choices=('lockstep', 'realtime'),
              runtime=False),
    ParamSpec('realtime_priority', 50, '', 'realtime: SCHED_FIFO priority of the pacing '
              'thread (as ros2_control asks for; 0 = the normal scheduler; refused by the '
              'system without the right to it: then a warning, and the normal scheduler)',
              minimum=0, maximum=99, runtime=False),
    ParamSpec('watchdog_timeout', 0.1, 's', 'zero volts when no fresh command for this long',
              minimum=0.0, strict_minimum=True, maximum=60.0),
    ParamSpec('recorder_lag', 0.05, 's', 'lockstep: the most sim time the graph runs ahead '
              'of the slowest robot_control recorder (it holds the next step for it), so a '
              'kill -9 of one loses at most its chunk being filled and this much; 0 = never '
              'wait', minimum=0.0, maximum=60.0),
    ParamSpec('active_controller', '', '', "the controller node that owns the drives (e.g. "
              "/impedance_controller); '' = the first to answer, except a node refused while "
              "another owned them (standby). Setting it switches the drives at a tick "
              "boundary, bumpless: the incoming law starts from the present state and the "
              "applied voltage, the outgoing one goes to standby (also ~/switch_controller; "
              "refused, nothing changed, when the node is not running or not controlling)"),
    ParamSpec('switch.at', [], 's', 'scheduled switches: the sim times (ascending); the drives '
              'go to switch.to[i] at the first tick at or after switch.at[i]', minimum=0.0,
              numbers=True, runtime=False),
    ParamSpec('switch.to', [], '', 'scheduled switches: the controller node of each '
              'switch.at (e.g. /inverse_dynamics_controller)', runtime=False),
    ParamSpec('paused', False, '', 'hold the simulation (also the ~/pause service; started '
              'paused, not even t = 0 goes out); ~/step advances one period while paused'),
    ParamSpec('publish_tf', True, '', "publish /tf (the links from the true state, every "
              "tick, stamped with its sim time; in the embedded runner's bags too) and "
              "/tf_static; false for a graph where robot_state_publisher publishes them from "
              "joint_states (the launch file's rsp:=true)", runtime=False),
    ParamSpec('gravity', True, '', 'gravity on (false: horizontal plane)', runtime=False),
    ParamSpec('payload', 0.0, 'kg', 'point mass carried at the tool (robots with a tool body)',
              minimum=0.0, maximum=100.0, runtime=False),
    ParamSpec('gear_ratio', [], '', 'gear ratio r per motor ([] keeps the MJCF value)',
              minimum=1.0, maximum=1000.0, per_joint=True, runtime=False),
    ParamSpec('voltage_limit', 0.0, 'V', 'drive supply: commands saturate at +-V_max (0 = each '
              "motor's rated voltage, the MJCF ctrlrange)", minimum=0.0, maximum=100.0,
              runtime=False),
    ParamSpec('current_limit', 0.0, 'A', 'drive current limit per motor (0 = none)',
              minimum=0.0, maximum=100.0, runtime=False),
    ParamSpec('coulomb_friction', 0.0, 'N.m', 'Coulomb friction at each motor shaft',
              minimum=0.0, maximum=1.0, runtime=False),
    ParamSpec('motor_viscous_friction', 0.0, 'N.m.s/rad', 'B_m at each motor shaft',
              minimum=0.0, maximum=1.0, runtime=False),
    ParamSpec('encoder_counts_per_rev', 4096, 'counts', 'motor encoder counts per motor '
              'revolution (after x4 decoding)', minimum=1, maximum=2**24, runtime=False),
    ParamSpec('load_encoder_counts_per_rev', 131072, 'counts', 'link-side encoder counts per '
              'link revolution (flexible joint)', minimum=1, maximum=2**24, runtime=False),
    ParamSpec('velocity_filter_cutoff', 0.0, 'Hz', 'first-order low-pass on the encoder '
              'velocity (0 = plain count difference)', minimum=0.0, maximum=1e5),
    ParamSpec('initial_position', [], 'rad', 'initial joint angles ([] = zeros)',
              minimum=-100.0, maximum=100.0, per_joint=True, runtime=False),
    ParamSpec('load_torque', [], 'N.m', 'load torque tau_l on each joint (opposes motion, '
              'd = +tau_l/r at the motor); [] = none', minimum=-1e3, maximum=1e3,
              per_joint=True),
    ParamSpec('load_torque_step_time', 0.0, 's', 'load_torque acts from this sim time on',
              minimum=0.0),
    ParamSpec('encoder_noise_counts', 0.0, 'counts', 'std of Gaussian count jitter',
              minimum=0.0, maximum=1e6),
    ParamSpec('current_noise', 0.0, 'A', 'std of Gaussian noise on measured current',
              minimum=0.0, maximum=100.0),
    ParamSpec('seed', 0, '', 'seed of the sensor-noise generator', minimum=0, maximum=2**31,
              runtime=False),
    ParamSpec('flexible.stiffness', 0.0, 'N.m/rad', 'joint spring k (0 keeps the MJCF value)',
              minimum=0.0, maximum=1e7, runtime=False),
    ParamSpec('flexible.damping', 0.0, 'N.m.s/rad', 'spring damping c_s', minimum=0.0,
              maximum=1e4, runtime=False),
    ParamSpec('flexible.backlash', 0.0, 'rad', 'total gear play (dead band of the spring)',
              minimum=0.0, maximum=0.5, runtime=False),
    ParamSpec('wall.enabled', False, '', 'a wall in front of the tool (robots with ft_site)'),
    ParamSpec('wall.position', 0.45, 'm', 'wall plane: x = position (world frame)',
              minimum=-10.0, maximum=10.0),
    ParamSpec('wall.stiffness', 5000.0, 'N/m', 'wall stiffness k_e', minimum=0.0,
              strict_minimum=True, maximum=1e7),
    ParamSpec('wall.damping', 20.0, 'N.s/m', 'wall damping b_e', minimum=0.0, maximum=1e5),
    ParamSpec('table.enabled', False, '', 'a table under the tool (robots with ft_site): '
              'normal +z, friction in the plane'),
    ParamSpec('table.height', -0.05, 'm', 'table plane: z = height (world frame), the robot '
              'above it', minimum=-10.0, maximum=10.0),
    ParamSpec('table.stiffness', 5000.0, 'N/m', 'table stiffness k: F_n = max(0, k delta + b '
              'delta_dot), delta the penetration below the plane', minimum=0.0,
              strict_minimum=True, maximum=1e7),
    ParamSpec('table.damping', 20.0, 'N.s/m', 'table damping b', minimum=0.0, maximum=1e5),
    ParamSpec('table.friction', 0.3, '', 'Coulomb friction coefficient mu (0 = frictionless)',
              minimum=0.0, maximum=10.0),
    ParamSpec('table.slip_velocity', 0.01, 'm/s', 'friction regularisation v_s: friction '
              'mu F_n tanh(|v_t|/v_s) against the tangential velocity v_t (keep '
              'mu F_n dt/(v_s m_eff) < 2)', minimum=1e-5, maximum=10.0),
    ParamSpec('rail.enabled', False, '', 'a free mass on a rail along world x in front of the '
              'tool (robots with ft_site), pushed in +x'),
    ParamSpec('rail.mass', 1.0, 'kg', 'the rail mass m', minimum=0.01, maximum=1e4),
    ParamSpec('rail.position', 0.5, 'm', 'initial x of the mass face the tool touches (world '
              'frame); set at run time: the mass goes there, at rest', minimum=-10.0,
              maximum=10.0),
    ParamSpec('rail.damping', 1.0, 'N.s/m', 'viscous friction b of the rail: '
              'm x_ddot = F_c - b x_dot', minimum=0.0, maximum=1e5),
    ParamSpec('rail.stiffness', 5000.0, 'N/m', 'tool-mass contact stiffness k: '
              'F_c = max(0, k delta + c delta_dot)', minimum=0.0, strict_minimum=True,
              maximum=1e7),
    ParamSpec('rail.contact_damping', 20.0, 'N.s/m', 'tool-mass contact damping c',
              minimum=0.0, maximum=1e5),
    ParamSpec('push.force', [0.0, 0.0, 0.0], 'N', 'force pulse the environment applies on the '
              'tool (world frame x, y, z); zeros = no push', minimum=-1e4, maximum=1e4,
              length=3),
    ParamSpec('push.start_time', 0.0, 's', 'the push acts from this sim time on',
              minimum=0.0),
    ParamSpec('push.duration', 0.1, 's', 'for this long: [start_time, start_time + duration)',
              minimum=0.0),
])
