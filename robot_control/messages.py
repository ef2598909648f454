"""ROS 2 messages as plain dicts: built once here, written to bags or copied into rclpy objects.

The per-tick contract: every message of tick k carries ``header.stamp`` = t_k, the sim time of
the measurement it belongs to -- the command answering that measurement included -- so any
recorder (ours or ``ros2 bag record``) makes a bag that replays exactly, pairing by stamp.
Types are from common_interfaces; sensor_msgs/JointState is the one stamped, named vector of
float64 there, so it carries commands and states too:

- ``joint_states``: position, velocity, effort = r K_m i per encoder channel; ``frame_id`` =
  the plant node that measured it (SIM_BRIDGE in the embedded runner's bags): a controller
  takes measurements only from the node it is bound to (the one that published
  ``/robot_description``), as sim_bridge takes commands only from the owner of the drives;
- ``motor_voltage`` and ``/sim_bridge/applied_voltage``: ``name`` = motor joints, ``effort`` =
  volts (voltage is the effort variable of the drive's electrical port), ``frame_id`` = the node
  that answered (sim_bridge tells two controllers apart by it);
- ``~/state``: ``name`` = 'field.joint' labels, ``position`` = the values;
- ``~/desired`` (trajectory_msgs/JointTrajectory) and ``wrench`` (geometry_msgs/WrenchStamped).
"""

from __future__ import annotations

from typing import Any, Mapping, Sequence

import numpy as np

from robot_control.signals import Measurement, ReferenceSample

JOINT_STATE = 'sensor_msgs/msg/JointState'
WRENCH_STAMPED = 'geometry_msgs/msg/WrenchStamped'
JOINT_TRAJECTORY = 'trajectory_msgs/msg/JointTrajectory'
TF_MESSAGE = 'tf2_msgs/msg/TFMessage'
MARKER = 'visualization_msgs/msg/Marker'
MARKER_ARRAY = 'visualization_msgs/msg/MarkerArray'
STRING = 'std_msgs/msg/String'

TOPIC_JOINT_STATES = '/joint_states'
TOPIC_MOTOR_VOLTAGE = '/motor_voltage'
TOPIC_WRENCH = '/wrench'


SIM_BRIDGE = '/sim_bridge'  # the plant node's name: the source of the embedded runner's bags
TOPIC_APPLIED_VOLTAGE = '/sim_bridge/applied_voltage'
# each recorder's newest joint_states stamp taken (sensor_msgs/TimeReference: header.stamp,
# source = the recorder node): lockstep holds the graph for the slowest (recorder_lag)
TOPIC_RECORDER_PROGRESS = '/recorder_progress'
# What ROS tools read (DESIGN.md, the ROS conventions): the URDF on /robot_description, the
# frames on /tf and /tf_static; our own plant description (motors, encoders, control period,
# JSON) on sim_bridge's topic -- whoever publishes it is the plant a controller binds to
TOPIC_ROBOT_DESCRIPTION = '/robot_description'
TOPIC_PLANT_DESCRIPTION = '/sim_bridge/plant_description'
TOPIC_TF = '/tf'
TOPIC_TF_STATIC = '/tf_static'
TOPIC_ENVIRONMENT = '/sim_bridge/environment'  # MarkerArray: wall, table, rail, push, obstacles
TOPIC_WRENCH_MARKER = '/sim_bridge/wrench_marker'  # Marker: the F/T reading as an arrow
# the topics sent once (transient local, latched): a bag holds each at its start
LATCHED_TOPICS = {TOPIC_ROBOT_DESCRIPTION: STRING, TOPIC_PLANT_DESCRIPTION: STRING,
                  TOPIC_TF_STATIC: TF_MESSAGE, TOPIC_ENVIRONMENT: MARKER_ARRAY}


def desired_topic(controller: str) -> str:
    """Where a controller publishes the reference sample it used at each tick."""
    return f'/{controller}/desired'


def state_topic(controller: str) -> str:
    """Where a controller publishes its internal state (~/state)."""
    return f'/{controller}/state'


def nanoseconds(time: float) -> int:
    """Sim time in integer nanoseconds (the bag's log time)."""
    return int(round(time * 1e9))


def nanoseconds_array(times: Sequence[float] | np.ndarray) -> np.ndarray:
    """``nanoseconds`` of many times at once (int64): numpy's rint rounds half to even, as
    Python's round does."""
    return np.rint(np.asarray(times, dtype=float) * 1e9).astype(np.int64)


def stamp(time: float) -> dict[str, int]:
    """builtin_interfaces/Time."""
    sec, nanosec = divmod(nanoseconds(time), 1_000_000_000)
    return {'sec': sec, 'nanosec': nanosec}


def seconds(stamp_msg: Any) -> float:
    """builtin_interfaces/Time (dict or object) to float seconds."""
    if isinstance(stamp_msg, dict):
        return stamp_msg['sec'] + stamp_msg['nanosec'] * 1e-9
    return stamp_msg.sec + stamp_msg.nanosec * 1e-9


def stamped_seconds(time: float) -> float:
    """The float a stamp of ``time`` gives back, ``seconds(stamp(time))``, without the dict
    (once per tick in the plant: ``nanoseconds`` inline)."""
    sec, nanosec = divmod(round(time * 1e9), 1_000_000_000)
    return sec + nanosec * 1e-9


def joint_state(measurement: Measurement, source: str = '') -> dict[str, Any]:
    """sensor_msgs/JointState: encoder positions and velocities, effort from the current;
    ``frame_id`` = the plant node (``source``)."""
    return {'header': {'stamp': stamp(measurement.time), 'frame_id': source},
            'name': list(measurement.names),
            'position': measurement.position.tolist(),
            'velocity': measurement.velocity.tolist(),
            'effort': measurement.effort.tolist()}


def stamp_ns(stamp_msg: Any) -> int:
    """builtin_interfaces/Time (dict or object) to integer nanoseconds."""
    if isinstance(stamp_msg, dict):
        return stamp_msg['sec'] * 1_000_000_000 + stamp_msg['nanosec']
    return stamp_msg.sec * 1_000_000_000 + stamp_msg.nanosec


def voltages(time: float, motor_names: Sequence[str], volts: Sequence[float] | np.ndarray,
             source: str = '') -> dict[str, Any]:
    """motor_voltage / applied_voltage: a JointState stamped t_k, ``effort`` in volts."""
    return {'header': {'stamp': stamp(time), 'frame_id': source},
            'name': list(motor_names), 'position': [], 'velocity': [],
            'effort': [float(v) for v in volts]}


def state_labels(state: Mapping[str, np.ndarray],
                 names: Mapping[str, Sequence[str]] | None = None) -> list[str]:
    """'field.index' for every value of a controller's last_state ('field.name' where
    ``names`` names a field's values, e.g. theta_hat.tool.m)."""
    names = names or {}
    return [f'{key}.{names[key][j]}' if key in names and len(names[key]) == len(value)
            else f'{key}.{j}' for key, value in state.items() for j in range(len(value))]


def controller_state(time: float, state: Mapping[str, np.ndarray],
                     names: Mapping[str, Sequence[str]] | None = None) -> dict[str, Any]:
    """~/state: a JointState stamped t_k, one 'field.joint' name per value in ``position``
    (``names``: see state_labels)."""
    values: np.ndarray = np.concatenate([np.asarray(v, float).ravel()
                                         for v in state.values()]) if state else np.zeros(0)
    return {'header': {'stamp': stamp(time), 'frame_id': ''},
            'name': state_labels(state, names), 'position': values.tolist(), 'velocity': [],
            'effort': []}


def wrench_stamped(time: float, frame: str, wrench: np.ndarray) -> dict[str, Any]:
    """geometry_msgs/WrenchStamped from (force, torque)."""
    fx, fy, fz, tx, ty, tz = (float(v) for v in wrench)
    return {'header': {'stamp': stamp(time), 'frame_id': frame},
            'wrench': {'force': {'x': fx, 'y': fy, 'z': fz},
                       'torque': {'x': tx, 'y': ty, 'z': tz}}}


def desired_point(time: float, joint_names: Sequence[str], reference: ReferenceSample,
                  effort: Sequence[float] | np.ndarray = (), frame: str = ''
                  ) -> dict[str, Any]:
    """trajectory_msgs/JointTrajectory holding the one target sample a law used at ``time``:
    the joint reference, or a task-space law's tool target (``joint_names`` the task axes
    x, y, z[, rx, ry, rz], ``frame`` 'world', ``effort`` a force law's desired wrench)."""
    return {'header': {'stamp': stamp(time), 'frame_id': frame},
            'joint_names': list(joint_names),
            'points': [{'positions': reference.position.tolist(),
                        'velocities': reference.velocity.tolist(),
                        'accelerations': reference.acceleration.tolist(),
                        'effort': [float(f) for f in effort],
                        'time_from_start': {'sec': 0, 'nanosec': 0}}]}


def reference_from_point(point: Any) -> ReferenceSample:
    """The inverse of ``desired_point`` for one trajectory point (dict or object)."""
    get = point.get if isinstance(point, dict) else point.__getattribute__
    position = np.asarray(get('positions'), dtype=float)

    def optional(name: str) -> np.ndarray:
        values = np.asarray(get(name), dtype=float)
        return values if values.size else np.zeros_like(position)
    return ReferenceSample(position, optional('velocities'), optional('accelerations'))


def wrench_vector(wrench_msg: Any) -> np.ndarray:
    """(fx, fy, fz, tx, ty, tz) of a geometry_msgs/WrenchStamped (dict-free object)."""
    force, torque = wrench_msg.wrench.force, wrench_msg.wrench.torque
    return np.array([force.x, force.y, force.z, torque.x, torque.y, torque.z])


def measurement_from_joint_state(message: Any, wrench_msg: Any | None,
                                 torque_per_amp: np.ndarray, voltage: np.ndarray
                                 ) -> Measurement:
    """What the controller sees, rebuilt from a JointState (and WrenchStamped).

    Works on rclpy messages and on decoded bag messages alike. The motor current is
    effort / (r K_m) on the motor channels (the inverse of ``joint_state``).
    """
    effort = np.asarray(message.effort, dtype=float)
    return Measurement(time=seconds(message.header.stamp), names=tuple(message.name),
                       position=np.asarray(message.position, dtype=float),
                       velocity=np.asarray(message.velocity, dtype=float),
                       effort=effort, current=effort[:len(torque_per_amp)] / torque_per_amp,
                       voltage=voltage,
                       wrench=None if wrench_msg is None else wrench_vector(wrench_msg))


def torque_per_amp(motors: Sequence[Any]) -> np.ndarray:
    """r K_m per motor: joint torque per ampere (JointState effort = this x current)."""
    return np.array([m.gear_ratio * m.torque_constant for m in motors])


def trajectory_from_points(joint_names: Sequence[str], message_joints: Sequence[str],
                           start: float, points: Sequence[tuple[float, Sequence[float],
                                                               Sequence[float]]]) -> Any:
    """A trajectory_msgs/JointTrajectory's points as the controllers follow them: cubic
    segments through (time_from_start, positions, velocities) from ``start`` [s], in the
    robot's joint order (the node's ``~/reference`` and the embedded runner use this one)."""
    from robot_control.trajectories import Trajectory
    order = [list(message_joints).index(n) for n in joint_names]
    times = [start + t for t, _, _ in points]
    positions = [[p[i] for i in order] for _, p, _ in points]
    velocities = [[v[i] for i in order] if v else [0.0] * len(order) for _, _, v in points]
    return Trajectory.polynomial(times, positions, velocities, order=3)


def trajectory_from_dict(joint_names: Sequence[str], message: Mapping[str, Any],
                         now: float = 0.0) -> Any:
    """``trajectory_from_points`` of a JointTrajectory as a dict (robot_control's own form:
    header.stamp, joint_names, points with time_from_start {sec, nanosec}); an unstamped one
    starts at ``now``."""
    start = message['header']['stamp']['sec'] + message['header']['stamp']['nanosec'] * 1e-9
    points = [(p['time_from_start']['sec'] + p['time_from_start']['nanosec'] * 1e-9,
               p['positions'], p.get('velocities') or []) for p in message['points']]
    return trajectory_from_points(joint_names, message['joint_names'], start or now, points)



def string(text: str) -> dict[str, Any]:
    """std_msgs/String."""
    return {'data': text}


def transform(time: float, parent: str, child: str, translation: Sequence[float] | np.ndarray,
              rotation: Sequence[float] | np.ndarray) -> dict[str, Any]:
    """geometry_msgs/TransformStamped: ``child`` in ``parent``; rotation (x, y, z, w)."""
    x, y, z = (float(v) for v in translation)
    qx, qy, qz, qw = (float(v) for v in rotation)
    return {'header': {'stamp': stamp(time), 'frame_id': parent}, 'child_frame_id': child,
            'transform': {'translation': {'x': x, 'y': y, 'z': z},
                          'rotation': {'x': qx, 'y': qy, 'z': qz, 'w': qw}}}


def tf_message(time: float, frames: Sequence[tuple[str, str]],
               values: Sequence[float] | np.ndarray) -> dict[str, Any]:
    """tf2_msgs/TFMessage of the moving links at ``time``: ``frames`` (parent, child) and
    their ``values`` (sim_bridge.frames.Frames.values: 7 per transform)."""
    flat = np.asarray(values, dtype=float).reshape(len(frames), 7)
    return {'transforms': [transform(time, parent, child, v[:3], v[3:])
                           for (parent, child), v in zip(frames, flat)]}


def tf_static_message(static: Sequence[Any]) -> dict[str, Any]:
    """tf2_msgs/TFMessage of the fixed frames (sim_bridge.frames.StaticTransform), stamped 0
    (a static transform holds at every time)."""
    return {'transforms': [transform(0.0, t.parent, t.child, t.translation, t.rotation)
                           for t in static]}
