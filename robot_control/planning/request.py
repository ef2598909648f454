"""One planning request as the ``planner`` node and ``robot-control plan`` make it (pure).

The parameters are declared once here (the node's descriptors and the CLI's validation come
from them): which planner, the obstacle scene, start and goal, the joints' speed and
acceleration limits. ``plan`` finds a collision-free path (notes end of §4), shortens it,
attaches time within the limits, samples it into the JointTrajectory a controller's
``~/reference`` takes, and rebuilds from that message the very trajectory the controller will
follow (cubic segments through the points, ``messages.trajectory_from_dict``), which it checks
again against the obstacles by a dense sweep: what is checked is what is run.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any, Mapping, Sequence

import numpy as np

from robot_control import messages as msgs
from robot_control.errors import ConfigError
from robot_control.params import ParamSpec, table
from robot_control.planning.collision import CollisionChecker
from robot_control.planning.planners import (PlanResult, ProbabilisticRoadmap, potential_field,
                                             rrt, rrt_connect, shortcut_path)
from robot_control.planning.scene import default_scene
from robot_control.planning.timing import time_path, to_joint_trajectory_dict
from robot_control.trajectories import Trajectory

PLANNERS = ('rrt_connect', 'rrt', 'prm', 'potential_field')

PLANNER_PARAMETERS = table([
    ParamSpec('planner', 'rrt_connect', '', 'which planner finds the path', choices=PLANNERS),
    ParamSpec('scene', '', '', "obstacle scene (sim_bridge/assets/scenes/<name>.xml; '' = the "
              "robot's shipped scene)"),
    ParamSpec('start', [], 'rad', "start configuration ([] = sim_bridge's initial_position)",
              minimum=-100.0, maximum=100.0, per_joint=True),
    ParamSpec('goal', [0.0], 'rad', 'goal configuration', minimum=-100.0, maximum=100.0,
              per_joint=True),
    ParamSpec('seed', 0, '', 'seed of the planner', minimum=0, maximum=2**31),
    ParamSpec('clearance', 0.01, 'm', 'the path keeps this far from every obstacle',
              minimum=0.0, maximum=1.0),
    ParamSpec('max_iterations', 5000, '', 'budget of the tree planners and the potential field',
              minimum=1, maximum=10**7),
    ParamSpec('roadmap_samples', 300, '', 'PRM: free configurations in the roadmap',
              minimum=2, maximum=10**6),
    ParamSpec('shortcut_iterations', 100, '', 'random shortcuts tried on the path (0 = none)',
              minimum=0, maximum=10**6),
    ParamSpec('max_velocity', [1.0], 'rad/s', 'joint speed limit of the timed path',
              minimum=0.0, strict_minimum=True, maximum=100.0, per_joint=True),
    ParamSpec('max_acceleration', [2.0], 'rad/s^2', 'joint acceleration limit', minimum=0.0,
              strict_minimum=True, maximum=1e4, per_joint=True),
    ParamSpec('start_time', 0.2, 's', 'sim time the timed path starts at (the header stamp)',
              minimum=0.0, maximum=1e6),
    ParamSpec('point_period', 0.02, 's', "the JointTrajectory's points every this (cubic "
              'segments between them)', minimum=1e-3, maximum=10.0),
    ParamSpec('controller', 'inverse_dynamics_controller', '', 'the node whose ~/reference '
              'gets the timed path'),
    ParamSpec('release_simulation', True, '', 'planner node: once the controller has the '
              'path, unpause sim_bridge (a scenario starts it paused so that t = 0 waits '
              'for the plan)'),
])


@dataclass
class Plan:
    """A planning request's outcome: the search, the timed trajectory as a message and as the
    controller follows it, and whether that followed trajectory is free."""

    result: PlanResult
    message: dict[str, Any]
    followed: Trajectory
    followed_free: bool
    scene: str

    def lines(self) -> list[str]:
        """A short report (what ``robot-control plan`` prints)."""
        r = self.result
        text = [f'{r.planner} in scene {self.scene}: '
                + ('found a path' if r.success else f'no path ({r.message})')
                + f' in {r.planning_time:.3f} s ({r.iterations} iterations, {r.nodes} nodes, '
                f'{r.collision_checks} collision checks)']
        if r.success:
            text.append(f'  {len(r.path)} waypoints, joint-space length {r.length:.4g} rad; '
                        f'timed: {self.followed.t_start:g} s to {self.followed.t_end:.4g} s, '
                        f'{len(self.message["points"])} points')
            text.append('  the trajectory the controller follows is '
                        + ('collision-free (dense sweep)' if self.followed_free else
                           'NOT collision-free between the points'))
        return text


def resolve(values: Mapping[str, Any], n_joints: int) -> dict[str, Any]:
    """The whole validated set (defaults filled in, per-joint values broadcast)."""
    return PLANNER_PARAMETERS.resolve(dict(values), n_joints, where='planner')


def check_goal(robot_name: str, joint_names: Sequence[str], values: Mapping[str, Any]
               ) -> None:
    """ConfigError unless ``values['goal']`` has one value per joint, lies inside the joint
    limits and is clear of the scene's obstacles (the checker the search uses, with its
    clearance): a goal no plan can reach is refused before it is taken."""
    v = resolve(values, len(joint_names))
    goal = np.asarray(v['goal'], float)
    if goal.shape != (len(joint_names),):
        raise ConfigError(f'planner: goal needs {len(joint_names)} values (joints '
                          f'{", ".join(joint_names)})')
    checker = CollisionChecker(robot_name, v['scene'] or default_scene(robot_name),
                               margin=v['clearance'])
    if not checker.within_limits(goal):
        raise ConfigError(f'planner: goal {goal.tolist()} is outside the joint limits '
                          f'{checker.lower.tolist()} .. {checker.upper.tolist()}')
    if checker.in_collision(goal):
        raise ConfigError(f'planner: goal {goal.tolist()} is in collision (or closer than '
                          f'the clearance {v["clearance"]:g} m to an obstacle)')


def plan(robot_name: str, joint_names: Sequence[str], values: Mapping[str, Any],
         start: Sequence[float]) -> Plan:
    """Plan from ``start`` to ``values['goal']`` among the scene's obstacles (see the module)."""
    n = len(joint_names)
    v = resolve(values, n)
    scene = v['scene'] or default_scene(robot_name)
    # the search keeps a clearance, so the cubic segments the controller follows between the
    # sampled points (and its tracking error) stay clear of what the exact checker sees
    checker = CollisionChecker(robot_name, scene, margin=v['clearance'])
    if v['clearance'] > 0:  # segments checked at a step that certifies the unpadded robot
        checker.resolution = min(checker.resolution, checker.certified_resolution())
    exact = CollisionChecker(robot_name, scene)
    rng = np.random.default_rng(v['seed'])
    start_q, goal = np.asarray(start, float), np.asarray(v['goal'], float)
    if start_q.shape != (n,) or goal.shape != (n,):
        raise ConfigError(f'planner: start and goal need {n} values (joints '
                          f'{", ".join(joint_names)})')
    if np.array_equal(start_q, goal):
        raise ConfigError(f'planner: the goal {goal.tolist()} is the start: nothing to plan '
                          '(give another goal)')
    if v['planner'] == 'prm':
        result = ProbabilisticRoadmap(checker, rng, n_samples=v['roadmap_samples']).query(
            start_q, goal)
    elif v['planner'] == 'potential_field':
        result = potential_field(checker, start_q, goal, rng, max_iterations=v['max_iterations'])
    else:
        search = rrt_connect if v['planner'] == 'rrt_connect' else rrt
        result = search(checker, start_q, goal, rng, max_iterations=v['max_iterations'])
    if not result.success:
        return Plan(result, {}, Trajectory.polynomial([0.0, 1.0], [start_q, start_q]), False,
                    scene)
    path = result.path
    if v['shortcut_iterations']:
        path = shortcut_path(checker, path, rng, iterations=v['shortcut_iterations'])
        result = dataclasses.replace(result, path=path)
    timed = time_path(path, v['max_velocity'], v['max_acceleration'], t0=v['start_time'])
    message = to_joint_trajectory_dict(timed, joint_names, v['point_period'],
                                       stamp=v['start_time'])
    followed = msgs.trajectory_from_dict(joint_names, message)
    times = np.arange(followed.t_start, followed.t_end, 2e-3)
    q, _, _ = followed.sample(np.append(times, followed.t_end))
    free = exact.path_free(q, resolution=1e-3)
    return Plan(result, message, followed, free, scene)
