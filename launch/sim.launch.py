"""sim_bridge + the scenario's controller (+ recorder): one simulated robot under control.

    ros2 launch robot_control sim.launch.py scenario:=pid_step [record:=true]
        [bag:=out/pid_step.mcap] [mode:=lockstep|realtime] [controller:=PACKAGE/EXECUTABLE]
        [rsp:=true]

``scenario`` names a file in share/robot_control/config (or is a path to a parameter file);
the controller started is the one whose section the file has. Every node gets the same file.
``controller`` starts a lab's own executable instead of robot_control's (a node of a
Controller subclass, ``run_controller``), under the section's node name.
``rsp:=true``: robot_state_publisher publishes /tf and /tf_static from sim_bridge's
joint_states (the encoders' angles) and the URDF sim_bridge would publish, and sim_bridge's own
/tf (the true state) is off (``publish_tf: false``); where robot_state_publisher is not
installed, one line says so and sim_bridge publishes /tf itself.
"""

from pathlib import Path

import yaml
from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, LogInfo, OpaqueFunction, TimerAction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

CONTROLLERS = ('joint_pd_controller', 'joint_pid_controller', 'state_feedback_controller',
               'gravity_pd_controller', 'inverse_dynamics_controller', 'robust_controller',
               'passivity_controller', 'adaptive_controller',
               'impedance_controller')


def scenario_file(name: str) -> Path:
    """A scenario name from the package's config/, or a path."""
    path = Path(name)
    if path.suffix == '.yaml' and path.exists():
        return path.resolve()
    return Path(get_package_share_directory('robot_control')) / 'config' / f'{name}.yaml'


def _true(name: str, context) -> bool:
    return LaunchConfiguration(name).perform(context).lower() in ('true', '1', 'yes')


def robot_state_publisher(path: Path, overrides: dict) -> list:
    """robot_state_publisher with the URDF of the plant the file configures (the one sim_bridge
    publishes on /robot_description), or a line saying it is not installed."""
    from ament_index_python.packages import PackageNotFoundError
    try:
        get_package_share_directory('robot_state_publisher')
    except PackageNotFoundError:
        return [LogInfo(msg='rsp:=true: robot_state_publisher is not installed (apt install '
                        'ros-jazzy-robot-state-publisher); sim_bridge publishes /tf itself')]
    from robot_control.messages import TOPIC_ROBOT_DESCRIPTION
    from sim_bridge.plant import Plant
    section = yaml.safe_load(path.read_text()).get('sim_bridge', {}).get('ros__parameters', {})
    urdf = Plant({**section, **overrides}).announcements()[TOPIC_ROBOT_DESCRIPTION][1]['data']
    overrides['publish_tf'] = False
    return [Node(package='robot_state_publisher', executable='robot_state_publisher',
                 parameters=[{'robot_description': urdf}], output='screen')]


def nodes(context):
    """The nodes the scenario file configures."""
    scenario = LaunchConfiguration('scenario').perform(context)
    path = scenario_file(scenario)
    sections = yaml.safe_load(path.read_text())
    controllers = [c for c in CONTROLLERS if c in sections]
    mode = LaunchConfiguration('mode').perform(context)
    overrides = {'mode': mode} if mode else {}
    publishers = robot_state_publisher(path, overrides) if _true('rsp', context) else []
    graph = [Node(package='robot_control', executable='sim_bridge', name='sim_bridge',
                  parameters=[str(path), overrides], output='screen'), *publishers]
    own = LaunchConfiguration('controller').perform(context)
    if own and (own.count('/') != 1 or not all(own.split('/')) or len(controllers) != 1):
        raise RuntimeError(f'controller:={own}: expected PACKAGE/EXECUTABLE, for a parameter '
                           f'file with one controller section (it has {controllers})')
    package, executable = own.split('/') if own else ('robot_control', '')
    graph += [Node(package=package, executable=executable or c, name=c,
                   parameters=[str(path)], output='screen') for c in controllers]
    if 'planner' in sections:  # a timed collision-free path to the controller's ~/reference
        graph.append(Node(package='robot_control', executable='planner', name='planner',
                          parameters=[str(path)], output='screen'))
    if not _true('record', context):
        return graph
    bag = LaunchConfiguration('bag').perform(context) or f'out/{path.stem}.mcap'
    topics = ['/joint_states', '/motor_voltage', '/wrench', '/sim_bridge/applied_voltage',
              '/tf', '/tf_static', '/robot_description', '/sim_bridge/plant_description',
              '/sim_bridge/environment', '/sim_bridge/wrench_marker']
    topics += [f'/{c}/{t}' for c in controllers for t in ('desired', 'state')]
    actions = [Node(package='robot_control', executable='recorder', name='recorder',
                    parameters=[{'output': bag, 'use_sim_time': True, 'topics': topics}],
                    output='screen')]
    # the simulation starts once the recorder listens, so the bag begins at t = 0
    actions.append(TimerAction(period=2.0, actions=graph))
    return actions


def generate_launch_description() -> LaunchDescription:
    """Arguments: scenario, record, bag, mode, controller, rsp."""
    return LaunchDescription([
        DeclareLaunchArgument('scenario', default_value='pid_step',
                              description='config/<scenario>.yaml or a parameter file path'),
        DeclareLaunchArgument('record', default_value='false',
                              description='also start the MCAP recorder'),
        DeclareLaunchArgument('bag', default_value='', description='bag path (record:=true)'),
        DeclareLaunchArgument('mode', default_value='',
                              description='override sim_bridge mode: lockstep or realtime'),
        DeclareLaunchArgument('controller', default_value='',
                              description="PACKAGE/EXECUTABLE: a lab's own controller node "
                              "to start instead of robot_control's"),
        DeclareLaunchArgument('rsp', default_value='false',
                              description='robot_state_publisher publishes /tf from '
                              "joint_states instead of sim_bridge's true state"),
        OpaqueFunction(function=nodes),
    ])
