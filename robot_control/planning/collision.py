"""Collision checking in configuration space with MuJoCo (notes end of §4).

The notes' first step is the obstacle-free configuration space C_free, "difficult, use
over-approximations of robot and obstacles": C_free is never built, it is sampled. A
configuration q is free when no robot link touches an obstacle (or, with self collision,
another link that is not its parent or child), inflated by ``margin``. The test runs MuJoCo's
own collision pipeline (``mj_kinematics`` + ``mj_collision``) on a private collision model
(robot_control.planning.scene.collision_model); the clearance is ``mj_geomDistance`` over the
same geom pairs. A straight joint-space segment is free when densely interpolated points are.

Over-approximation, made explicit: between two samples at most ``resolution`` apart in every
joint, no point of the robot moves further than resolution/2 · Σ_j r_j, r_j the largest
distance of a link point from joint j's axis (``sweep_bound``); a margin at least that large
makes the sampled test conservative.
"""

from __future__ import annotations

import collections
import functools
import itertools
import math

import mujoco
import numpy as np
from numpy.typing import ArrayLike

from robot_control.errors import ConfigError
from robot_control.planning.scene import SceneLike, collision_model, load_scene

DEFAULT_RESOLUTION = 0.02  # rad: joint-space step of segment_free
FAR = 10.0  # m: clearance reported when nothing is near (mj_geomDistance's distmax)


class CollisionChecker:
    """Robot ``robot_name`` among the obstacles of ``scene`` (name, path, Scene or None).

    ``lower``/``upper`` are the joint limits: the MJCF's ``range`` where a joint is limited,
    else ±pi (the C-space is the box between them; angles do not wrap).
    """

    def __init__(self, robot_name: str, scene: SceneLike = None, margin: float = 0.0,
                 self_collision: bool = True, resolution: float = DEFAULT_RESOLUTION) -> None:
        """Build the private collision model; ``resolution`` [rad] is segment_free's default."""
        if not (math.isfinite(resolution) and resolution > 0.0):
            raise ConfigError(f'resolution={resolution:g} must be a positive joint step (rad)')
        self.robot_name = robot_name
        self.scene = load_scene(scene)
        self.margin = float(margin)
        self.self_collision = self_collision
        self.resolution = float(resolution)
        self.model, self.robot_geoms, self.obstacle_geoms = collision_model(
            robot_name, self.scene, margin, self_collision)
        self.data = mujoco.MjData(self.model)
        model = self.model
        allowed = (mujoco.mjtJoint.mjJNT_HINGE, mujoco.mjtJoint.mjJNT_SLIDE)
        for joint in range(model.njnt):
            if mujoco.mjtJoint(int(model.jnt_type[joint])) not in allowed:
                raise ConfigError(f'robot {robot_name!r}: joint {joint} is not a hinge or slide '
                                  'joint; planning needs one coordinate per joint')
        self.joint_names = tuple(mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j)
                                 for j in range(model.njnt))
        self.qpos_index = np.asarray(model.jnt_qposadr, dtype=int)
        limited = np.asarray(model.jnt_limited, dtype=bool)
        self.limited = limited  # per joint: has a range of its own (else the box is +-pi)
        self.lower = np.where(limited, model.jnt_range[:, 0], -math.pi)
        self.upper = np.where(limited, model.jnt_range[:, 1], math.pi)
        self._limits = list(zip(self.lower.tolist(), self.upper.tolist()))
        self.pairs = self._geom_pairs()
        self.checks = 0  # in_collision calls since construction (planners report it)

    @property
    def n_joints(self) -> int:
        """Dimension of the configuration space."""
        return int(self.lower.size)

    def _geom_pairs(self) -> list[tuple[int, int]]:
        """The geom pairs MuJoCo's contact filter lets collide (for ``distance``)."""
        model = self.model
        pairs = []
        for g1, g2 in itertools.combinations(self.robot_geoms + self.obstacle_geoms, 2):
            compatible = ((model.geom_contype[g1] & model.geom_conaffinity[g2])
                          or (model.geom_contype[g2] & model.geom_conaffinity[g1]))
            b1, b2 = int(model.body_weldid[model.geom_bodyid[g1]]), int(
                model.body_weldid[model.geom_bodyid[g2]])
            parent1 = int(model.body_weldid[model.body_parentid[b1]])
            parent2 = int(model.body_weldid[model.body_parentid[b2]])
            family = b1 == b2 or (b1 != 0 and b2 != 0 and (parent1 == b2 or parent2 == b1))
            if compatible and not family:
                pairs.append((g1, g2))
        return pairs

    def _set(self, q: ArrayLike) -> np.ndarray:
        """Put q into the private data and compute the geom poses; q as a float array."""
        q = np.asarray(q, dtype=float)
        if q.shape != self.lower.shape:
            raise ConfigError(f'q has shape {q.shape}; robot {self.robot_name!r} has '
                              f'{self.n_joints} joints')
        self.data.qpos[self.qpos_index] = q
        mujoco.mj_kinematics(self.model, self.data)
        return q

    def within_limits(self, q: ArrayLike) -> bool:
        """True when lower <= q <= upper."""
        q = np.asarray(q, dtype=float)
        return not ((q < self.lower).any() or (q > self.upper).any())

    def outside(self, q: ArrayLike) -> str:
        """Why ``q`` is outside the C-space box ('' when it is inside): the first joint beyond
        its limits, or beyond +-pi where the joint has none."""
        q = np.asarray(q, dtype=float)
        for j in np.flatnonzero((q < self.lower) | (q > self.upper)):
            box = f'[{self.lower[j]:.4g}, {self.upper[j]:.4g}]'
            if self.limited[j]:
                return f'outside the limits {box} of {self.joint_names[j]}'
            return (f'outside {box}, the range planned for {self.joint_names[j]} (it has no '
                    'limits; angles do not wrap)')
        return ''

    def in_collision(self, q: ArrayLike) -> bool:
        """True when q is outside the joint limits or a contact is closer than ``margin``."""
        self.checks += 1
        q = np.asarray(q, dtype=float)
        values = q.tolist()  # a Python loop beats two numpy reductions on 2-7 joints
        if len(values) != len(self._limits):
            raise ConfigError(f'q has shape {q.shape}; robot {self.robot_name!r} has '
                              f'{self.n_joints} joints')
        for value, (low, high) in zip(values, self._limits):
            if not low <= value <= high:
                return True
        self.data.qpos[self.qpos_index] = q
        mujoco.mj_kinematics(self.model, self.data)
        mujoco.mj_collision(self.model, self.data)
        ncon = self.data.ncon
        # MuJoCo reports the pairs nearer than the geoms' margin, which is self.margin
        return bool(ncon) and bool(self.data.contact.dist[:ncon].min() < self.margin)

    def distance(self, q: ArrayLike, distmax: float = FAR) -> float:
        """Signed clearance [m]: the smallest mj_geomDistance over the colliding pairs
        (negative in penetration), capped at ``distmax``."""
        self._set(q)
        clearance = float(distmax)
        for g1, g2 in self.pairs:
            clearance = min(clearance, mujoco.mj_geomDistance(self.model, self.data, g1, g2,
                                                              clearance, None))
        return clearance

    def segment_free(self, q0: ArrayLike, q1: ArrayLike, resolution: float | None = None,
                     check_ends: bool = True) -> bool:
        """True when the straight segment q0 → q1 is free at points no more than ``resolution``
        [rad] apart in any joint (default: the checker's). Points are checked in bisection
        order (midpoint first), so a blocked segment is usually rejected early."""
        a = np.asarray(q0, dtype=float)
        b = np.asarray(q1, dtype=float)
        step = self.resolution if resolution is None else float(resolution)
        count = max(1, int(math.ceil(float(np.max(np.abs(b - a), initial=0.0)) / step)))
        if check_ends and (self.in_collision(a) or self.in_collision(b)):
            return False
        for k in bisection_order(count):
            if self.in_collision(a + (b - a) * (k / count)):
                return False
        return True

    def path_free(self, path: ArrayLike, resolution: float | None = None) -> bool:
        """True when every segment of the (m, n) waypoint path is free."""
        p = np.asarray(path, dtype=float)
        if p.ndim != 2 or p.shape[0] == 0:
            return False
        if p.shape[0] == 1:
            return not self.in_collision(p[0])
        return all(self.segment_free(p[i], p[i + 1], resolution)
                   for i in range(p.shape[0] - 1))

    def sample(self, rng: np.random.Generator) -> np.ndarray:
        """A uniform configuration in the joint-limit box (maybe in collision)."""
        return rng.uniform(self.lower, self.upper)

    def sample_free(self, rng: np.random.Generator, max_tries: int = 10000) -> np.ndarray:
        """A uniform free configuration (rejection sampling); ConfigError after max_tries."""
        for _ in range(max_tries):
            q = self.sample(rng)
            if not self.in_collision(q):
                return q
        raise ConfigError(f'no free configuration in {max_tries} samples of robot '
                          f'{self.robot_name!r} in scene {self.scene.name!r}')

    def blocked_queries(self, count: int, seed: int = 7) -> list[tuple[np.ndarray, np.ndarray]]:
        """``count`` random free (start, goal) pairs whose straight segment is blocked, so each
        needs a plan (the queries of the tests and of bench_planning)."""
        rng = np.random.default_rng(seed)
        queries: list[tuple[np.ndarray, np.ndarray]] = []
        while len(queries) < count:
            start, goal = self.sample_free(rng), self.sample_free(rng)
            if not self.segment_free(start, goal):
                queries.append((start, goal))
        return queries

    def certified_resolution(self) -> float:
        """The largest segment_free resolution [rad] for which the sampled test is exact for
        the uninflated robot: 2·margin / sweep_bound (0 when the margin is 0)."""
        return 2.0 * self.margin / self.sweep_bound()

    def sweep_bound(self) -> float:
        """Σ_j r_j [m/rad]: an upper bound on how far any robot point moves when every joint
        turns by one radian (r_j: the largest distance of a link geom's bounding sphere from
        joint j's anchor over the joint-limit box, bounded by the chain's length)."""
        model = self.model
        total = 0.0
        for joint in range(model.njnt):
            body = int(model.jnt_bodyid[joint])
            reach = 0.0
            anchor = float(np.linalg.norm(model.jnt_pos[joint]))
            for geom in self.robot_geoms:
                if _is_descendant(model, int(model.geom_bodyid[geom]), body):
                    reach = max(reach, anchor
                                + _chain_length(model, int(model.geom_bodyid[geom]), body)
                                + float(model.geom_rbound[geom])
                                + float(np.linalg.norm(model.geom_pos[geom])))
            total += reach
        return total


@functools.lru_cache(maxsize=512)
def bisection_order(count: int) -> tuple[int, ...]:
    """Interior indices 1..count-1 of a segment cut into ``count`` pieces, coarse to fine
    (breadth first over the halvings: the midpoint, then the quarter points, ...)."""
    order: list[int] = []
    intervals = collections.deque([(0, count)])
    while intervals:
        low, high = intervals.popleft()
        if high - low < 2:
            continue
        middle = (low + high) // 2
        order.append(middle)
        intervals.append((low, middle))
        intervals.append((middle, high))
    return tuple(order)


def _is_descendant(model: mujoco.MjModel, body: int, ancestor: int) -> bool:
    """True when ``body`` is ``ancestor`` or below it in the kinematic tree."""
    while body > 0:
        if body == ancestor:
            return True
        body = int(model.body_parentid[body])
    return ancestor == 0


def _chain_length(model: mujoco.MjModel, body: int, ancestor: int) -> float:
    """Sum of the body offsets from ``ancestor``'s frame down to ``body``'s frame."""
    length = 0.0
    while body != ancestor and body > 0:
        length += float(np.linalg.norm(model.body_pos[body]))
        body = int(model.body_parentid[body])
    return length
