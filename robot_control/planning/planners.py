"""Path planners in configuration space (notes end of §4: "Sample points in free space, connect
points in free space. How to connect? Potential field + random walk, probabilistic road maps,
rapidly-exploring random trees").

Every planner takes a CollisionChecker, a start and a goal (joint vectors) and a seeded
``numpy.random.Generator``, and returns a PlanResult; the same seed gives the same path. A
path is an (m, n) array of waypoints joined by straight joint-space segments, each segment free
by ``checker.segment_free`` at the checker's resolution. ``shortcut_path`` shortens a path by
random shortcuts; ``robot_control.planning.timing`` attaches time to it.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
import numpy as np
from numpy.typing import ArrayLike
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components, dijkstra
from scipy.spatial import cKDTree

from robot_control.errors import ConfigError
from robot_control.planning.collision import CollisionChecker

__all__ = [
    'PlanResult',
    'ProbabilisticRoadmap',
    'default_step',
    'path_length',
    'potential_field',
    'rrt',
    'rrt_connect',
    'shortcut_path',
]


@dataclass(frozen=True)
class PlanResult:
    """What a planner found: ``path`` is (m, n) (m = 0 on failure); ``iterations`` counts the
    planner's main loop, ``nodes`` the configurations it kept (tree or roadmap size),
    ``collision_checks`` the checker's in_collision calls; ``message`` says why it failed."""

    planner: str
    success: bool
    path: np.ndarray
    planning_time: float
    iterations: int
    nodes: int
    collision_checks: int = 0
    message: str = ''
    extra: dict[str, float] = field(default_factory=dict)

    @property
    def length(self) -> float:
        """Joint-space length of the path [rad] (inf on failure)."""
        return path_length(self.path) if self.success else math.inf


def path_length(path: ArrayLike) -> float:
    """Σ |q_{i+1} − q_i| (Euclidean, joint space) of an (m, n) path; 0 for m < 2."""
    p = np.asarray(path, dtype=float)
    if p.ndim != 2 or p.shape[0] < 2:
        return 0.0
    return float(np.sum(np.linalg.norm(np.diff(p, axis=0), axis=1)))


def _vector(checker: CollisionChecker, name: str, q: ArrayLike) -> np.ndarray:
    """q as a float vector of the checker's dimension; ConfigError otherwise."""
    v = np.asarray(q, dtype=float).ravel()
    if v.shape != (checker.n_joints,) or not np.all(np.isfinite(v)):
        raise ConfigError(f'{name} must be {checker.n_joints} finite joint values, got '
                          f'{np.asarray(q).tolist()}')
    return v


class _Run:
    """Timer, check counter and the failure/success results of one planner call."""

    def __init__(self, planner: str, checker: CollisionChecker) -> None:
        self.planner = planner
        self.checker = checker
        self.start_checks = checker.checks
        self.start_time = time.perf_counter()

    def result(self, path: np.ndarray | None, iterations: int, nodes: int,
               message: str = '', **extra: float) -> PlanResult:
        """A PlanResult: a success when ``path`` is given."""
        elapsed = time.perf_counter() - self.start_time
        n = self.checker.n_joints
        success = path is not None
        return PlanResult(self.planner, success,
                          np.asarray(path, dtype=float) if success else np.zeros((0, n)),
                          elapsed, iterations, nodes, self.checker.checks - self.start_checks,
                          message, dict(extra))

    def endpoints_message(self, start: np.ndarray, goal: np.ndarray) -> str:
        """Why the query cannot be planned at all ('' when start and goal are free)."""
        for name, q in (('start', start), ('goal', goal)):
            if self.checker.in_collision(q):
                where = self.checker.outside(q) or 'in collision'
                return f'{name} {np.round(q, 4).tolist()} is {where}'
        return ''


# --------------------------------------------------------------------------------------------
# Potential field + random walk
# --------------------------------------------------------------------------------------------

def repulsive_potential(d: float, gain: float, influence: float) -> float:
    """The repulsive term of the potential field, 1/2 eta (1/rho - 1/rho_0)^2 within the
    influence distance rho_0 of an obstacle and 0 beyond it (notes §4); rho = ``d`` [m], the
    clearance (at least 0.1 mm: the term is finite on the margin), eta = ``gain``."""
    if d >= influence:
        return 0.0
    d = max(d, 1e-4)
    return 0.5 * gain * (1.0 / d - 1.0 / influence) ** 2


def potential_field(checker: CollisionChecker, start: ArrayLike, goal: ArrayLike,
                    rng: np.random.Generator, *, step: float = 0.1,
                    attractive_gain: float = 1.0, repulsive_gain: float = 0.002,
                    influence: float = 0.08, difference_step: float = 1e-3,
                    max_iterations: int = 3000, stall_iterations: int = 5,
                    walk_steps: int = 40, goal_radius: float = 0.6) -> PlanResult:
    """Gradient descent on U(q) = ½ k_a |q − q_goal|² + Σ ½ k_r (1/d(q) − 1/d_0)² (d < d_0)
    with random walks out of local minima (Barraquand and Latombe's randomized potential
    field; notes end of §4: "potential field + random walk").

    d(q) is the workspace clearance above the checker's margin (``checker.distance``), d_0 =
    ``influence`` [m]; ∇U by central finite differences of U (``difference_step`` [rad]). Each
    move is a fixed ``step`` [rad] down the gradient, taken when its segment is free; when the
    best U has not improved for ``stall_iterations`` moves (a local minimum) or the move is
    blocked, the planner walks ``walk_steps`` random free steps and descends again; each walk
    from a minimum no deeper than the deepest so far is twice as long (up to 32×). Whenever
    the goal is within ``goal_radius`` [rad] and the straight segment to it is free, it goes
    there. The path is every configuration visited: long; shortcut it.
    """
    run = _Run('potential_field', checker)
    q_start = _vector(checker, 'start', start)
    q_goal = _vector(checker, 'goal', goal)
    problem = run.endpoints_message(q_start, q_goal)
    if problem:
        return run.result(None, 0, 0, problem)
    lipschitz = checker.sweep_bound()  # |d(q + δ) − d(q)| <= lipschitz |δ|_inf

    def clearance(q: np.ndarray) -> float:
        return checker.distance(q, distmax=influence + 1.0) - checker.margin

    def repulsive(d: float) -> float:
        return repulsive_potential(d, repulsive_gain, influence)

    def potential(q: np.ndarray) -> float:
        return 0.5 * attractive_gain * float(np.dot(q - q_goal, q - q_goal)) + repulsive(
            clearance(q))

    def gradient(q: np.ndarray) -> np.ndarray:
        grad = attractive_gain * (q - q_goal)  # the attractive part's exact gradient
        if clearance(q) - lipschitz * difference_step >= influence:
            return grad  # no neighbour within the repulsive field: its differences are 0
        for j in range(q.size):
            offset = np.zeros(q.size)
            offset[j] = difference_step
            grad[j] += (repulsive(clearance(q + offset)) - repulsive(clearance(q - offset))) \
                / (2.0 * difference_step)
        return grad

    path = [q_start]
    q = q_start
    best = potential(q)
    since_best = 0
    walks = 0
    deepest_minimum = math.inf  # the lowest U at which descent has stalled so far
    escalation = 0  # walks since the last new deepest minimum: each walk goes further
    for iteration in range(1, max_iterations + 1):
        if float(np.linalg.norm(q - q_goal)) <= goal_radius and checker.segment_free(
                q, q_goal, check_ends=False):
            path.append(q_goal)
            return run.result(np.array(path), iteration, len(path), random_walks=walks)
        grad = gradient(q)
        norm = float(np.linalg.norm(grad))
        blocked = True
        if norm > 1e-12:
            candidate = np.clip(q - step * grad / norm, checker.lower, checker.upper)
            if not checker.in_collision(candidate) and checker.segment_free(
                    q, candidate, check_ends=False):
                q = candidate
                path.append(q)
                blocked = False
                value = potential(q)
                if value < best - 1e-9:
                    best, since_best = value, 0
                else:
                    since_best += 1
        if blocked or since_best >= stall_iterations:
            if best < deepest_minimum * (1.0 - _NEW_MINIMUM) - 1e-9:
                deepest_minimum, escalation = best, 0
            else:
                escalation += 1
            walks += 1
            q = _random_walk(checker, q, rng, step, walk_steps * 2 ** min(escalation, 5), path)
            best, since_best = potential(q), 0
    return run.result(None, max_iterations, len(path),
                      f'goal not reached in {max_iterations} iterations ({walks} random walks)',
                      random_walks=walks)


_NEW_MINIMUM = 0.02  # a stall counts as a new, deeper minimum when U fell by 2 %


def _random_walk(checker: CollisionChecker, q: np.ndarray, rng: np.random.Generator,
                 step: float, steps: int, path: list[np.ndarray]) -> np.ndarray:
    """``steps`` moves of length ``step`` in a slowly turning random direction (a fresh one
    whenever a move is blocked), each move free; the visited points are appended to path."""
    direction = rng.standard_normal(q.size)
    for _ in range(steps):
        direction = direction / np.linalg.norm(direction)
        candidate = np.clip(q + step * direction, checker.lower, checker.upper)
        if not checker.in_collision(candidate) and checker.segment_free(q, candidate,
                                                                        check_ends=False):
            q = candidate
            path.append(q)
            direction = direction + 0.3 * rng.standard_normal(q.size)
        else:
            direction = rng.standard_normal(q.size)
    return q


# --------------------------------------------------------------------------------------------
# Probabilistic roadmap
# --------------------------------------------------------------------------------------------

class ProbabilisticRoadmap:
    """PRM (Kavraki et al. 1996): free samples joined to their k nearest neighbours (cKDTree)
    by free straight segments, built once; each query joins start and goal to the roadmap and
    runs Dijkstra (notes end of §4: "probabilistic road maps").

    ``lazy`` (Bohlin and Kavraki's lazy PRM) defers the edge checks to the queries: a query
    checks only the edges of its candidate shortest path, drops the blocked ones and searches
    again; every verdict is kept for later queries. It is what makes a 7-joint roadmap cheap.
    """

    def __init__(self, checker: CollisionChecker, rng: np.random.Generator,
                 n_samples: int = 300, k_neighbors: int = 10, lazy: bool = False,
                 max_tries: int = 100000) -> None:
        """Sample ``n_samples`` free configurations and connect each to ``k_neighbors``."""
        if n_samples < 1 or k_neighbors < 1:
            raise ConfigError(f'n_samples={n_samples} and k_neighbors={k_neighbors} must be '
                              '>= 1')
        self.checker = checker
        self.rng = rng
        self.k_neighbors = int(k_neighbors)
        self.lazy = lazy
        started, checks = time.perf_counter(), checker.checks
        self.nodes = np.array([checker.sample_free(rng, max_tries) for _ in range(n_samples)])
        self.tree = cKDTree(self.nodes)
        # edge (i, j), i < j -> (length, verdict: True free, False blocked, None unchecked)
        self.edges: dict[tuple[int, int], tuple[float, bool | None]] = {}
        k = min(self.k_neighbors + 1, n_samples)
        distances, neighbours = self.tree.query(self.nodes, k=k)
        distances = np.asarray(distances).reshape(n_samples, k)
        neighbours = np.asarray(neighbours).reshape(n_samples, k)
        for i in range(n_samples):
            for distance, j in zip(distances[i, 1:], neighbours[i, 1:]):
                edge = (min(i, int(j)), max(i, int(j)))
                if edge not in self.edges:
                    verdict = None if lazy else checker.segment_free(
                        self.nodes[edge[0]], self.nodes[edge[1]], check_ends=False)
                    self.edges[edge] = (float(distance), verdict)
        self.build_time = time.perf_counter() - started
        self.build_checks = checker.checks - checks

    @property
    def n_components(self) -> int:
        """Connected components of the roadmap over its free (or unchecked, if lazy) edges."""
        return int(connected_components(self._graph(len(self.nodes), {}), directed=False)[0])

    def _graph(self, size: int, extra: dict[tuple[int, int], tuple[float, bool | None]]
               ) -> csr_matrix:
        """Sparse symmetric adjacency over the edges not known to be blocked."""
        rows, cols, weights = [], [], []
        for edges in (self.edges, extra):
            for (i, j), (length, verdict) in edges.items():
                if verdict is not False:
                    rows += [i, j]
                    cols += [j, i]
                    weights += [max(length, 1e-12)] * 2
        return csr_matrix((weights, (rows, cols)), shape=(size, size))

    def query(self, start: ArrayLike, goal: ArrayLike, max_searches: int = 1000) -> PlanResult:
        """Shortest roadmap path from start to goal; start and goal are joined to their
        2k nearest roadmap nodes (and to each other) by free segments."""
        checker = self.checker
        run = _Run('prm_lazy' if self.lazy else 'prm', checker)
        q_start = _vector(checker, 'start', start)
        q_goal = _vector(checker, 'goal', goal)
        problem = run.endpoints_message(q_start, q_goal)
        if problem:
            return run.result(None, 0, len(self.nodes), problem)
        n = len(self.nodes)
        points = np.vstack([self.nodes, q_start, q_goal])
        start_id, goal_id = n, n + 1
        extra: dict[tuple[int, int], tuple[float, bool | None]] = {}
        k = min(2 * self.k_neighbors, n)
        for node, q in ((start_id, q_start), (goal_id, q_goal)):
            distances, neighbours = self.tree.query(q, k=k)
            for distance, j in zip(np.atleast_1d(distances), np.atleast_1d(neighbours)):
                verdict = None if self.lazy else checker.segment_free(q, self.nodes[int(j)],
                                                                      check_ends=False)
                extra[(int(j), node)] = (float(distance), verdict)
        direct = float(np.linalg.norm(q_goal - q_start))
        extra[(start_id, goal_id)] = (direct, None if self.lazy else checker.segment_free(
            q_start, q_goal, check_ends=False))
        for search in range(1, max_searches + 1):
            graph = self._graph(n + 2, extra)
            _, predecessors = dijkstra(graph, directed=False, indices=start_id,
                                       return_predecessors=True)
            if predecessors[goal_id] < 0:
                return run.result(None, search, n, 'start and goal are not connected in the '
                                  f'roadmap ({n} nodes, {self.n_components} components)')
            route = [goal_id]
            while route[-1] != start_id:
                route.append(int(predecessors[route[-1]]))
            route.reverse()
            if self._verify(route, points, extra):
                return run.result(points[route], search, n)
        return run.result(None, max_searches, n, f'no free roadmap path in {max_searches} '
                          'lazy searches')

    def _verify(self, route: list[int], points: np.ndarray,
                extra: dict[tuple[int, int], tuple[float, bool | None]]) -> bool:
        """Check the route's unchecked edges (lazy); False when one of them is blocked."""
        for a, b in zip(route, route[1:]):
            edge = (min(a, b), max(a, b))
            store = self.edges if edge in self.edges else extra
            length, verdict = store[edge]
            if verdict is None:
                verdict = self.checker.segment_free(points[a], points[b], check_ends=False)
                store[edge] = (length, verdict)
            if not verdict:
                return False
        return True


# --------------------------------------------------------------------------------------------
# Rapidly-exploring random trees
# --------------------------------------------------------------------------------------------

def default_step(checker: CollisionChecker) -> float:
    """A fifth of the joint-limit box's diagonal [rad]: OMPL's default range for RRTs."""
    return 0.2 * float(np.linalg.norm(checker.upper - checker.lower))


class _Tree:
    """Nodes in a preallocated array with parent indices; nearest by a linear scan."""

    def __init__(self, root: np.ndarray, capacity: int) -> None:
        self.nodes = np.empty((capacity + 1, root.size))
        self.parents = np.full(capacity + 1, -1, dtype=int)
        self.nodes[0] = root
        self.size = 1

    def nearest(self, q: np.ndarray) -> int:
        """Index of the node nearest to q (Euclidean)."""
        diff = self.nodes[:self.size] - q
        return int(np.argmin(np.einsum('ij,ij->i', diff, diff)))

    def add(self, q: np.ndarray, parent: int) -> int:
        """Append q as a child of ``parent``; its index."""
        if self.size == self.nodes.shape[0]:  # grow (only RRT-Connect's connect can get here)
            self.nodes = np.vstack([self.nodes, np.empty_like(self.nodes)])
            self.parents = np.concatenate([self.parents, np.full(self.parents.size, -1)])
        self.nodes[self.size] = q
        self.parents[self.size] = parent
        self.size += 1
        return self.size - 1

    def branch(self, index: int) -> np.ndarray:
        """The configurations from the root to node ``index``."""
        chain = [index]
        while self.parents[chain[-1]] >= 0:
            chain.append(int(self.parents[chain[-1]]))
        return self.nodes[chain[::-1]]


def _steer(q_from: np.ndarray, q_to: np.ndarray, step_size: float) -> tuple[np.ndarray, bool]:
    """The point ``step_size`` from q_from toward q_to (q_to itself if nearer); reached?"""
    delta = q_to - q_from
    distance = float(np.linalg.norm(delta))
    if distance <= step_size:
        return q_to.copy(), True
    return q_from + delta * (step_size / distance), False


def _tree_search_start(run: _Run, checker: CollisionChecker, start: ArrayLike, goal: ArrayLike,
                       step_size: float | None
                       ) -> tuple[np.ndarray, np.ndarray, float, PlanResult | None]:
    """What RRT and RRT-Connect do first: the endpoints checked, the step (default
    ``default_step``), and the result already when the straight segment is free (or an end
    is not)."""
    q_start = _vector(checker, 'start', start)
    q_goal = _vector(checker, 'goal', goal)
    step = default_step(checker) if step_size is None else float(step_size)
    problem = run.endpoints_message(q_start, q_goal)
    if problem:
        return q_start, q_goal, step, run.result(None, 0, 0, problem)
    if checker.segment_free(q_start, q_goal, check_ends=False):
        return q_start, q_goal, step, run.result(np.array([q_start, q_goal]), 0, 2)
    return q_start, q_goal, step, None


def rrt(checker: CollisionChecker, start: ArrayLike, goal: ArrayLike, rng: np.random.Generator,
        *, step_size: float | None = None, goal_bias: float = 0.05,
        goal_radius: float | None = None, max_iterations: int = 5000) -> PlanResult:
    """RRT (LaValle 1998; notes end of §4: "rapidly-exploring random trees"): grow one tree
    from start toward uniform samples (the goal with probability ``goal_bias``) in steps of at
    most ``step_size`` [rad] (default: a fifth of the joint box's diagonal, OMPL's default
    range); done when a new node sees the goal (a free segment) from no further than
    ``goal_radius`` [rad] (default: one step)."""
    run = _Run('rrt', checker)
    q_start, q_goal, step_size, done = _tree_search_start(run, checker, start, goal, step_size)
    if done is not None:
        return done
    reach = step_size if goal_radius is None else float(goal_radius)
    tree = _Tree(q_start, max_iterations + 1)
    for iteration in range(1, max_iterations + 1):
        target = q_goal if rng.random() < goal_bias else checker.sample(rng)
        near = tree.nearest(target)
        q_new, _ = _steer(tree.nodes[near], target, step_size)
        if not checker.segment_free(tree.nodes[near], q_new, check_ends=False) or \
                checker.in_collision(q_new):
            continue
        new = tree.add(q_new, near)
        if float(np.linalg.norm(q_goal - q_new)) <= reach and checker.segment_free(
                q_new, q_goal, check_ends=False):
            tree.add(q_goal, new)
            return run.result(tree.branch(tree.size - 1), iteration, tree.size)
    return run.result(None, max_iterations, tree.size,
                      f'goal not reached in {max_iterations} iterations')


_TRAPPED, _ADVANCED, _REACHED = 0, 1, 2


def _extend(checker: CollisionChecker, tree: _Tree, target: np.ndarray,
            step_size: float) -> tuple[int, int]:
    """One RRT-Connect EXTEND of ``tree`` toward ``target``: (status, new node index)."""
    near = tree.nearest(target)
    q_new, reached = _steer(tree.nodes[near], target, step_size)
    if checker.in_collision(q_new) or not checker.segment_free(tree.nodes[near], q_new,
                                                               check_ends=False):
        return _TRAPPED, -1
    index = tree.add(q_new, near)
    return (_REACHED if reached else _ADVANCED), index


def rrt_connect(checker: CollisionChecker, start: ArrayLike, goal: ArrayLike,
                rng: np.random.Generator, *, step_size: float | None = None,
                max_iterations: int = 5000) -> PlanResult:
    """RRT-Connect (Kuffner and LaValle 2000): a tree from each end; one EXTENDs toward a
    random sample, the other CONNECTs (extends until blocked) toward the new node; the trees
    swap roles each iteration. Done when CONNECT reaches the other tree. ``step_size`` [rad]
    as for ``rrt``."""
    run = _Run('rrt_connect', checker)
    q_start, q_goal, step_size, done = _tree_search_start(run, checker, start, goal, step_size)
    if done is not None:
        return done
    trees = [_Tree(q_start, max_iterations + 1), _Tree(q_goal, max_iterations + 1)]
    for iteration in range(1, max_iterations + 1):
        grow, other = trees[(iteration - 1) % 2], trees[iteration % 2]
        status, new = _extend(checker, grow, checker.sample(rng), step_size)
        if status != _TRAPPED:
            target = grow.nodes[new]
            status = _ADVANCED
            while status == _ADVANCED:
                status, reached = _extend(checker, other, target, step_size)
            if status == _REACHED:
                half_grow, half_other = grow.branch(new), other.branch(reached)
                if grow is trees[0]:
                    path = np.vstack([half_grow, half_other[::-1][1:]])
                else:
                    path = np.vstack([half_other, half_grow[::-1][1:]])
                return run.result(path, iteration, trees[0].size + trees[1].size)
    return run.result(None, max_iterations, trees[0].size + trees[1].size,
                      f'trees not connected in {max_iterations} iterations')


# --------------------------------------------------------------------------------------------
# Shortcutting
# --------------------------------------------------------------------------------------------

def _point_on(path: np.ndarray, cumulative: np.ndarray, s: float) -> tuple[int, np.ndarray]:
    """(segment index, point) at arc length s along the path."""
    segment = int(np.clip(np.searchsorted(cumulative, s, side='right') - 1, 0,
                          path.shape[0] - 2))
    length = cumulative[segment + 1] - cumulative[segment]
    fraction = 0.0 if length <= 0.0 else (s - cumulative[segment]) / length
    return segment, path[segment] + fraction * (path[segment + 1] - path[segment])


def _without_repeats(path: np.ndarray, tolerance: float = 1e-12) -> np.ndarray:
    """The path without consecutive duplicate waypoints."""
    keep = [0] + [i for i in range(1, path.shape[0])
                  if float(np.max(np.abs(path[i] - path[i - 1]))) > tolerance]
    return path[keep]


def shortcut_path(checker: CollisionChecker, path: ArrayLike, rng: np.random.Generator,
                  iterations: int = 100, resolution: float | None = None,
                  greedy: bool = True) -> np.ndarray:
    """Random shortcuts: pick two points uniformly by arc length on the path and replace the
    part between them by the straight segment when that is free; then (``greedy``) drop each
    waypoint whose neighbours see each other. By the triangle inequality no step lengthens
    the path, and every new segment is checked, so the result is as free as the input."""
    p = _without_repeats(np.asarray(path, dtype=float))

    def check(a: np.ndarray, b: np.ndarray) -> bool:
        return checker.segment_free(a, b, resolution)

    for _ in range(iterations):
        if p.shape[0] < 3:
            break
        cumulative = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(p, axis=0),
                                                                     axis=1))])
        s_a, s_b = np.sort(rng.uniform(0.0, cumulative[-1], size=2))
        i, q_a = _point_on(p, cumulative, float(s_a))
        j, q_b = _point_on(p, cumulative, float(s_b))
        if j <= i:
            continue  # on one segment: already straight
        if check(q_a, q_b):
            p = _without_repeats(np.vstack([p[:i + 1], q_a, q_b, p[j + 1:]]))
    if greedy:  # one pass: skip a waypoint when the last kept one sees the next one
        kept = [p[0]]
        for index in range(1, p.shape[0] - 1):
            if not check(kept[-1], p[index + 1]):
                kept.append(p[index])
        kept.append(p[-1])
        p = np.array(kept)
    return p
