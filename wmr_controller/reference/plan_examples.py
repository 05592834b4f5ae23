"""Test plans made here, no external planner: poses (n, 3) [x, y, yaw] of the axle point.

* ``World``: a 20 m x 20 m square with rectangular obstacles; exact clearance of points.
* ``GridPlanner``: an 8-connected grid (resolution 0.05 or 0.5 m) over the world, obstacles
  inflated by a radius; Dijkstra from the goal once (the potential a NavFn-like planner
  computes), then a plan from any start by steepest descent: straight and diagonal runs
  with 45 and 90 degree corners. Orientations are the identity (yaw 0) except the goal's.
* ``noisy_polyline``: a smooth route sampled every 1 cm with Gaussian noise (1 mm).
* ``zigzag``: a sampling planner's look: random vertices on either side of a route.
* ``smooth_spline``: a smooth curve sampled every 5 cm, yaw along the tangent.
* ``reverse_with_cusp``: forwards along an arc, then in reverse (yaw opposite to the motion)
  to a parking pose: a cusp.
* ``replan``: the plan a planner would send from the robot's position now (for re-planning
  at 1 Hz in closed-loop tests).
All randomness is seeded.
"""

from __future__ import annotations

import heapq
import math
from dataclasses import dataclass, field

import numpy as np

WORLD_SIZE = 20.0  # m
DEFAULT_OBSTACLES = (  # (x_min, y_min, x_max, y_max), m
    (4.0, 0.0, 5.0, 12.0),
    (9.0, 6.0, 10.0, 20.0),
    (13.0, 3.0, 17.0, 4.0),
    (14.0, 9.0, 15.0, 16.0),
)


@dataclass(frozen=True)
class World:
    """Rectangles (x_min, y_min, x_max, y_max) in a WORLD_SIZE square."""

    obstacles: tuple = DEFAULT_OBSTACLES
    size: float = WORLD_SIZE

    def clearance(self, points) -> np.ndarray:
        """Distance (m) from each point (n, 2) to the nearest obstacle or world edge
        (negative inside an obstacle: minus the depth)."""
        p = np.atleast_2d(np.asarray(points, dtype=float))
        x, y = p[:, 0], p[:, 1]
        best = np.minimum.reduce([x, y, self.size - x, self.size - y])
        for x0, y0, x1, y1 in self.obstacles:
            dx = np.maximum.reduce([x0 - x, np.zeros_like(x), x - x1])
            dy = np.maximum.reduce([y0 - y, np.zeros_like(y), y - y1])
            outside = np.hypot(dx, dy)
            inside = -np.minimum.reduce([x - x0, x1 - x, y - y0, y1 - y])
            best = np.minimum(best, np.where(outside > 0.0, outside, inside))
        return best


@dataclass
class GridPlanner:
    """8-connected grid planner of a World: potential from the goal, descent from a start."""

    world: World
    resolution: float
    goal: tuple
    inflation: float = 0.6  # m: cells closer than this to an obstacle are blocked
    goal_yaw: float = 0.0
    origin: tuple = (0.0, 0.0)  # m: the corner of cell (0, 0)
    cost: np.ndarray = field(init=False, repr=False)

    def __post_init__(self):
        n = int(round(self.world.size / self.resolution))
        c = (np.arange(n) + 0.5) * self.resolution
        X, Y = np.meshgrid(c + self.origin[0], c + self.origin[1], indexing="ij")
        free = self.world.clearance(np.column_stack([X.ravel(), Y.ravel()])) >= self.inflation
        self.n, self.free = n, free.reshape(n, n)
        self.cost = self._dijkstra(self.cell(self.goal))

    def cell(self, xy):
        i, j = (
            int(np.clip((v - o) // self.resolution, 0, self.n - 1))
            for v, o in zip(xy, self.origin, strict=True)
        )
        return i, j

    def center(self, ij):
        return tuple(o + (k + 0.5) * self.resolution for k, o in zip(ij, self.origin, strict=True))

    def _dijkstra(self, start):
        n, free = self.n, self.free
        cost = np.full(n * n, np.inf)
        if not free[start]:
            raise ValueError(f"goal {self.goal} is not in free space")
        flat_free = free.ravel().tolist()
        moves = [(di, dj, math.hypot(di, dj)) for di in (-1, 0, 1) for dj in (-1, 0, 1)]
        moves = [m for m in moves if m[2] > 0]
        dist = cost.tolist()
        s = start[0] * n + start[1]
        dist[s] = 0.0
        heap = [(0.0, s)]
        while heap:
            d, k = heapq.heappop(heap)
            if d > dist[k]:
                continue
            i, j = divmod(k, n)
            for di, dj, w in moves:
                a, b = i + di, j + dj
                if 0 <= a < n and 0 <= b < n:
                    m = a * n + b
                    if flat_free[m] and d + w < dist[m]:
                        # no corner cutting past a blocked cell
                        if di and dj and not (flat_free[a * n + j] and flat_free[i * n + b]):
                            continue
                        dist[m] = d + w
                        heapq.heappush(heap, (d + w, m))
        return np.array(dist).reshape(n, n)

    def plan(self, start, rng=None) -> np.ndarray:
        """Poses from ``start`` (x, y) (its exact position first) to the goal: cell centres
        by steepest descent of the potential; yaw 0 except the goal's. rng: break ties
        between neighbours of equal cost at random (another route of the same cost: an A*
        with another tie-breaking), else the first in a fixed order."""
        ij = self.cell(start)
        if not np.isfinite(self.cost[ij]):
            raise ValueError(f"start {start} cannot reach the goal")
        path = [ij]
        n = self.n
        while self.cost[ij] > 0.0:
            options = []
            for di in (-1, 0, 1):
                for dj in (-1, 0, 1):
                    a, b = ij[0] + di, ij[1] + dj
                    if (di or dj) and 0 <= a < n and 0 <= b < n:
                        if di and dj and not (self.free[a, ij[1]] and self.free[ij[0], b]):
                            continue
                        options.append((self.cost[a, b] + math.hypot(di, dj), (a, b)))
            best = min(c for c, _ in options)
            ties = [cell for c, cell in options if c < best + 1e-9]
            ij = ties[0] if rng is None or len(ties) == 1 else ties[int(rng.integers(len(ties)))]
            path.append(ij)
        pts = [tuple(start)] + [self.center(c) for c in path[1:-1]] + [tuple(self.goal)]
        poses = np.zeros((len(pts), 3))
        poses[:, :2] = pts
        poses[-1, 2] = self.goal_yaw
        return poses


def _with_tangent_yaw(xy, reverse=False):
    d = np.gradient(np.asarray(xy, dtype=float), axis=0)
    yaw = np.arctan2(d[:, 1], d[:, 0]) + (math.pi if reverse else 0.0)
    return np.column_stack([xy, yaw])


def _route(t):
    """A smooth route through the default world (x(t), y(t)), t in [0, 1]."""
    x = 2.0 + 5.0 * t + 1.2 * np.sin(2 * np.pi * t)
    y = 14.0 + 3.0 * np.sin(np.pi * t) - 2.0 * t
    return np.column_stack([x, y])


def rasterized(route, resolution, goal_yaw=0.5 * math.pi) -> np.ndarray:
    """Poses through the centres of the grid cells a polyline ``route`` (m, 2) crosses, 8-
    connected (a cell that only cuts a diagonal step's corner dropped), its own ends kept:
    a grid planner's path along oblique lines, stair steps of straight and diagonal moves.
    Yaws 0 but the last (``goal_yaw``)."""
    route = np.asarray(route, dtype=float)
    cells = []
    for a, b in zip(route[:-1], route[1:], strict=True):
        n = int(math.ceil(np.hypot(*(b - a)) / (resolution / 8))) + 1
        for p in a + np.linspace(0.0, 1.0, n)[:, None] * (b - a):
            c = tuple(np.floor(p / resolution).astype(int))
            if not cells or cells[-1] != c:
                cells.append(c)
    kept = [cells[0]]
    for k in range(1, len(cells) - 1):
        corner = abs(kept[-1][0] - cells[k + 1][0]) == 1 == abs(kept[-1][1] - cells[k + 1][1])
        if not corner:
            kept.append(cells[k])
    kept.append(cells[-1])
    xy = (np.array(kept, dtype=float) + 0.5) * resolution
    xy[0], xy[-1] = route[0], route[-1]
    poses = np.column_stack([xy, np.zeros(len(xy))])
    poses[-1, 2] = goal_yaw
    return poses


def noisy_polyline(noise=0.001, spacing=0.01, seed=1) -> np.ndarray:
    """The smooth route every ``spacing`` m with Gaussian noise (std ``noise`` m)."""
    t = np.linspace(0.0, 1.0, 4001)
    dense = _route(t)
    s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(dense, axis=0).T))])
    u = np.arange(0.0, s[-1], spacing)
    xy = np.column_stack([np.interp(u, s, dense[:, 0]), np.interp(u, s, dense[:, 1])])
    rng = np.random.default_rng(seed)
    xy[1:] += rng.normal(0.0, noise, size=(len(xy) - 1, 2))
    return _with_tangent_yaw(xy)


def zigzag(seed=2, length=6.0, step=(0.4, 1.2), jitter=0.35) -> np.ndarray:
    """Vertices every ``step`` m along a line from (2, 16.5) heading -0.3 rad, each pushed
    up to ``jitter`` m sideways at random: a sampling planner's polyline."""
    rng = np.random.default_rng(seed)
    s = [0.0]
    while s[-1] < length:
        s.append(s[-1] + rng.uniform(*step))
    s = np.array(s)
    s[-1] = length
    h = np.array([math.cos(-0.3), math.sin(-0.3)])
    n = np.array([-h[1], h[0]])
    off = rng.uniform(-jitter, jitter, len(s))
    off[0] = off[-1] = 0.0
    xy = np.array([2.0, 16.5]) + s[:, None] * h + off[:, None] * n
    poses = np.zeros((len(xy), 3))
    poses[:, :2] = xy
    seg = np.diff(xy, axis=0)
    poses[:-1, 2] = np.arctan2(seg[:, 1], seg[:, 0])
    poses[-1, 2] = poses[-2, 2]
    return poses


def smooth_spline(spacing=0.05) -> np.ndarray:
    """An S-curve (a planner's smoothed output) every ``spacing`` m, yaw along it."""
    t = np.linspace(0.0, 1.0, 2001)
    dense = np.column_stack([6.8 + 1.2 * np.sin(2 * np.pi * t), 1.5 + 12.0 * t])
    s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(dense, axis=0).T))])
    u = np.linspace(0.0, s[-1], int(s[-1] / spacing) + 1)
    xy = np.column_stack([np.interp(u, s, dense[:, 0]), np.interp(u, s, dense[:, 1])])
    return _with_tangent_yaw(xy)


def reverse_with_cusp(spacing=0.05, radius=1.8) -> np.ndarray:
    """Forwards on a quarter circle (left turn), then in reverse straight back-left to a
    parking pose: the reverse poses' yaw is opposite to their motion; a cusp between."""
    a = np.linspace(0.0, 0.5 * math.pi, int(0.5 * math.pi * radius / spacing) + 1)
    start = np.array([10.5, 1.0])
    fwd = start + radius * np.column_stack([np.sin(a), 1.0 - np.cos(a)])
    fwd_poses = np.column_stack([fwd, a])
    cusp = fwd[-1]
    back_dir = np.array([math.cos(-0.25 * math.pi), math.sin(-0.25 * math.pi)])  # motion
    u = np.linspace(0.0, 2.5, int(2.5 / spacing) + 1)[1:]
    back = cusp + u[:, None] * back_dir
    yaw_back = math.atan2(back_dir[1], back_dir[0]) + math.pi
    back_poses = np.column_stack([back, np.full(len(back), yaw_back)])
    return np.vstack([fwd_poses, back_poses])


def remaining_plan(poses, robot_xy, rng=None, noise=0.0, first=0, slack=None):
    """(plan, k): what a planner re-planning the same route from robot_xy would send: the
    robot's position, then the poses after segment k of the plan, the one nearest the robot
    (optionally re-noised). With ``slack`` (m), only segments from ``first`` on count, and
    of those within slack of the nearest, the first run of consecutive ones (the branch
    the robot reaches first where a route comes back near itself)."""
    xy = poses[:, :2]
    a0, ab = xy[first:-1], np.diff(xy[first:], axis=0)
    L2 = np.maximum((ab * ab).sum(1), 1e-300)
    t = np.clip(((robot_xy - a0) * ab).sum(1) / L2, 0.0, 1.0)
    d = np.hypot(*(a0 + t[:, None] * ab - robot_xy).T)
    if slack is None:
        k = int(np.argmin(d))
    else:
        near = d <= d.min() + slack
        run_start = int(np.argmax(near))
        run_end = run_start + (int(np.argmin(near[run_start:])) or len(near) - run_start)
        k = run_start + int(np.argmin(d[run_start:run_end]))
    k += first
    rest = poses[k + 1 :].copy()
    if noise and rng is not None and len(rest) > 1:
        rest[:-1, :2] += rng.normal(0.0, noise, size=(len(rest) - 1, 2))
    head = np.array([[robot_xy[0], robot_xy[1], poses[k, 2]]])
    return np.vstack([head, rest]), k


class RouteReplanner:
    """Re-plans of one route from the robot's position, as a planner keeping its route
    would send them: the robot's position, then the rest of the route (re-noised by
    ``noise`` m). The robot's progress along the route is kept: it is placed on the route
    from its last place on, on the first branch within ``slack`` m of its nearest point, so
    a route that comes back near itself (crosses itself) is not cut short. One per run."""

    def __init__(self, poses, noise=0.0, slack=0.2):
        self.poses, self.noise, self.slack = np.asarray(poses, dtype=float), float(noise), slack
        self.progress = 0

    def __call__(self, robot_xy, rng=None) -> np.ndarray:
        plan, self.progress = remaining_plan(
            self.poses,
            np.asarray(robot_xy, dtype=float),
            rng,
            self.noise,
            self.progress,
            self.slack,
        )
        return plan


CASE_NAMES = ("grid_50cm", "grid_5cm", "noisy_polyline", "zigzag", "smooth_spline", "reverse_cusp")
GRID_START, GRID_GOAL = (1.5, 1.5), (18.5, 18.5)


def grid_planner(resolution: float, world: World | None = None) -> GridPlanner:
    """The suite's grid planner: goal (18.5, 18.5), goal yaw pi / 2."""
    return GridPlanner(world or World(), resolution, goal=GRID_GOAL, goal_yaw=0.5 * math.pi)


def example_case(name: str):
    """(plan, replanner factory, world) of one case of the suite (see example_cases)."""
    world = World()
    if name.startswith("grid_") and name in CASE_NAMES:
        plan = grid_planner(int(name[5:-2]) / 100.0, world).plan(GRID_START)
        return plan, _factory(plan), world
    if name == "noisy_polyline":
        plan = noisy_polyline()
        return plan, _factory(plan, 0.001), world
    makers = {"zigzag": zigzag, "smooth_spline": smooth_spline, "reverse_cusp": reverse_with_cusp}
    if name not in makers:
        raise ValueError(
            f"unknown example plan {name!r} (expected one of: {', '.join(CASE_NAMES)})"
        )
    plan = makers[name]()
    return plan, _factory(plan), world


def example_cases(names=CASE_NAMES):
    """{name: (plan, replanner factory, world)} for the whole suite: ``factory()`` is a
    fresh RouteReplanner (call it with (robot_xy, rng) for each re-plan).

    Re-planning keeps each case's route: the robot's position, then the rest of the plan
    (re-noised for the noisy polyline). A grid planner re-run from the robot's own cell
    (``GridPlanner.plan``) can pick another route of equal cost through a neighbouring cell,
    a different plan, not a re-plan of the same one.
    """
    return {name: example_case(name) for name in names}


def _factory(plan, noise=0.0):
    return lambda: RouteReplanner(plan, noise)
