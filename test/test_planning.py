"""Path planning (notes end of §4): scenes, MuJoCo collision checking, the four planners,
shortcutting, time attached within the limits, the JointTrajectory dict and the picture.

Every returned path is swept by an oracle written here, not by the planner's checker: its own
MuJoCo model (the robot MJCF plus the scene, contacts switched on in this file), MuJoCo's
collision detection (mj_kinematics, mj_collision) at every sample, no margin, at half the
planner's step.
The planners run with a margin and a step no coarser than ``certified_resolution`` (2·margin /
sweep bound), so the oracle must find no contact anywhere between their samples.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest
from scipy import ndimage

from robot_control.errors import ConfigError
from robot_control.planning import (CollisionChecker, ProbabilisticRoadmap, collision_model,
                                    load_scene, path_length, potential_field, rrt, rrt_connect,
                                    scene_spec, shortcut_path, time_path,
                                    to_joint_trajectory_dict)
from robot_control.trajectories import Trajectory, TrajectoryError
from sim_bridge.robots import build_robot

SCENES = {'two_link_arm': 'two_link_obstacles', 'arm7': 'arm7_obstacles'}
MARGIN = {'two_link_arm': 0.01, 'arm7': 0.02}  # m: the planners' inflation
QUERIES = {'two_link_arm': 10, 'arm7': 10}
PLANNERS = ('potential_field', 'prm', 'rrt', 'rrt_connect')
PRM_SIZE = {'two_link_arm': (250, 10, False), 'arm7': (300, 10, True)}  # samples, k, lazy
V_MAX = {'two_link_arm': [1.5, 2.0], 'arm7': [1.0, 1.0, 1.2, 1.2, 2.0, 2.0, 2.0]}
A_MAX = {'two_link_arm': [4.0, 6.0], 'arm7': [3.0, 3.0, 4.0, 4.0, 6.0, 6.0, 6.0]}


# --------------------------------------------------------------------------------------------
# The oracle: an independent MuJoCo model and sweep
# --------------------------------------------------------------------------------------------

class Oracle:
    """The robot among the scene's obstacles with contacts on, built here from scene_spec."""

    def __init__(self, robot: str) -> None:
        spec = scene_spec(robot, SCENES[robot])
        obstacles = {o.name for o in load_scene(SCENES[robot]).obstacles}
        for geom in spec.geoms:
            if geom.name in obstacles or geom.parent.name != 'world':
                geom.contype, geom.conaffinity, geom.margin = 1, 1, 0.0
        self.model = spec.compile()
        self.data = mujoco.MjData(self.model)

    def colliding(self, q: np.ndarray) -> bool:
        """MuJoCo's own contacts at q (penetration only)."""
        model, data = self.model, self.data
        data.qpos[:] = q
        mujoco.mj_kinematics(model, data)
        mujoco.mj_collision(model, data)
        return bool(data.ncon) and bool(data.contact.dist[:data.ncon].min() < 0.0)

    def sweep(self, path: np.ndarray, step: float) -> list[int]:
        """Indices of the path's segments with a contact at samples ``step`` rad apart."""
        bad = []
        for i, (a, b) in enumerate(zip(path, path[1:])):
            count = max(1, int(math.ceil(np.max(np.abs(b - a)) / step)))
            samples = a + (b - a) * (np.arange(count + 1) / count)[:, None]
            if any(self.colliding(q) for q in samples):
                bad.append(i)
        return bad


@pytest.fixture(scope='module')
def oracles() -> dict[str, Oracle]:
    return {robot: Oracle(robot) for robot in SCENES}


@pytest.fixture(scope='module')
def checkers() -> dict[str, CollisionChecker]:
    out = {}
    for robot, scene in SCENES.items():
        probe = CollisionChecker(robot, scene, margin=MARGIN[robot])
        out[robot] = CollisionChecker(robot, scene, margin=MARGIN[robot],
                                      resolution=min(0.02, probe.certified_resolution()))
    return out



@pytest.fixture(scope='module')
def plans(checkers) -> dict[tuple[str, str], list]:
    """Every planner on every robot's queries, each query seeded by its index."""
    out = {}
    for robot, checker in checkers.items():
        queries = checker.blocked_queries(QUERIES[robot])
        samples, k, lazy = PRM_SIZE[robot]
        roadmap = ProbabilisticRoadmap(checker, np.random.default_rng(3), samples, k, lazy=lazy)
        run = {
            'potential_field': lambda s, g, rng: potential_field(checker, s, g, rng),
            'prm': lambda s, g, rng: roadmap.query(s, g),
            'rrt': lambda s, g, rng: rrt(checker, s, g, rng),
            'rrt_connect': lambda s, g, rng: rrt_connect(checker, s, g, rng),
        }
        for name in PLANNERS:
            out[robot, name] = [(s, g, run[name](s, g, np.random.default_rng(i)))
                                for i, (s, g) in enumerate(queries)]
    return out


# --------------------------------------------------------------------------------------------
# Scenes and the collision model
# --------------------------------------------------------------------------------------------

def test_scenes_hold_the_obstacles_and_leave_the_robot_model_alone():
    two_link = load_scene('two_link_obstacles')
    assert [(o.name, o.kind) for o in two_link.obstacles] == [
        ('block', 'box'), ('ball', 'sphere'), ('post', 'capsule')]
    arm7 = load_scene('arm7_obstacles')
    assert {o.kind for o in arm7.obstacles} == {'box'} and len(arm7.obstacles) == 4
    # the capsule's fromto became a centre, a half-length and an axis
    post = two_link.obstacles[2]
    np.testing.assert_allclose(post.position, [0.17, 0.0, -0.445])
    assert post.size[1] == pytest.approx(0.5 * math.hypot(0.10, 0.21))
    # the simulated model is what it was: drawn-only link geoms, no obstacles
    model, _ = build_robot('two_link_arm')
    assert model.ngeom == 4 and not np.any(model.geom_contype) and not np.any(
        model.geom_conaffinity)
    collide, robot_geoms, obstacle_geoms = collision_model('two_link_arm', 'two_link_obstacles')
    assert collide.ngeom == 7 and len(robot_geoms) == 3 and len(obstacle_geoms) == 3
    with pytest.raises(ConfigError, match='no scene file'):
        load_scene('no_such_scene')


def test_joint_limits_come_from_the_mjcf(checkers):
    two_link, arm7 = checkers['two_link_arm'], checkers['arm7']
    np.testing.assert_allclose(two_link.lower, [-math.pi] * 2)  # unlimited hinges
    np.testing.assert_allclose(arm7.upper, [2.9] * 7)  # range="-2.9 2.9", radians
    assert arm7.in_collision(np.array([3.0, 0, 0, 0, 0, 0, 0]))  # outside the limits
    assert two_link.joint_names == ('joint1', 'joint2')
    with pytest.raises(ConfigError, match='2 joints'):
        two_link.in_collision(np.zeros(3))


def _segment_distance(p0, p1, c0, c1) -> float:
    """Distance between two 3-D segments (dense sampling of one, exact projection on the
    other), good to 1e-6 m here."""
    s = np.linspace(0.0, 1.0, 20001)[:, None]
    points = p0 + s * (p1 - p0)
    d = c1 - c0
    t = np.clip((points - c0) @ d / (d @ d), 0.0, 1.0)[:, None]
    return float(np.min(np.linalg.norm(points - (c0 + t * d), axis=1)))


def test_checker_agrees_with_mujoco_contacts_and_geometry(oracles):
    plain = CollisionChecker('two_link_arm', 'two_link_obstacles')
    oracle = oracles['two_link_arm']
    # straight arm at the ball (centre at 0.425 m, angle 2.29 rad): colliding
    at_ball = np.array([math.atan2(0.32, -0.28), 0.0])
    # straight down: free; its clearance to the post is a segment-segment distance
    down = np.array([-math.pi / 2, 0.0])
    assert plain.in_collision(at_ball) and oracle.colliding(at_ball)
    assert not plain.in_collision(down) and not oracle.colliding(down)
    post = load_scene('two_link_obstacles').obstacles[2]
    axis = post.rotation[:, 2] * post.size[1]
    ends = (post.position - axis, post.position + axis)
    tip = np.array([0.0, 0.0, -0.55])
    # link1 (radius 0.015) and link2 (0.012) end to end, the tool ball (0.01) at the tip
    per_geom = [_segment_distance(np.zeros(3), np.array([0.0, 0.0, -0.3]), *ends) - 0.015,
                _segment_distance(np.array([0.0, 0.0, -0.3]), tip, *ends) - 0.012,
                _segment_distance(tip, tip, *ends) - 0.01]
    assert plain.distance(down) == pytest.approx(min(per_geom) - post.size[0], abs=1e-5)
    arm7 = CollisionChecker('arm7', 'arm7_obstacles')
    forward = np.array([0.0, -math.pi / 2, 0, 0, 0, 0, 0])  # horizontal at z=0.15 into the table
    assert arm7.in_collision(forward) and oracles['arm7'].colliding(forward)
    assert not arm7.in_collision(np.zeros(7)) and not oracles['arm7'].colliding(np.zeros(7))
    # folded back and down onto the floor
    assert arm7.in_collision(np.array([0.0, 2.5, 0, 0, 0, 0, 0]))
    # random configurations: the checker, its clearance sign and MuJoCo's contacts agree
    rng = np.random.default_rng(0)
    for robot, checker in (('two_link_arm', plain), ('arm7', arm7)):
        for _ in range(300):
            q = checker.sample(rng)
            colliding = checker.in_collision(q)
            assert colliding == oracles[robot].colliding(q)
            assert colliding == (checker.distance(q) < 0.0)


def test_margin_inflates_and_segments_are_checked_densely():
    inflated = CollisionChecker('two_link_arm', 'two_link_obstacles', margin=0.1)
    plain = CollisionChecker('two_link_arm', 'two_link_obstacles')
    down = np.array([-math.pi / 2, 0.0])
    clearance = plain.distance(down)
    assert 0.0 < clearance < 0.1 and inflated.in_collision(down)
    assert inflated.distance(down) == pytest.approx(clearance)
    # a segment sweeping link2 through the ball between two free ends is blocked
    a, b = np.array([-1.8, 0.0]), np.array([-0.5, 0.0])
    assert not plain.in_collision(a) and not plain.in_collision(b)
    assert not plain.segment_free(a, b) and not plain.segment_free(a, b, resolution=0.001)
    assert plain.segment_free(np.array([0.5, 2.0]), np.array([1.0, 2.0]))
    assert plain.certified_resolution() == 0.0
    assert inflated.certified_resolution() == pytest.approx(0.2 / plain.sweep_bound())


# --------------------------------------------------------------------------------------------
# Planners
# --------------------------------------------------------------------------------------------

@pytest.mark.parametrize('robot', list(SCENES))
@pytest.mark.parametrize('planner', PLANNERS)
def test_planner_finds_collision_free_paths(plans, checkers, oracles, robot, planner):
    checker = checkers[robot]
    results = plans[robot, planner]
    assert len(results) == QUERIES[robot]
    for start, goal, result in results:
        assert result.success, result.message
        assert result.planner.startswith(planner)
        path = result.path
        assert path.shape[1] == checker.n_joints and path.shape[0] >= 2
        np.testing.assert_array_equal(path[0], start)
        np.testing.assert_array_equal(path[-1], goal)
        assert np.all(path >= checker.lower) and np.all(path <= checker.upper)
        assert oracles[robot].sweep(path, checker.resolution / 2) == []
        assert result.planning_time > 0 and result.iterations > 0 and result.nodes > 0
        assert result.length >= np.linalg.norm(goal - start) - 1e-12


def test_planners_are_deterministic_for_a_seed(checkers):
    checker = checkers['two_link_arm']
    start, goal = checker.blocked_queries(1, seed=11)[0]
    for plan in (lambda rng: rrt(checker, start, goal, rng),
                 lambda rng: rrt_connect(checker, start, goal, rng),
                 lambda rng: potential_field(checker, start, goal, rng),
                 lambda rng: ProbabilisticRoadmap(checker, rng, 80, 8).query(start, goal)):
        first, second = plan(np.random.default_rng(5)), plan(np.random.default_rng(5))
        np.testing.assert_array_equal(first.path, second.path)


def test_roadmap_is_built_once_and_queried_many_times(checkers):
    checker = checkers['two_link_arm']
    roadmap = ProbabilisticRoadmap(checker, np.random.default_rng(1), 150, 8)
    nodes = roadmap.nodes.copy()
    edges = len(roadmap.edges)
    assert edges > 150 and roadmap.build_checks > 0
    for start, goal in checker.blocked_queries(3, seed=2):
        assert roadmap.query(start, goal).success
    np.testing.assert_array_equal(roadmap.nodes, nodes)
    assert len(roadmap.edges) == edges  # queries add no roadmap edges


def test_unplannable_queries_fail_with_a_reason(checkers):
    checker = checkers['two_link_arm']
    free = np.array([0.5, 2.0])
    blocked = np.array([math.atan2(0.32, -0.28), 0.0])
    for result in (rrt(checker, blocked, free, np.random.default_rng(0)),
                   rrt_connect(checker, free, blocked, np.random.default_rng(0)),
                   potential_field(checker, free, blocked, np.random.default_rng(0)),
                   ProbabilisticRoadmap(checker, np.random.default_rng(0), 30, 5).query(
                       free, blocked)):
        assert not result.success and 'in collision' in result.message
        assert result.path.shape == (0, 2) and result.length == math.inf
    # the two-link arm's joints have no limits: the planner's box is +-pi, and says so
    assert 'is outside [-3.142, 3.142], the range planned for joint1 (it has no limits' in rrt(
        checker, free, np.array([4.0, 0.0]), np.random.default_rng(0)).message
    few = rrt(checker, *checker.blocked_queries(1, seed=3)[0], np.random.default_rng(0),
              max_iterations=1)
    assert not few.success and 'not reached in 1 iterations' in few.message
    with pytest.raises(ConfigError, match='finite joint values'):
        rrt(checker, np.zeros(3), free, np.random.default_rng(0))


# --------------------------------------------------------------------------------------------
# Shortcutting and timing
# --------------------------------------------------------------------------------------------

@pytest.mark.parametrize('robot', list(SCENES))
def test_shortcutting_never_lengthens_and_stays_free(plans, checkers, oracles, robot):
    checker = checkers[robot]
    for planner in ('potential_field', 'rrt'):
        for index, (start, goal, result) in enumerate(plans[robot, planner]):
            short = shortcut_path(checker, result.path, np.random.default_rng(index),
                                  iterations=40)
            assert path_length(short) <= result.length + 1e-12
            np.testing.assert_array_equal(short[0], start)
            np.testing.assert_array_equal(short[-1], goal)
            assert oracles[robot].sweep(short, checker.resolution / 2) == []
    # without the greedy pass too, on one path at a time
    path = plans[robot, 'rrt'][0][2].path
    lengths = [path_length(path)]
    for step in range(5):
        path = shortcut_path(checker, path, np.random.default_rng(step), iterations=5,
                             greedy=False)
        lengths.append(path_length(path))
    assert all(b <= a + 1e-12 for a, b in zip(lengths, lengths[1:]))


def _check_limits(trajectory: Trajectory, v_max, a_max, waypoints: np.ndarray) -> np.ndarray:
    """Sample densely; assert the limits and the waypoints; return the sampled positions."""
    t = np.linspace(trajectory.t_start, trajectory.t_end, 20001)
    q, qd, qdd = trajectory.sample(t)
    assert np.all(np.abs(qd) <= np.asarray(v_max) * (1 + 1e-9) + 1e-12)
    assert np.all(np.abs(qdd) <= np.asarray(a_max) * (1 + 1e-6) + 1e-9)
    boundaries = [trajectory.t_start] + [segment.t1 for segment in trajectory.segments]
    q_at, qd_at, _ = trajectory.sample(np.array(boundaries))
    np.testing.assert_allclose(q_at, waypoints, atol=1e-12)
    np.testing.assert_allclose(qd_at, 0.0, atol=1e-9)  # stops at every waypoint
    return q


@pytest.mark.parametrize('profile', ['trapezoidal', 'quintic', 'cubic'])
@pytest.mark.parametrize('robot', list(SCENES))
def test_timed_path_respects_limits_and_stays_on_the_path(plans, checkers, oracles, robot,
                                                          profile):
    checker = checkers[robot]
    v_max, a_max = V_MAX[robot], A_MAX[robot]
    for index, (_, _, result) in enumerate(plans[robot, 'rrt_connect'][:3]):
        path = shortcut_path(checker, result.path, np.random.default_rng(index), iterations=40)
        trajectory = time_path(path, v_max, a_max, profile=profile)
        assert isinstance(trajectory, Trajectory) and len(trajectory.segments) == len(path) - 1
        q = _check_limits(trajectory, v_max, a_max, path)
        # between waypoints the motion stays on the straight segment the planner checked
        for segment, a, b in zip(trajectory.segments, path, path[1:]):
            tt = np.linspace(segment.t0, segment.t1, 201)
            qs = trajectory.sample(tt)[0]
            s = (qs - a) @ (b - a) / ((b - a) @ (b - a))
            np.testing.assert_allclose(qs, a + s[:, None] * (b - a), atol=1e-9)
            assert np.all(np.diff(s) >= -1e-12)
        assert not any(oracles[robot].colliding(x) for x in q[::20])


def test_trapezoidal_timing_is_the_minimum_along_the_line():
    # one segment: joint 2 moves 2 rad at 1 rad/s, 2 rad/s^2 -> 2/1 + 1/2 = 2.5 s; joint 1
    # moves 1 rad in the same time at half the speed and acceleration
    trajectory = time_path([[0.0, 0.0], [1.0, 2.0]], [5.0, 1.0], [10.0, 2.0])
    assert trajectory.t_end == pytest.approx(2.5)
    _, qd, qdd = trajectory.sample(np.linspace(0, 2.5, 5001))
    assert np.max(np.abs(qd[:, 1])) == pytest.approx(1.0)
    assert np.max(np.abs(qdd[:, 0])) == pytest.approx(1.0)
    # a joint that does not move, and repeated waypoints, are fine
    still = time_path([[0.0, 1.0], [0.0, 1.0], [0.5, 1.0]], 1.0, 1.0, profile='quintic')
    assert len(still.segments) == 1 and np.all(still.sample(0.3)[0][1] == 1.0)
    with pytest.raises(TrajectoryError, match='two distinct waypoints'):
        time_path([[0.0, 1.0], [0.0, 1.0]], 1.0, 1.0)
    with pytest.raises(TrajectoryError, match='v_max'):
        time_path([[0.0], [1.0]], 0.0, 1.0)
    with pytest.raises(TrajectoryError, match='profile'):
        time_path([[0.0], [1.0]], 1.0, 1.0, profile='septic')


def test_joint_trajectory_dict_has_the_message_shape():
    trajectory = time_path([[0.0, 0.0], [0.3, -0.2], [0.1, 0.4]], [1.0, 1.0], [2.0, 2.0])
    message = to_joint_trajectory_dict(trajectory, ['joint1', 'joint2'], dt=0.1,
                                       frame_id='base')
    assert message['header'] == {'stamp': {'sec': 0, 'nanosec': 0}, 'frame_id': 'base'}
    assert message['joint_names'] == ['joint1', 'joint2']
    points = message['points']
    times = [p['time_from_start']['sec'] + 1e-9 * p['time_from_start']['nanosec']
             for p in points]
    assert times[0] == 0.0 and times[-1] == pytest.approx(trajectory.t_end, abs=1e-9)
    assert all(b > a for a, b in zip(times, times[1:]))
    assert points[1]['time_from_start'] == {'sec': 0, 'nanosec': 100_000_000}
    assert all(0 <= p['time_from_start']['nanosec'] < 1_000_000_000 for p in points)
    np.testing.assert_allclose(points[-1]['positions'], [0.1, 0.4])
    assert points[-1]['velocities'] == pytest.approx([0.0, 0.0])
    assert set(points[0]) == {'positions', 'velocities', 'accelerations', 'effort',
                              'time_from_start'}
    assert all(isinstance(x, float) for x in points[3]['positions'])
    with pytest.raises(TrajectoryError, match='3 joint names'):
        to_joint_trajectory_dict(trajectory, ['a', 'b', 'c'], dt=0.1)


# --------------------------------------------------------------------------------------------
# The picture
# --------------------------------------------------------------------------------------------

def test_plot_plan_writes_the_cspace_and_workspace_png(plans, checkers, tmp_path):
    from robot_control.planning.plotting import cspace_grid, obstacle_outline, plot_plan

    checker = checkers['two_link_arm']
    result = plans['two_link_arm', 'rrt_connect'][0][2]
    out = plot_plan(result, checker, tmp_path / 'two_link.png', grid=60)
    assert out.stat().st_size > 10_000 and out.read_bytes()[:4] == b'\x89PNG'
    q1, q2, blocked = cspace_grid(checker, 80)
    assert blocked.shape == (80, 80) and 0.05 < blocked.mean() < 0.3
    # the scene keeps the free C-space in one piece (so any two free queries are solvable)
    assert ndimage.label(~blocked)[1] == 1 and ndimage.label(blocked)[1] >= 3
    for obstacle in checker.scene.obstacles:
        outline = obstacle_outline(obstacle)
        assert outline.shape[1] == 2 and len(outline) >= 4
    arm7 = plans['arm7', 'prm'][0][2]
    assert plot_plan(arm7, checkers['arm7'], tmp_path / 'arm7.png').stat().st_size > 10_000


# --------------------------------------------------------------------------------------------
# The planners' parameters as the notes define them (issue 26: checks that can fail)
# --------------------------------------------------------------------------------------------

def test_potential_field_repulsive_term_is_half_eta_inverse_distance_squared(checkers):
    """§4: U(q) = 1/2 k_a |q - q_goal|^2 + 1/2 eta (1/rho - 1/rho_0)^2 (rho < rho_0, else no
    repulsive term), rho the clearance. repulsive_potential is that term (0 beyond rho_0, its
    value and slope 0 at rho_0); and the planner's first move from a start 0.060 m from an
    obstacle is -step grad U / |grad U| of U written here (central differences, as the
    planner's): the repulsive term turns it by 20 degrees there, so eta doubled or the square
    dropped turns the move (cosine to 1e-6)."""
    from robot_control.planning.planners import repulsive_potential
    eta, rho_0 = 0.002, 0.08
    for rho in (0.01, 0.04, 0.079):
        assert repulsive_potential(rho, eta, rho_0) == pytest.approx(
            0.5 * eta * (1 / rho - 1 / rho_0)**2, rel=1e-12)
    assert repulsive_potential(rho_0, eta, rho_0) == 0.0 == repulsive_potential(0.5, eta, rho_0)
    assert repulsive_potential(rho_0 - 1e-6, eta, rho_0) < 1e-9  # continuous, flat at rho_0
    checker = checkers['two_link_arm']
    start, goal = np.array([1.44296773, -2.03791584]), np.array([0.3, -1.2])
    clearance = checker.distance(start, distmax=1.0) - checker.margin
    assert clearance == pytest.approx(0.060, abs=5e-4)

    def U(q, eta=eta):
        rho = checker.distance(q, distmax=1.0) - checker.margin
        return 0.5 * float((q - goal) @ (q - goal)) + (
            0.5 * eta * (1 / rho - 1 / rho_0)**2 if rho < rho_0 else 0.0)

    def direction(eta):
        h = 1e-3
        grad = np.array([(U(start + h * e, eta) - U(start - h * e, eta)) / (2 * h)
                         for e in np.eye(2)])
        return -grad / np.linalg.norm(grad)
    result = potential_field(checker, start, goal, np.random.default_rng(0))
    assert result.success
    move = result.path[1] - result.path[0]
    assert np.linalg.norm(move) == pytest.approx(0.1, rel=1e-12)  # the step
    move = move / np.linalg.norm(move)
    assert move @ direction(eta) == pytest.approx(1.0, abs=1e-6)
    turn = math.degrees(math.acos(direction(eta) @ direction(0.0)))
    print(f'first move turned {turn:.3g} deg by the repulsive term; with 2 eta '
          f'{math.degrees(math.acos(min(1.0, direction(eta) @ direction(2 * eta)))):.3g} deg')
    assert turn > 5.0 and move @ direction(2 * eta) < 1.0 - 1e-4


def test_potential_field_walks_out_of_local_minima_in_steps(plans, checkers):
    """§4, potential field + random walk: on the two-link queries the descent stalls and the
    planner walks (random_walks > 0 on most queries, none where the descent goes straight
    through); every move of the path, descent or walk, is at most one step (0.1 rad: a
    factor 2 in the walk's or the descent's step fails), the last one (to the goal) at most
    the goal radius (0.6 rad)."""
    walks = []
    for _, _, result in plans['two_link_arm', 'potential_field']:
        moves = np.linalg.norm(np.diff(result.path, axis=0), axis=1)
        assert moves[:-1].max() <= 0.1 * (1 + 1e-12) and moves[-1] <= 0.6
        walks.append(result.extra['random_walks'])
    print('random walks per query:', walks)
    assert sum(w > 0 for w in walks) >= len(walks) // 2 and min(walks) == 0
    walked = [r for _, _, r in plans['two_link_arm', 'potential_field']
              if r.extra['random_walks'] > 0][0]
    assert len(walked.path) > 2 * np.linalg.norm(walked.path[-1] - walked.path[0]) / 0.1


def test_prm_joins_each_sample_to_its_k_nearest(checkers):
    """§4, PRM: every sample is joined to its k nearest samples (brute force here, not the
    planner's cKDTree) and to no other -- an edge is among the k nearest of one of its ends;
    k - 1 or k + 1 neighbours fail."""
    checker = checkers['two_link_arm']
    k = 6
    roadmap = ProbabilisticRoadmap(checker, np.random.default_rng(8), 60, k)
    nodes = roadmap.nodes
    distances = np.linalg.norm(nodes[:, None, :] - nodes[None, :, :], axis=2)
    np.fill_diagonal(distances, np.inf)
    nearest = [set(np.argsort(row)[:k].tolist()) for row in distances]
    expected = {(min(i, j), max(i, j)) for i in range(len(nodes)) for j in nearest[i]}
    assert set(roadmap.edges) == expected
    for (i, j), (length, verdict) in roadmap.edges.items():
        assert length == pytest.approx(distances[i, j], rel=1e-12)
        assert verdict == checker.segment_free(nodes[i], nodes[j], check_ends=False)


@pytest.mark.parametrize('planner', [rrt, rrt_connect])
def test_rrt_edges_are_at_most_the_step_eta(checkers, planner):
    """§4, RRT (goal bias, step eta): every edge of the tree's path is at most eta = 0.3 rad
    and those that steered to a sample further away exactly eta (most: a factor 2 in the
    steering fails either way)."""
    checker = checkers['two_link_arm']
    eta, edges = 0.3, []
    for i, (start, goal) in enumerate(checker.blocked_queries(4, seed=21)):
        result = planner(checker, start, goal, np.random.default_rng(i), step_size=eta)
        assert result.success, result.message
        edges += np.linalg.norm(np.diff(result.path, axis=0), axis=1).tolist()
    edges = np.array(edges)
    assert edges.max() <= eta * (1 + 1e-12)
    assert np.mean(np.abs(edges - eta) < 1e-9) > 0.6
