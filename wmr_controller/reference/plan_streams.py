"""Seeded plan streams: planners that give a different route to the same goal at each call, as
real planners re-run every second do (the re-planning tests, the bench and nav_client).

* ``RandomRoutePlanner``: the shortest route through a World (a visibility graph over the
  obstacles' corners pushed out by ``inflation``), from the robot's position at each call,
  its corners moved at random by up to ``jitter`` and extra vertices on its legs moved
  sideways by up to jitter / 5 (never nearer an obstacle than ``inflation``), sampled at a
  random spacing: a sampling planner's different route every second (an RRT*'s look).
* ``ShiftingGridPlanner``: the grid planner (plan_examples.GridPlanner) re-run from the robot
  at each call with its origin moved at random by up to ``shift`` cells (a costmap whose
  cells move under the route): its corners and stair steps shift; optionally ties between
  neighbours of equal cost broken at random (``ties``: another staircase of the same cost).

Both take a new World (``set_world``) from their next call on: ``ObstacleAppears`` puts an
obstacle on the current route, ahead of the robot, at a given call (t = 20 s at 1 Hz).
"""

from __future__ import annotations

import heapq
import math

import numpy as np

from wmr_controller.reference.plan_examples import GridPlanner, World

SAMPLE_STEP = 0.05  # m: clearance is checked along segments this often


def segment_clearance(world: World, a, b) -> float:
    """The smallest clearance of the points of segment a-b (sampled every SAMPLE_STEP)."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    n = max(2, int(math.ceil(float(np.hypot(*(b - a))) / SAMPLE_STEP)) + 1)
    return float(world.clearance(a + np.linspace(0.0, 1.0, n)[:, None] * (b - a)).min())


def with_yaws(xy, goal_yaw, identity=False) -> np.ndarray:
    """Poses (n, 3) of points: yaw along each chord (0 with identity), the goal's last."""
    poses = np.zeros((len(xy), 3))
    poses[:, :2] = xy
    if not identity and len(xy) > 1:
        chord = np.diff(xy, axis=0)
        poses[:-1, 2] = np.arctan2(chord[:, 1], chord[:, 0])
    poses[-1, 2] = goal_yaw
    return poses


class RandomRoutePlanner:
    """A different near-shortest route to ``goal`` at each call (see the module doc)."""

    def __init__(
        self,
        world: World,
        goal,
        inflation=0.6,
        jitter=0.1,
        spacing=(0.05, 0.15),
        goal_yaw=0.5 * math.pi,
        identity=False,
        seed=0,
    ):
        self.goal, self.inflation, self.jitter = np.asarray(goal, dtype=float), inflation, jitter
        self.spacing, self.goal_yaw, self.identity = spacing, goal_yaw, identity
        self.rng = np.random.default_rng(seed)
        self.set_world(world)

    def set_world(self, world: World) -> None:
        """Plan in ``world`` from the next call on (its visibility graph, once)."""
        self.world = world
        m = 1.02 * self.inflation
        corners = [
            (x, y)
            for x0, y0, x1, y1 in world.obstacles
            for x in (x0 - m, x1 + m)
            for y in (y0 - m, y1 + m)
        ]
        nodes = np.array([c for c in corners if world.clearance([c])[0] >= self.inflation])
        self.nodes = np.vstack([nodes.reshape(-1, 2), self.goal[None, :]])
        n = len(self.nodes)
        self.edges = [[] for _ in range(n)]
        for i in range(n):
            for j in range(i + 1, n):
                if self._free(self.nodes[i], self.nodes[j]):
                    w = float(np.hypot(*(self.nodes[i] - self.nodes[j])))
                    self.edges[i].append((j, w))
                    self.edges[j].append((i, w))

    def _free(self, a, b, inflation=None) -> bool:
        need = self.inflation if inflation is None else inflation
        return segment_clearance(self.world, a, b) >= need * (1.0 - 1e-9)

    def route(self, start) -> np.ndarray:
        """The shortest route (vertices (m, 2)) from start to the goal, without jitter (a
        start nearer an obstacle than inflation leaves it with the clearance it has)."""
        start = np.asarray(start, dtype=float)
        relaxed = min(self.inflation, float(self.world.clearance([start])[0]))
        n = len(self.nodes)
        first = [
            (j, float(np.hypot(*(self.nodes[j] - start))))
            for j in range(n)
            if self._free(start, self.nodes[j], relaxed)
        ]
        dist, back = np.full(n, math.inf), np.full(n, -2)
        heap = []
        for j, w in first:
            dist[j], back[j] = w, -1
            heapq.heappush(heap, (w, j))
        while heap:
            d, i = heapq.heappop(heap)
            if d > dist[i]:
                continue
            for j, w in self.edges[i]:
                if d + w < dist[j]:
                    dist[j], back[j] = d + w, i
                    heapq.heappush(heap, (d + w, j))
        goal = n - 1
        if not math.isfinite(dist[goal]):
            raise ValueError(f"no route from {start.tolist()} to the goal")
        path, k = [], goal
        while k >= 0:
            path.append(self.nodes[k])
            k = back[k]
        return np.vstack([start, *path[::-1]])

    def __call__(self, robot_xy, rng=None) -> np.ndarray:
        """The next route from robot_xy (rng: unused, the planner has its own seed)."""
        rng = self.rng
        verts = self.route(robot_xy)
        for i in range(1, len(verts) - 1):  # the corners, moved
            verts[i] = self._moved(verts, i, self.jitter, rng)
        pts = [verts[0]]
        for a, b in zip(verts[:-1], verts[1:], strict=True):  # extra vertices, sideways
            length = float(np.hypot(*(b - a)))
            count = int(length // 1.0)  # about one a metre, none within 0.25 m of the ends
            for u in (np.arange(count) + rng.uniform(0.25, 0.75, count)) / max(count, 1):
                p = a + u * (b - a)
                side = np.array([-(b - a)[1], (b - a)[0]]) / max(length, 1e-12)
                q = p + side * rng.uniform(-0.2, 0.2) * self.jitter
                if self._free(pts[-1], q) and self._free(q, b):
                    pts.append(q)
            pts.append(b)
        return with_yaws(self._sampled(np.array(pts), rng), self.goal_yaw, self.identity)

    def _moved(self, verts, i, jitter, rng):
        for scale in (1.0, 0.5, 0.25):
            r = jitter * scale * math.sqrt(rng.uniform())
            a = rng.uniform(0.0, 2.0 * math.pi)
            p = verts[i] + r * np.array([math.cos(a), math.sin(a)])
            if self._free(verts[i - 1], p) and self._free(p, verts[i + 1]):
                return p
        return verts[i]

    def _sampled(self, pts, rng) -> np.ndarray:
        step = rng.uniform(*self.spacing)
        out = [pts[0]]
        for a, b in zip(pts[:-1], pts[1:], strict=True):
            n = max(1, int(math.ceil(float(np.hypot(*(b - a))) / step)))
            out.extend(a + (b - a) * k / n for k in range(1, n + 1))
        return np.array(out)


class ShiftingGridPlanner:
    """The grid planner re-run from the robot at each call, its origin moved at random by
    up to ``shift`` cells (see the module doc)."""

    def __init__(
        self,
        world: World,
        resolution,
        goal,
        inflation=0.6,
        goal_yaw=0.5 * math.pi,
        shift=0.2,
        ties=False,
        seed=0,
    ):
        self.world, self.resolution, self.goal = world, resolution, tuple(goal)
        self.inflation, self.goal_yaw, self.shift, self.ties = inflation, goal_yaw, shift, ties
        self.rng = np.random.default_rng(seed)
        self._grids = {}

    def set_world(self, world: World) -> None:
        self.world, self._grids = world, {}

    def _grid(self, origin, inflation) -> GridPlanner:
        key = (origin, inflation)
        if key not in self._grids:  # the potential once per grid (a fixed one: once)
            self._grids = {
                key: GridPlanner(
                    self.world, self.resolution, self.goal, inflation, self.goal_yaw, origin
                )
            }
        return self._grids[key]

    def __call__(self, robot_xy, rng=None) -> np.ndarray:
        """The next route from robot_xy (rng: unused, the planner has its own seed)."""
        rng = self.rng
        for k in range(8):  # the robot's cell blocked (in the inflation): a smaller one
            origin = tuple(rng.uniform(-self.shift * self.resolution, 0.0, 2))
            inflation = self.inflation * (1.0 - 0.1 * k)
            try:
                grid = self._grid(origin, inflation)
                return grid.plan(tuple(robot_xy), rng if self.ties else None)
            except ValueError:
                continue
        raise ValueError(f"no grid route from {list(robot_xy)} to the goal")


class ObstacleAppears:
    """A stream (RandomRoutePlanner, ShiftingGridPlanner) whose world gets a square obstacle
    of ``size`` m on the route of its last plan, ``ahead`` m on from the robot, at call
    number ``at_call`` (1 Hz re-planning: t = at_call s); ``first``: the plan sent before
    the first call. ``box``: the obstacle (x_min, y_min, x_max, y_max) once it is there."""

    def __init__(self, planner, first, at_call=20, ahead=2.5, size=0.4):
        self.planner, self.last = planner, np.asarray(first, dtype=float)
        self.at_call, self.ahead, self.size = at_call, ahead, size
        self.calls, self.box = 0, None

    def __call__(self, robot_xy, rng=None) -> np.ndarray:
        self.calls += 1
        if self.calls == self.at_call:
            xy = self.last[:, :2]
            s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(xy, axis=0).T))])
            at = s[int(np.argmin(np.hypot(*(xy - np.asarray(robot_xy)).T)))] + self.ahead
            c = np.array([np.interp(at, s, xy[:, 0]), np.interp(at, s, xy[:, 1])])
            h = 0.5 * self.size
            self.box = (c[0] - h, c[1] - h, c[0] + h, c[1] + h)
            world = self.planner.world
            self.planner.set_world(World(world.obstacles + (self.box,), world.size))
        self.last = self.planner(robot_xy)
        return self.last
