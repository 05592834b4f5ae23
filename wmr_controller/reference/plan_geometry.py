"""Plans as geometry: validated poses, duplicates dropped, a drivable path within a corridor.

Pose convention: a plan's poses are the AXLE MIDPOINT A (Nav2's base_link of a diff-drive
robot), so its orientation is the robot's heading and the path is what the wheels' axle
follows; the CG reference is then [A + d h(theta), theta] (see planned.py).

Smoothing, within the corridor c (a hard bound on the distance from every point of the
driven path to the plan's polyline):

1. Douglas-Peucker simplification with tolerance eps = SIMPLIFY_SHARE c. Every plan point
   lies within eps of the simplified polyline and every point of it within eps of the plan's
   polyline (its chords span sub-polylines that stay in their eps band).
2. Each inner vertex of turn phi gets a fillet of length l: curvature
       kappa(s) = phi (1 - cos(2 pi s / l)) / l,      0 <= s <= l
   (zero with zero slope at both ends, so curvature and its rate are continuous: the yaw
   acceleration demanded has no step). The heading is theta0 + phi g(s / l),
   g(x) = x - sin(2 pi x) / (2 pi). The fillet starts and ends D(phi) l from the vertex on
   the two legs and comes delta(phi) l from them at most (both from the unit fillet); l is
   the largest with delta l <= FILLET_SHARE c and D l <= the share of the legs it may use.
   So the path stays within (SIMPLIFY_SHARE + FILLET_SHARE) c of the plan's polyline.

The result is a ``CurvePath``: lines and fillets, parameterized by exact arc length s, with
analytic heading, curvature and curvature rate; positions by Gauss-Legendre quadrature of
the heading (exact to rounding for these smooth integrands).
"""

from __future__ import annotations

import math

import numpy as np

from wmr_controller.common.errors import ConfigError

MAX_COORDINATE = 1e6  # m: plan coordinates beyond this are refused (numbers, not places)
SIMPLIFY_SHARE = 0.45  # of the corridor, for the simplification
FILLET_SHARE = 0.45  # of the corridor, for the fillets (the rest is left for tracking)
_GL_NODES, _GL_WEIGHTS = np.polynomial.legendre.leggauss(20)
GL_X = 0.5 * (_GL_NODES + 1.0)  # nodes on [0, 1]
GL_W = 0.5 * _GL_WEIGHTS  # weights summing to 1


class PlanRefusedError(ConfigError):
    """A plan that cannot be driven; the message is the reason, in one line."""


def wrap(angle):
    """Angle(s) into (-pi, pi]."""
    return np.pi - np.mod(np.pi - np.asarray(angle, dtype=float), 2.0 * np.pi)


def plan_poses(poses) -> np.ndarray:
    """(n, 3) float array [x, y, yaw] of a plan, or PlanRefusedError naming the bad pose."""
    try:
        a = np.asarray(poses, dtype=float)
    except (TypeError, ValueError):
        raise PlanRefusedError("poses: expected numbers [x, y, yaw]") from None
    if a.ndim != 2 or a.shape[1] != 3:
        raise PlanRefusedError(f"poses: expected shape (n, 3) [x, y, yaw], got {a.shape}")
    if len(a) == 0:
        raise PlanRefusedError("poses: empty plan")
    bad = ~np.all(np.isfinite(a), axis=1) | np.any(np.abs(a[:, :2]) > MAX_COORDINATE, axis=1)
    if np.any(bad):
        i = int(np.flatnonzero(bad)[0])
        raise PlanRefusedError(
            f"poses[{i}]: {a[i].tolist()} not finite or beyond {MAX_COORDINATE:g} m in magnitude"
        )
    return a


def drop_near_duplicates(poses: np.ndarray, min_spacing: float) -> np.ndarray:
    """Indices of the poses kept: each at least min_spacing from the previous kept one.

    The last pose is always kept (it is the goal): the kept pose before it is dropped
    instead when the two are too close.
    """
    xy = poses[:, :2]
    step = np.hypot(*np.diff(xy, axis=0).T)
    distinct = np.concatenate([[True], step > 0.0])  # exact duplicates: vectorized
    idx = np.flatnonzero(distinct)
    if min_spacing > 0.0 and len(idx) > 1:
        idx = idx[_greedy_spacing(xy[idx], min_spacing)]
    last = len(poses) - 1
    if idx[-1] != last:
        if len(idx) > 1 and np.hypot(*(xy[last] - xy[idx[-1]])) < min_spacing:
            idx = idx[:-1]
        idx = np.append(idx, last)
    if len(idx) > 1 and np.hypot(*(xy[idx[-1]] - xy[idx[-2]])) < min_spacing:
        idx = np.delete(idx, -2)
    return idx


def _greedy_spacing(pts, min_spacing) -> np.ndarray:
    """Indices kept walking the points: each at least min_spacing from the last kept one.
    A step of min_spacing or more from a kept point keeps the next point, so only the runs
    after short steps are walked one by one (in Python); the rest is vectorized."""
    step = np.hypot(*np.diff(pts, axis=0).T)
    short = np.flatnonzero(step < min_spacing)  # point i + 1 is within min_spacing of i
    if len(short) == 0:
        return np.arange(len(pts))
    keep = np.ones(len(pts), dtype=bool)
    n, i = len(pts), 0
    while True:
        k = int(np.searchsorted(short, i))  # the next short step from a kept point i' >= i
        if k == len(short):
            break
        i = int(short[k])  # kept (everything from the last walk to here was kept)
        lx, ly = pts[i]
        j = i + 1
        while j < n and math.hypot(pts[j, 0] - lx, pts[j, 1] - ly) < min_spacing:
            keep[j] = False
            j += 1
        if j >= n:
            break
        i = j  # kept
    return np.flatnonzero(keep)


def simplify(points: np.ndarray, tolerance, fixed=(), reach=None, chords=None, near=None):
    """Douglas-Peucker: (indices of the vertices kept (first and last always, and those of
    ``fixed``), a bound on the distance of the simplified polyline from the points' one).
    A chord replaces the points it spans when they all lie within tolerance of it, or, with
    ``reach``, within reach of it while the chord itself stays within ``near`` (default
    tolerance) of their polyline (a grid's stair steps along a slope: each step farther
    from the chord than tolerance, the chord near the steps); then the bound is near.
    chords: a dict that gets each chord (i, j) kept and its own bound."""
    n = len(points)
    near = tolerance if near is None else near
    if n <= 2 or tolerance <= 0.0:
        return np.arange(n), 0.0
    deviation = 0.0
    keep = np.zeros(n, dtype=bool)
    keep[0] = keep[-1] = True
    bounds = sorted({0, n - 1, *(int(i) for i in fixed if 0 < i < n - 1)})
    keep[bounds] = True
    stack = list(zip(bounds[:-1], bounds[1:], strict=True))
    while stack:
        i, j = stack.pop()
        if j - i < 2:
            continue
        a, b = points[i], points[j]
        mid = points[i + 1 : j]
        ab = b - a
        L2 = float(ab @ ab)
        if L2 > 0.0:
            t = np.clip(((mid - a) @ ab) / L2, 0.0, 1.0)
            dist = np.hypot(*(mid - a - t[:, None] * ab).T)
        else:
            dist = np.hypot(*(mid - a).T)
        k = int(np.argmax(dist))
        if dist[k] <= tolerance:
            deviation = max(deviation, float(dist[k]))
            if chords is not None:
                chords[i, j] = float(dist[k])
        elif reach is not None and dist[k] <= reach and _chord_near(points, i, j, near):
            deviation = max(deviation, float(near))
            if chords is not None:
                chords[i, j] = float(near)
        else:
            m = i + 1 + k
            keep[m] = True
            stack.append((i, m))
            stack.append((m, j))
    return np.flatnonzero(keep), deviation


def _chord_near(points, i, j, tolerance) -> bool:
    """Whether the chord points[i] -> points[j] stays within tolerance of the polyline
    points[i..j] (``_chord_gap``, sampled tolerance / 8 apart)."""
    gap = _chord_gap(points[i], points[j], points[i : j + 1], tolerance, tolerance / 8.0)
    return gap <= tolerance


def _chord_deviation(points, i, j):
    """Largest distance of points[i+1:j] from the segment points[i] -> points[j]."""
    if j - i < 2:
        return 0.0
    a, b, mid = points[i], points[j], points[i + 1 : j]
    ab = b - a
    L2 = float(ab @ ab)
    t = np.clip(((mid - a) @ ab) / L2, 0.0, 1.0) if L2 > 0.0 else np.zeros(len(mid))
    return float(np.hypot(*(mid - a - t[:, None] * ab).T).max())


def merge_short_legs(points, keep, min_length, tolerance, fixed=()):
    """Drop kept inner vertices that leave a leg shorter than min_length, where the chord
    replacing them stays within tolerance of the points it covers (never those of
    ``fixed``). (kept indices, the largest deviation of a point from its chord)."""
    keep = list(keep)
    fixed = set(int(i) for i in fixed)
    k = 1
    while k < len(keep) - 1:
        prev, cur, nxt = keep[k - 1], keep[k], keep[k + 1]
        if cur in fixed:
            k += 1
            continue
        short = min(np.hypot(*(points[cur] - points[prev])), np.hypot(*(points[nxt] - points[cur])))
        if short < min_length and _chord_deviation(points, prev, nxt) <= tolerance:
            del keep[k]
            k = max(1, k - 1)
        else:
            k += 1
    keep = np.array(keep)
    deviation = max(
        (_chord_deviation(points, a, b) for a, b in zip(keep[:-1], keep[1:], strict=True)),
        default=0.0,
    )
    return keep, deviation


def consolidate_corners(points, keep, short, radius, rooms, fixed=()):
    """(kept indices, vertices (m, 2), fillet budget per inner vertex (m - 2,)): each run of
    legs shorter than ``short`` between two longer ones (a grid path's stair steps at a
    corner) replaced by one corner where the lines of those two legs meet (kept as the
    index of the run's first vertex), if its fillet (``_corner_room``) keeps the path within
    ``radius`` of the polyline ``points``; other vertices, and runs with a vertex of
    ``fixed``, keep their budget of ``rooms`` (one per inner vertex of points[keep])."""
    fixed = set(int(k) for k in fixed)
    keep = np.asarray(keep)
    verts = points[keep]
    rooms = np.array(rooms, dtype=float)
    i = 1
    while i < len(verts) - 1:
        lengths = np.hypot(*np.diff(verts, axis=0).T)
        if lengths[i - 1] < short or lengths[i] >= short:
            i += 1
            continue
        j = i  # legs i .. j - 1 short, j long: vertices i .. j are replaced
        while j < len(lengths) and lengths[j] < short:
            j += 1
        if j >= len(lengths):
            break
        if fixed & set(int(k) for k in keep[i - 1 : j + 2]):
            i = j + 1
            continue
        a, b, c, d = verts[i - 1], verts[i], verts[j], verts[j + 1]
        x = _meet(a, b, c, d, 2.0 * float(np.hypot(*(c - b))) + short)
        ends = (i - 1 == 0, j + 1 == len(verts) - 1)  # the polyline's own end legs: all of them
        fit = (
            None
            if x is None
            else _corner_room(points, keep[i - 1], keep[j + 1], a, x, d, radius, ends)
        )
        if fit is None:
            i = j + 1
            continue
        verts = np.vstack([verts[:i], x[None, :], verts[j + 1 :]])
        keep = np.concatenate([keep[:i], [keep[i]], keep[j + 1 :]])
        rooms = np.concatenate([rooms[: i - 1], [fit], rooms[j:]])
        i += 1
    return keep, verts, rooms


def fitted_chain(points, radius, fixed=(), max_vertices=None):
    """(kept indices, vertices (m, 2), fillet budget per inner vertex, the chords' largest
    distance from the polyline) of the lines fitted to the polyline ``points``, or None:
    a grid path's stair steps along a slope swing about their line, so no chord between
    their vertices stays near them, while the line does. The points are split by
    Douglas-Peucker at a reach of FIT_REACHES radius in turn (the route's own corners: the
    steps stay within it of their chord; at ``fixed`` points too), each piece gets its
    least-squares line (through the end or ``fixed`` point it starts or ends at), and
    consecutive lines meet at the new vertices; the widest reach whose chain passes is used
    (None at once when it would have more than ``max_vertices``).
    None unless every chord stays within ``radius`` of the polyline and every vertex gets
    a fillet that does (``_corner_room``): the path's bound is radius, as the chords'."""
    n = len(points)
    fixed = sorted(set(int(k) for k in fixed if 0 <= k < n) | {0, n - 1})
    for reach in FIT_REACHES:
        cut = [int(k) for k in simplify(points, reach * radius, fixed)[0]]
        if max_vertices is not None and len(cut) > max_vertices:
            return None  # a narrower reach splits more
        out = _fit_at(points, radius, fixed, cut)
        if out is not None:
            return out
    return None


def _fit_at(points, radius, fixed, cut):
    """fitted_chain's lines of the pieces between the indices ``cut``, or None. A piece
    from a fixed point onto free ones (a join's entry onto the plan) gets its free line,
    met by the line of the fixed chord before it: the entry slides along that chord."""
    n = len(cut) - 1
    pinned = set(fixed)
    slid, free = {}, {}  # k: where the fixed chord before piece k meets piece k's free line
    for k in range(1, n):
        if cut[k - 1] in pinned and cut[k] in pinned and cut[k + 1] not in pinned:
            a, b = points[cut[k - 1]], points[cut[k]]
            line = _fitted_line(points[cut[k] : cut[k + 1] + 1])
            x = _cross(a, (b - a) / np.hypot(*(b - a)), *line)
            if x is not None and np.hypot(*(x - b)) <= 0.5 * np.hypot(*(points[cut[k + 1]] - b)):
                slid[k], free[k] = x, line  # else parallel, or too far along: the entry stays
    lines = []
    for k, (p, q) in enumerate(zip(cut[:-1], cut[1:], strict=True)):
        if k in free:
            lines.append(free[k])
        else:
            through = points[p] if p in pinned else points[q] if q in pinned else None
            lines.append(_fitted_line(points[p : q + 1], through))
    verts = [points[cut[0]]]
    for k in range(1, n):
        if k in slid:
            x = slid[k]
        elif cut[k] in pinned:
            x = points[cut[k]]
        else:
            x = _cross(*lines[k - 1], *lines[k])
        if x is None:
            return None
        verts.append(x)
    verts.append(points[cut[-1]])
    verts = np.array(verts)
    if np.any(np.hypot(*np.diff(verts, axis=0).T) <= 1e-9):
        return None
    gap = max(  # from the polyline of the piece and its neighbours (a slid entry's)
        _chord_gap(
            verts[k], verts[k + 1], points[cut[max(k - 1, 0)] : cut[min(k + 2, n)] + 1], radius
        )
        for k in range(n)
    )
    if gap > radius:
        return None
    rooms = []
    last = len(verts) - 1
    for k in range(1, last):
        ends = (k - 1 == 0, k + 1 == last)
        room = _corner_room(
            points, cut[k - 1], cut[k + 1], verts[k - 1], verts[k], verts[k + 1], radius, ends, True
        )
        if room is None:
            return None
        rooms.append(room)
    return np.array(cut), verts, np.array(rooms), gap


FIT_REACHES = (2.0, 1.5, 1.0)  # of the radius, widest first: a piece's points from its chord


def _fitted_line(pts, through=None):
    """(a point, unit direction) of the total least-squares line of pts (k, 2), or of the
    line through ``through`` nearest them in that sense."""
    origin = pts.mean(axis=0) if through is None else np.asarray(through, dtype=float)
    _, _, vt = np.linalg.svd(pts - origin, full_matrices=False)
    return origin, vt[0]


def _cross(p, u, q, w):
    """Where the lines p + s u and q + t w meet, or None if nearly parallel."""
    det = u[0] * w[1] - u[1] * w[0]
    if abs(det) < 1e-3:
        return None
    d = q - p
    return p + (d[0] * w[1] - d[1] * w[0]) / det * u


def _chord_gap(a, b, polyline, limit, step=2e-3) -> float:
    """Largest distance from the chord a-b to the polyline: sampled ``step`` apart, plus
    half of it (the distance is 1-Lipschitz along the chord); exact up to ``limit``, a
    value above it when it is farther (each stretch of the chord against the segments
    near it)."""
    n = max(2, int(math.ceil(float(np.hypot(*(b - a))) / step)) + 1)
    chord = a + np.linspace(0.0, 1.0, n)[:, None] * (b - a)
    worst = 0.0
    for i in range(0, n, 256):
        part = chord[i : i + 256]
        near = _near_segments(polyline, part, limit)
        if near is None:
            return math.inf
        worst = max(worst, float(polyline_distance(part, near).max()) + 0.5 * step)
        if worst > limit:
            break
    return worst


def _meet(a, b, c, d, reach):
    """Where the line a-b, past b, meets the line c-d, before c (within reach of each), or
    None."""
    u, w = b - a, d - c
    u, w = u / np.hypot(*u), w / np.hypot(*w)
    den = u[0] * w[1] - u[1] * w[0]
    if abs(den) < 1e-9:
        return None
    r = c - b
    t = (r[0] * w[1] - r[1] * w[0]) / den  # b + t u = c - s w
    s = -(r[0] * u[1] - r[1] * u[0]) / den
    if not (0.0 <= t <= reach and 0.0 <= s <= reach):
        return None
    return b + t * u


def _corner_room(points, first, last, a, x, d, radius, ends=(False, False), arcs_only=False):
    """The largest of 4, 2, 1, 1/2, 1/4 radius for which the fillet at x (legs from the
    middles of a-x and x-d, or from a and d where those are the polyline's ends; a fillet
    wider than its corner's distance from the steps cuts inside, back towards them) stays
    within radius of the polyline points[first..last], or None. arcs_only: the fillet's
    arcs alone are checked (the caller checks the legs), against the segments near them."""
    span = points[first : last + 1]
    ends = np.vstack([a if ends[0] else 0.5 * (a + x), x, d if ends[1] else 0.5 * (x + d)])
    for room in radius * np.array([4.0, 2.0, 1.0, 0.5, 0.25]):  # the fillet cuts inside
        try:
            local = CurvePath.from_polyline(ends, room)
        except PlanRefusedError:
            return None
        # samples radius / 32 apart: the distance (1-Lipschitz) is within radius / 64 of it
        s = np.linspace(0.0, local.length, int(math.ceil(32.0 * local.length / radius)) + 2)
        if arcs_only:
            arc = local.phi[local.pieces_at(s)] != 0.0
            s = s[arc] if arc.any() else s[:1]
        p = local.evaluate(s)[0]
        near = _near_segments(span, p, radius) if arcs_only else span
        if near is not None and polyline_distance(p, near).max() <= radius * (1.0 - 1.0 / 64):
            return room
    return None


def _near_segments(polyline, samples, radius):
    """The shortest run of the polyline holding every segment that comes within radius of
    the samples' bounding box (the only ones that can be within radius of a sample), or
    None when none does."""
    lo, hi = samples.min(axis=0) - radius, samples.max(axis=0) + radius
    seg_lo = np.minimum(polyline[:-1], polyline[1:])
    seg_hi = np.maximum(polyline[:-1], polyline[1:])
    hit = np.flatnonzero(np.all((seg_lo <= hi) & (seg_hi >= lo), axis=1))
    if len(hit) == 0:
        return None
    return polyline[hit[0] : hit[-1] + 2]


def unit_fillet(phi):
    """(D, delta, end) of the unit-length fillet turning phi (array): distance from its ends
    to the vertex, its largest distance from the two legs, and its end point (n, 2)."""
    phi = np.atleast_1d(np.asarray(phi, dtype=float))
    a = np.abs(phi)
    x = GL_X[None, :]
    th = a[:, None] * (x - np.sin(2 * np.pi * x) / (2 * np.pi))
    ex, ey = np.cos(th) @ GL_W, np.sin(th) @ GL_W
    small = a < 1e-6
    D = np.where(small, 0.5, ey / np.where(small, 1.0, np.sin(a)))
    xh = 0.5 * x  # the midpoint, closest to the vertex (see the module doc)
    thh = a[:, None] * (xh - np.sin(2 * np.pi * xh) / (2 * np.pi))
    delta = 0.5 * (np.sin(thh) @ GL_W)
    return D, delta, np.stack([ex, np.sign(phi) * ey], 1)


class CurvePath:
    """Lines and fillets by arc length s in [0, length]; beyond the ends, the end tangents.

    Pieces (arrays, one entry each): start s0, length, start point p0 (n, 2), start heading
    th0 (the path's tangent angle, continuous), turn phi (0 for a line).
    """

    def __init__(self, s0, length, p0, th0, phi):
        self.s0 = np.asarray(s0, dtype=float)
        self.piece_length = np.asarray(length, dtype=float)
        self.p0 = np.asarray(p0, dtype=float).reshape(-1, 2)
        self.th0 = np.asarray(th0, dtype=float)
        self.phi = np.asarray(phi, dtype=float)
        self.length = float(self.s0[-1] + self.piece_length[-1])
        end = self.evaluate(np.array([self.length]), extrapolate=False)
        self.start_point, self.start_heading = self.p0[0].copy(), float(self.th0[0])
        self.end_point, self.end_heading = end[0][0], float(end[1][0])

    @classmethod
    def from_polyline(cls, vertices, fillet_budget: float, leg_share=0.5) -> CurvePath:
        """Fillets at the inner vertices of ``vertices`` (m, 2), each deviating at most
        fillet_budget (a number, or one per inner vertex) from the legs and using at most
        leg_share of an inner leg (all of the first and last legs' remaining length)."""
        v = np.asarray(vertices, dtype=float)
        seg = np.diff(v, axis=0)
        L = np.hypot(*seg.T)
        if np.any(L <= 0.0):
            raise PlanRefusedError("path: two consecutive vertices coincide")
        heading = np.arctan2(seg[:, 1], seg[:, 0])
        turn = wrap(np.diff(heading))
        m = len(v)
        if m == 2:
            return cls([0.0], [L[0]], v[:1], [heading[0]], [0.0])
        D, delta, _ = unit_fillet(turn)
        share = np.full(len(L), leg_share)
        share[0] = share[-1] = 1.0  # the end legs serve one fillet each
        avail = np.minimum(L[:-1] * share[:-1], L[1:] * share[1:])
        by_corridor = fillet_budget / np.maximum(delta, 1e-300)
        ell = np.where(np.abs(turn) < 1e-12, 0.0, np.minimum(avail / D, by_corridor))
        Dl = D * ell
        # build pieces
        s0, lens, p0, th0, phi = [], [], [], [], []
        s = 0.0
        cur = v[0]
        cur_th = heading[0]
        for i in range(m - 1):
            # line from cur to the entry of the fillet at vertex i+1 (or to the end)
            if i < m - 2:
                entry = v[i + 1] - Dl[i] * np.array([math.cos(heading[i]), math.sin(heading[i])])
            else:
                entry = v[-1]
            line_len = float(np.hypot(*(entry - cur)))
            if line_len > 1e-12:
                s0.append(s)
                lens.append(line_len)
                p0.append(cur)
                th0.append(cur_th)
                phi.append(0.0)
                s += line_len
            if i < m - 2 and ell[i] > 0.0:
                s0.append(s)
                lens.append(float(ell[i]))
                p0.append(entry)
                th0.append(cur_th)
                phi.append(float(turn[i]))
                s += float(ell[i])
                cur = v[i + 1] + Dl[i] * np.array(
                    [math.cos(heading[i + 1]), math.sin(heading[i + 1])]
                )
            else:
                cur = entry
            if i < m - 2:
                cur_th = cur_th + float(turn[i])
        return cls(s0, lens, np.array(p0), th0, phi)

    def prefixed(self, other: CurvePath, first: int, last: int) -> CurvePath:
        """Pieces first..last - 1 of ``other`` (from their own start), then this path, which
        starts where piece ``last`` of other starts, along it (its headings are shifted by
        the multiple of 2 pi that makes them continue other's)."""
        if last <= first:
            return self
        lead = float(other.s0[last] - other.s0[first])
        turn = 2.0 * np.pi * np.round((other.th0[last] - self.th0[0]) / (2.0 * np.pi))
        return CurvePath(
            np.concatenate([other.s0[first:last] - other.s0[first], self.s0 + lead]),
            np.concatenate([other.piece_length[first:last], self.piece_length]),
            np.concatenate([other.p0[first:last], self.p0]),
            np.concatenate([other.th0[first:last], self.th0 + turn]),
            np.concatenate([other.phi[first:last], self.phi]),
        )

    @classmethod
    def line(cls, start, end) -> CurvePath:
        d = np.asarray(end, dtype=float) - np.asarray(start, dtype=float)
        return cls([0.0], [math.hypot(*d)], [start], [math.atan2(d[1], d[0])], [0.0])

    def pieces_at(self, s):
        return np.clip(np.searchsorted(self.s0, s, side="right") - 1, 0, len(self.s0) - 1)

    def evaluate(self, s, extrapolate=True, positions=True):
        """(p (n, 2), theta, kappa, kappa_rate) at arc lengths s (n,): the tangent angle theta
        (continuous along the path), curvature 1/m and its rate d kappa / ds 1/m^2. Positions
        are exact on lines, by quadrature in fillets; positions=False: p is None (faster)."""
        s = np.asarray(s, dtype=float)
        k = self.pieces_at(s)
        sig = s - self.s0[k]
        ell = self.piece_length[k]
        ph = self.phi[k]
        th0 = self.th0[k]
        beyond = sig > ell
        before = sig < 0.0
        sig_in = np.clip(sig, 0.0, ell)
        safe = np.where(ell > 0.0, ell, 1.0)
        x = sig_in / safe
        th = th0 + ph * (x - np.sin(2 * np.pi * x) / (2 * np.pi))
        kap = ph * (1.0 - np.cos(2 * np.pi * x)) / safe
        kr = 2 * np.pi * ph * np.sin(2 * np.pi * x) / safe**2
        p = None
        if positions:
            p = self.p0[k] + sig_in[:, None] * np.stack([np.cos(th0), np.sin(th0)], 1)
            fil = np.flatnonzero(ph != 0.0)  # in fillets: the heading's integral
            if len(fil):
                xs = x[fil, None] * GL_X[None, :]
                ths = th0[fil, None] + ph[fil, None] * (xs - np.sin(2 * np.pi * xs) / (2 * np.pi))
                chord = np.stack([np.cos(ths) @ GL_W, np.sin(ths) @ GL_W], 1)
                p[fil] = self.p0[k[fil]] + sig_in[fil, None] * chord
        if extrapolate:  # straight on along the end tangents (only lines reach the ends)
            out = beyond | before
            if positions:
                extra = np.where(beyond, sig - ell, np.where(before, sig, 0.0))
                p = p + extra[:, None] * np.stack([np.cos(th), np.sin(th)], 1)
            kap = np.where(out, 0.0, kap)
            kr = np.where(out, 0.0, kr)
        return p, th, kap, kr

    def curvature_second(self, s) -> np.ndarray:
        """d^2 kappa / ds^2 (1/m^3) at arc lengths s (n,) (zero on lines, beyond the ends)."""
        s = np.asarray(s, dtype=float)
        k = self.pieces_at(s)
        sig, ell, ph = s - self.s0[k], self.piece_length[k], self.phi[k]
        safe = np.where(ell > 0.0, ell, 1.0)
        inside = (sig >= 0.0) & (sig <= ell)
        return np.where(
            inside, (2 * np.pi) ** 2 * ph * np.cos(2 * np.pi * sig / safe) / safe**3, 0.0
        )

    def sample_parameters(self, spacing: float, per_fillet: int = 16) -> np.ndarray:
        """Arc lengths every ``spacing`` plus per_fillet points in each fillet, sorted."""
        n = max(3, int(math.ceil(self.length / spacing)) + 1)  # >= 3: see TimeLaw
        grid = [np.linspace(0.0, self.length, n)]
        fil = self.phi != 0.0
        if np.any(fil):
            x = np.arange(1, per_fillet) / per_fillet
            grid.append((self.s0[fil, None] + self.piece_length[fil, None] * x).ravel())
        return np.unique(np.concatenate(grid))

    def nearest(self, point, spacing=0.01):
        """(s, distance) of the point of the path nearest ``point``."""
        s = self.sample_parameters(spacing, 8)
        p, _, _, _ = self.evaluate(s, extrapolate=False)
        d = np.hypot(*(p - point).T)
        k = int(np.argmin(d))
        best_s = float(s[k])
        for _ in range(4):  # Newton on the tangential component
            pk, th, kap, _ = self.evaluate(np.array([best_s]), extrapolate=False)
            t = np.array([math.cos(th[0]), math.sin(th[0])])
            r = point - pk[0]
            g = float(r @ t)
            h = 1.0 - kap[0] * float(r @ np.array([-t[1], t[0]]))
            best_s = float(np.clip(best_s + g / (h if h > 0.1 else 1.0), 0.0, self.length))
        pk = self.evaluate(np.array([best_s]), extrapolate=False)[0][0]
        dist = float(np.hypot(*(pk - point)))
        if dist > d[k]:
            return float(s[k]), float(d[k])
        return best_s, dist


def polyline_distance(points, polyline, chunk=2048) -> np.ndarray:
    """Distance from each point (n, 2) to the polyline (m, 2), exact (all segments)."""
    points = np.asarray(points, dtype=float)
    a = np.asarray(polyline, dtype=float)
    if len(a) == 1:
        return np.hypot(*(points - a[0]).T)
    a0, ab = a[:-1], np.diff(a, axis=0)
    L2 = np.maximum((ab * ab).sum(1), 1e-300)
    out = np.empty(len(points))
    step = max(1, chunk * 256 // max(1, len(a0)))
    for i in range(0, len(points), step):
        p = points[i : i + step, None, :]
        t = np.clip(((p - a0) * ab).sum(-1) / L2, 0.0, 1.0)
        d = p - a0 - t[..., None] * ab
        out[i : i + step] = np.sqrt((d * d).sum(-1).min(1))
    return out


def densify(polyline, spacing) -> np.ndarray:
    """Points along the polyline (m, 2) at most ``spacing`` apart, its vertices included."""
    a = np.asarray(polyline, dtype=float)
    if len(a) < 2:
        return a.copy()
    seg = np.diff(a, axis=0)
    count = np.maximum(1, np.ceil(np.hypot(*seg.T) / spacing).astype(np.int64))
    owner = np.repeat(np.arange(len(seg)), count)
    start = np.concatenate([[0], np.cumsum(count)[:-1]])
    frac = (np.arange(owner.size) - np.repeat(start, count)) / np.repeat(count, count)
    return np.vstack([a[owner] + frac[:, None] * seg[owner], a[-1:]])


def within_distance(points, polyline, radius, resolution=0.1) -> np.ndarray:
    """Whether each point (n, 2) is within ``radius`` of the polyline (m, 2): True only
    when it is (the test is against points of the polyline ``resolution`` radius apart, so
    a point farther than (1 - resolution / 2) radius may be reported False). A hash of
    cells of size radius: time linear in n + m, for plans of 10^5 poses and more."""
    points = np.atleast_2d(np.asarray(points, dtype=float))
    dense = densify(polyline, resolution * radius)
    both = np.vstack([dense, points])
    lo_xy = both.min(0)
    extent = float((both.max(0) - lo_xy).max())
    h = max(float(radius), extent / 2**30)  # cells of at least radius; codes fit in int64
    span = int(np.floor(extent / h)) + 3
    code = lambda k: (k[:, 0] + 1) * span + (k[:, 1] + 1)  # noqa: E731  (k >= -1)
    keys = np.floor((dense - lo_xy) / h).astype(np.int64)
    dcode = code(keys)
    order = np.argsort(dcode, kind="stable")
    sorted_codes, dense = dcode[order], dense[order]
    qkeys = np.floor((points - lo_xy) / h).astype(np.int64)
    best = np.full(len(points), np.inf)
    for di in (-1, 0, 1):
        for dj in (-1, 0, 1):
            c = code(qkeys + np.array([di, dj]))
            lo = np.searchsorted(sorted_codes, c, side="left")
            hi = np.searchsorted(sorted_codes, c, side="right")
            n = hi - lo
            if not n.any():
                continue
            owner = np.repeat(np.arange(len(points)), n)
            idx = np.arange(n.sum()) - np.repeat(np.cumsum(n) - n, n) + np.repeat(lo, n)
            d2 = ((dense[idx] - points[owner]) ** 2).sum(1)
            np.minimum.at(best, owner, d2)
    return best <= h * h
