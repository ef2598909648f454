"""robot_control: one ament_python package holding robot_control (laws) and sim_bridge (plant)."""

from glob import glob

from setuptools import find_packages, setup

PACKAGE = 'robot_control'

NODES = [
    'sim_bridge = sim_bridge.node:main',
    'recorder = robot_control.nodes.recorder:main',
    'joint_pd_controller = robot_control.nodes.joint_pd_controller:main',
    'joint_pid_controller = robot_control.nodes.joint_pid_controller:main',
    'state_feedback_controller = robot_control.nodes.state_feedback_controller:main',
    'player = robot_control.nodes.player:main',
    'planner = robot_control.nodes.planner:main',
    'gravity_pd_controller = robot_control.nodes.gravity_pd_controller:main',
    'inverse_dynamics_controller = robot_control.nodes.inverse_dynamics_controller:main',
    'robust_controller = robot_control.nodes.robust_controller:main',
    'passivity_controller = robot_control.nodes.passivity_controller:main',
    'adaptive_controller = robot_control.nodes.adaptive_controller:main',
    'impedance_controller = robot_control.nodes.impedance_controller:main',
    'tuner = robot_control.nodes.tuner:main',
]

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*', 'bench']),
    package_data={'sim_bridge': ['assets/*.xml', 'assets/scenes/*.xml'],
                  'robot_control': ['py.typed']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE]),
        ('share/' + PACKAGE, ['package.xml']),
        ('share/' + PACKAGE + '/config', glob('config/*.yaml')),
        ('share/' + PACKAGE + '/config/studies', glob('config/studies/*.yaml')),
        ('share/' + PACKAGE + '/config/tuning', glob('config/tuning/*.yaml')),
        ('share/' + PACKAGE + '/config/rosbag2', glob('config/rosbag2/*.yaml')),
        ('share/' + PACKAGE + '/launch', glob('launch/*.launch.py')),
    ],
    python_requires='>=3.10',
    install_requires=[
        'numpy>=1.26',
        'scipy>=1.11',
        'mujoco>=4.0,<5',
        'pin>=3.4',
        'mcap>=1.2',
        'mcap-ros2-support>=0.5',
        'rosbags>=0.10',
        'PyYAML>=6',
        'matplotlib>=3.7',
        'pyarrow>=14',
    ],
    extras_require={
        'test': ['pytest>=7', 'pytest-xdist>=3', 'ruff>=0.5', 'mypy>=1.8', 'imageio>=2.9',
                 'imageio-ffmpeg>=0.4', 'ray>=2.9', 'optuna>=4.0'],
        # robot-control video BAG -o run.mp4 (a GIF or PNG needs neither)
        'video': ['imageio>=2.9', 'imageio-ffmpeg>=0.4'],
        # robot-control study --engine ray (a Ray cluster: local, or ray start --head / --address)
        'ray': ['ray>=2.9'],
        # robot-control tune and the tuner node (Optuna: samplers, SQLite storage, plots)
        'tune': ['optuna>=4.0'],
        # what a source-built ROS 2 Jazzy needs from this venv (ros2cli, launch), and colcon
        'ros': ['lark', 'packaging', 'psutil', 'argcomplete', 'colcon-common-extensions'],
        # bench/bench_planning.py compares the planners with OMPL's
        'bench': ['ompl'],
    },
    zip_safe=False,
    maintainer='robot_control maintainers',
    maintainer_email='robot-control@example.com',
    description='Robot control course as software: MuJoCo DC-motor plant and ROS 2 controllers',
    license='Apache-2.0',
    entry_points={'console_scripts': ['robot-control = robot_control.cli:main'] + NODES,
                  # off unless a run names it: pytest -p robot_control_bags (docs/testing.md)
                  'pytest11': ['robot_control_bags = robot_control.pytest_entry']},
)
