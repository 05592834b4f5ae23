"""The batched closed loop compiled: ``sim/batch.py``'s loop as one fused numba kernel.

One pass over robots and steps does what ``simulate_batch``'s numpy passes do, in the same
arithmetic: at each sample the failure check, the metrics, the measurement noise and the law
(pd_ct, pid_ct, pd_digital of laws/paper_batch.py, the model's eq. 4 and wheel mapping); at each
integration step the actuation delay and the reduced RK4 (batch._ReducedRk4). ``simulate_batch``
selects it (the numpy loop stays the reference, and the fallback where numba is missing);
test/sim/test_batch_kernel.py holds the two to 1e-12 m.

Robots run in blocks of BLOCK lanes; within a block each loop runs over the lanes, so that the
RK4 step vectorises (AVX2, AVX-512), and the blocks are shared among threads (prange, handed out
one at a time). sin and cos are this module's own (fdlibm's range reduction and kernels, within
1 ulp of libm), since a libm call does not vectorise. Threads: numba's count, capped by
OMP_NUM_THREADS when it is set (Dask's nanny sets 1 in each worker: the workers then share the
cores, one each).

The compiled code is cached (numba ``cache=True``): in ``__pycache__`` beside this file, or where
NUMBA_CACHE_DIR points, or in the user's cache directory when the install is read-only. A compile
that takes more than NOTICE_AFTER_S says so on stderr, once, in the process the user started.
"""

from __future__ import annotations

import contextlib
import importlib.abc
import math
import multiprocessing
import os
import sys
import threading

import numpy as np

try:
    import numba
    from numba import njit, prange
except ImportError:  # the numpy loop is the fallback
    numba = None
else:
    if not os.environ.get("NUMBA_THREADING_LAYER"):  # fork-safe; _lock makes it thread-safe
        numba.config.THREADING_LAYER = "workqueue"

from wmr_controller.common.process import program_name
from wmr_controller.laws.paper_batch import make_batch_law
from wmr_controller.model.dynamics import DiffDriveModel
from wmr_controller.model.robot_file import robot_from_parameter_file
from wmr_controller.sim.batch import (
    COMPILED_LAWS,
    _ReducedRk4,
    _ring_depth,
    law_not_compiled,
    simulate_batch,
)

BLOCK = 64  # lanes per block: the working set of a block stays in L1
NOTICE_AFTER_S = 2.0
NEVER = np.iinfo(np.int64).max
# the per-robot rows the kernel reads and writes (``simulate`` builds them)
PLANT_COLUMNS = ("d", "r", "b", "inv_mv", "inv_iw", "a1", "a2", "a3", "a4", "max_wheel_torque")
PLANT_COLUMNS += ("tau_d_x", "tau_d_y", "tau_d_theta")
LAW_COLUMNS = ("m", "k_wheel", "f_wheel", "b", "iz_kbb", "fbb", "half_r", "d", "max_wheel_torque")
LAW_COLUMNS += ("kp_x", "kp_y", "kp_theta", "kv_x", "kv_y", "kv_theta", "ki_x", "ki_y", "ki_theta")
METRIC_COLUMNS = ("ise", "sum_sq", "max_abs", "lo", "hi")  # 3 each (x, y, theta), then:
METRIC_COLUMNS += ("max_pos2", "effort", "n_sat")

# fdlibm (e_rem_pio2.c, k_sin.c, k_cos.c): pi/2 in 33-bit pieces, the minimax polynomials
INV_PIO2 = 6.36619772367581382433e-01
PIO2_1 = 1.57079632673412561417e00
PIO2_2 = 6.07710050630396597660e-11
PIO2_2T = 2.02226624879595063154e-21
S1, S2, S3 = -1.66666666666666324348e-01, 8.33333333332248946124e-03, -1.98412698298579493134e-04
S4, S5, S6 = 2.75573137070700676789e-06, -2.50507602534068634195e-08, 1.58969099521155010221e-10
C1, C2, C3 = 4.16666666666666019037e-02, -1.38888888888741095749e-03, 2.48015872894767294178e-05
C4, C5, C6 = -2.75573143513906633035e-07, 2.08757232129817482790e-09, -1.13596475577881948265e-11
TWO_PI = 2.0 * math.pi
N_METRICS = 18
PID_FLAG = COMPILED_LAWS  # the laws the kernel runs: integrates or not

_lock = threading.Lock()  # one kernel call at a time: the workqueue layer is not reentrant
_called: set = set()  # the dispatchers called once in this process


def _jit(**options):
    """numba.njit with the cache when some cache directory is writable, else without."""

    def wrap(fn):
        options.setdefault("error_model", "numpy")  # x / 0 is inf or NaN, as in numpy
        try:
            return njit(cache=True, **options)(fn)
        except RuntimeError:  # no writable cache location: compile on each start
            return njit(**options)(fn)

    return wrap


def _identity(**_options):
    return lambda fn: fn


jit = _jit if numba is not None else _identity
parallel_range = prange if numba is not None else range


@jit(inline="always")
def sin_cos(x):
    """(sin x, cos x) within 1 ulp of libm for |x| <= 1e5 (tested; the reduction x - n pi/2 in
    33-bit pieces of pi/2 is exact to |n| < 2^20), fdlibm's kernels, the quadrant by selects:
    no branch, so that the caller's loop vectorises."""
    fn = np.floor(x * INV_PIO2 + 0.5)
    r = x - fn * PIO2_1
    w = fn * PIO2_2
    t = r
    r = t - w
    w = fn * PIO2_2T - ((t - r) - w)
    y = r - w
    yy = (r - y) - w
    z = y * y
    v = z * y
    rs = S2 + z * (S3 + z * (S4 + z * (S5 + z * S6)))
    sin_y = y - ((z * (0.5 * yy - v * rs) - yy) - v * S1)
    zz = z * z
    rc = z * (C1 + z * (C2 + z * C3)) + zz * zz * (C4 + z * (C5 + z * C6))
    hz = 0.5 * z
    one_hz = 1.0 - hz
    cos_y = one_hz + (((1.0 - one_hz) - hz) + (z * rc - y * yy))
    q = np.int64(fn) & 3
    s = cos_y if q & 1 else sin_y
    c = sin_y if q & 1 else cos_y
    return (-s if q & 2 else s), (-c if (q + 1) & 2 else c)


@jit(inline="always")
def _wrap(angle):
    """common.angles.wrap_angles: (-pi, pi]."""
    wrapped = angle - TWO_PI * np.floor((angle + math.pi) / TWO_PI)
    return wrapped + TWO_PI if wrapped <= -math.pi else wrapped


@jit(inline="always")
def _clip(value, lim):
    """np.clip(value, -lim, lim), NaN kept."""
    return lim if value > lim else (-lim if value < -lim else value)


@jit(inline="always")
def _deriv(c, s, v, w, fv, fw, d, a1, a2, a3, a4):
    """batch._ReducedRk4._deriv: d(x, y, v, omega)/dt."""
    dw = d * w
    return v * c - dw * s, v * s + dw * c, fv + a1 * w * w - a2 * v, fw - a3 * w - a4 * w * v


@jit(inline="always")
def _simpson(k1, k2, k3, k4):
    """RK4's weighted sum of the stages, summed left to right."""
    return k1 + 2.0 * k2 + 2.0 * k3 + k4


@jit(inline="always")
def _rk4(x, y, th, v, w, c, s, fv, fw, d, a1, a2, a3, a4, h, hh, h6):
    """batch._ReducedRk4.step, term for term (sin and cos this module's)."""
    k1 = _deriv(c, s, v, w, fv, fw, d, a1, a2, a3, a4)
    th2, v2, w2 = th + hh * w, v + hh * k1[2], w + hh * k1[3]
    s2, c2 = sin_cos(th2)
    k2 = _deriv(c2, s2, v2, w2, fv, fw, d, a1, a2, a3, a4)
    th3, v3, w3 = th + hh * w2, v + hh * k2[2], w + hh * k2[3]
    s3, c3 = sin_cos(th3)
    k3 = _deriv(c3, s3, v3, w3, fv, fw, d, a1, a2, a3, a4)
    th4, v4, w4 = th + h * w3, v + h * k3[2], w + h * k3[3]
    s4, c4 = sin_cos(th4)
    k4 = _deriv(c4, s4, v4, w4, fv, fw, d, a1, a2, a3, a4)
    dx, dy = _simpson(k1[0], k2[0], k3[0], k4[0]), _simpson(k1[1], k2[1], k3[1], k4[1])
    dv, dw = _simpson(k1[2], k2[2], k3[2], k4[2]), _simpson(k1[3], k2[3], k3[3], k4[3])
    return x + h6 * dx, y + h6 * dy, th + h6 * _simpson(w, w2, w3, w4), v + h6 * dv, w + h6 * dw


@jit()
def _block(i0, plant, law, pid, integral_limit, start, ref, noise, has_noise, delay,
           depth, ratio, h, period, weight, keep, t, bound, final, metrics, failed_at):  # fmt: skip
    """Robots i0 .. i0 + BLOCK - 1 (fewer at the end) over the whole run. Per lane: ``st`` the
    state, ``pl`` the plant row, ``held`` the torques on the wheels and their parts
    (tau_l + tau_r) / r, b (tau_r - tau_l) / r of dv/dt, domega/dt (_ReducedRk4.inputs)."""
    n_lanes = min(BLOCK, start.shape[0] - i0)
    n_s = ref.shape[0] - 1
    groups = noise.shape[1]
    hh, h6 = 0.5 * h, h / 6.0
    bound2 = bound**2
    has_delay = depth > 0
    st = np.empty((5, BLOCK))  # x, y, theta, v, omega
    pl = np.empty((len(PLANT_COLUMNS), BLOCK))
    held = np.zeros((4, BLOCK))  # tau_l, tau_r on the wheels; their fv, fw
    integral = np.zeros((3, BLOCK))
    acc = np.zeros((N_METRICS, BLOCK))
    ring = np.zeros((max(depth, 1), 2, BLOCK))  # commands computed, not yet superseded
    next_cmd = np.zeros(BLOCK, dtype=np.int64)  # the sample whose command arrives next
    arrival = np.zeros(BLOCK, dtype=np.int64)  # its step
    fail = np.full(BLOCK, np.nan)
    for lane in range(n_lanes):
        i = i0 + lane
        for c in range(5):
            st[c, lane] = start[i, c]
        for c in range(len(PLANT_COLUMNS)):
            pl[c, lane] = plant[i, c]
        for c in range(3):
            acc[9 + c, lane] = np.inf  # lo
            acc[12 + c, lane] = -np.inf  # hi
        if has_delay:
            arrival[lane] = delay[0, i] if n_s > 0 else NEVER
    for k in range(n_s + 1):
        qd0, qd1, qd2 = ref[k, 0], ref[k, 1], ref[k, 2]
        kept, wk = keep[k], weight[k]
        for lane in range(n_lanes):
            i = i0 + lane
            x, y, th, v, w = st[0, lane], st[1, lane], st[2, lane], st[3, lane], st[4, lane]
            d = pl[0, lane]
            s, c = sin_cos(th)
            dq0, dq1, dq2 = v * c - d * w * s, v * s + d * w * c, w  # S(q) nu
            e0, e1, e2 = qd0 - x, qd1 - y, _wrap(qd2 - th)
            pos2 = e0 * e0 + e1 * e1
            if not (pos2 <= bound2 and abs(e2) <= bound and math.isfinite(v + w)):
                if np.isnan(fail[lane]):
                    fail[lane] = t[k]
                x, y, th, v, w = qd0, qd1, qd2, 0.0, 0.0
                st[0, lane], st[1, lane], st[2, lane], st[3, lane], st[4, lane] = x, y, th, v, w
                dq0, dq1, dq2, e0, e1, e2, pos2 = 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
            if kept:
                for a, e in enumerate((e0, e1, e2)):
                    sq = e * e
                    acc[a, lane] += wk * sq
                    acc[3 + a, lane] += sq
                    acc[6 + a, lane] = np.maximum(acc[6 + a, lane], abs(e))
                    acc[9 + a, lane] = np.minimum(acc[9 + a, lane], e)
                    acc[12 + a, lane] = np.maximum(acc[12 + a, lane], e)
                acc[15, lane] = np.maximum(acc[15, lane], pos2)
            if k == n_s:
                continue
            # the law on the measurement (laws/paper_batch.py)
            if has_noise:
                g = i % groups
                x, y, th = x + noise[k, g, 0], y + noise[k, g, 1], th + noise[k, g, 2]
                dq0, dq1, dq2 = dq0 + noise[k, g, 3], dq1 + noise[k, g, 4], dq2 + noise[k, g, 5]
            le0, le1, le2 = qd0 - x, qd1 - y, _wrap(qd2 - th)
            de0, de1, de2 = ref[k, 3] - dq0, ref[k, 4] - dq1, ref[k, 5] - dq2
            fb0 = law[i, 12] * de0 + law[i, 9] * le0
            fb1 = law[i, 13] * de1 + law[i, 10] * le1
            fb2 = law[i, 14] * de2 + law[i, 11] * le2
            step0 = step1 = step2 = 0.0
            if pid:
                old = integral[0, lane]
                integral[0, lane] = _clip(old + le0 * period, integral_limit)
                step0 = integral[0, lane] - old
                old = integral[1, lane]
                integral[1, lane] = _clip(old + le1 * period, integral_limit)
                step1 = integral[1, lane] - old
                old = integral[2, lane]
                integral[2, lane] = _clip(old + le2 * period, integral_limit)
                step2 = integral[2, lane] - old
                fb0 = fb0 + law[i, 15] * integral[0, lane]
                fb1 = fb1 + law[i, 16] * integral[1, lane]
                fb2 = fb2 + law[i, 17] * integral[2, lane]
            ax, ay, ath = ref[k, 6] + fb0, ref[k, 7] + fb1, ref[k, 8] + fb2
            m, kw, f, b = law[i, 0], law[i, 1], law[i, 2], law[i, 3]
            sm, cm = sin_cos(th)
            v_h = cm * dq0 + sm * dq1  # model.generalized_force_at, eq. 4
            w_h = -sm * dq0 + cm * dq1
            a_h = kw * (cm * ax + sm * ay)
            t0 = m * ax + a_h * cm + kw * dq2 * (-sm * v_h + cm * w_h) + f * v_h * cm
            t1 = m * ay + a_h * sm + kw * dq2 * (cm * v_h + sm * w_h) + f * v_h * sm
            t2 = law[i, 4] * ath - kw * v_h * w_h + law[i, 5] * dq2
            g1 = cm * t0 + sm * t1  # model.wheel_torques_at
            g2 = law[i, 7] * (-sm * t0 + cm * t1) + t2
            tl = law[i, 6] * (g1 - g2 / b)
            tr = law[i, 6] * (g1 + g2 / b)
            lim = law[i, 8]
            sl, sr = _clip(tl, lim), _clip(tr, lim)
            saturated = (sl != tl) or (sr != tr)
            if pid and saturated:  # undo this step's integration where it winds up
                if step0 * integral[0, lane] > 0.0:
                    integral[0, lane] = integral[0, lane] - step0
                if step1 * integral[1, lane] > 0.0:
                    integral[1, lane] = integral[1, lane] - step1
                if step2 * integral[2, lane] > 0.0:
                    integral[2, lane] = integral[2, lane] - step2
            lim = pl[9, lane]  # the plant's motors
            tl, tr = _clip(sl, lim), _clip(sr, lim)
            if kept:
                acc[17, lane] += saturated
            if has_delay:
                ring[k % depth, 0, lane], ring[k % depth, 1, lane] = tl, tr
            else:
                if kept:
                    acc[16, lane] += (tl * tl + tr * tr) * period
                held[0, lane], held[1, lane] = tl, tr
                r = pl[1, lane]
                held[2, lane], held[3, lane] = (tl + tr) / r, pl[2, lane] * (tr - tl) / r
        if k == n_s:
            break
        for j in range(ratio):
            if has_delay:  # batch._DelayedCommands: at most one command arrives per step
                now = k * ratio + j
                for lane in range(n_lanes):
                    if arrival[lane] <= now:
                        due = next_cmd[lane]
                        tl, tr = ring[due % depth, 0, lane], ring[due % depth, 1, lane]
                        held[0, lane], held[1, lane] = tl, tr
                        r = pl[1, lane]
                        held[2, lane], held[3, lane] = (tl + tr) / r, pl[2, lane] * (tr - tl) / r
                        due += 1
                        next_cmd[lane] = due
                        arrival[lane] = NEVER if due >= n_s else due * ratio + delay[due, i0 + lane]
                if kept:  # the effort of the torques the wheels get, step by step
                    for lane in range(n_lanes):
                        tl, tr = held[0, lane], held[1, lane]
                        acc[16, lane] += (tl * tl + tr * tr) * h
            for lane in range(n_lanes):  # the RK4 step: this loop vectorises
                x, y, th, v, w = st[0, lane], st[1, lane], st[2, lane], st[3, lane], st[4, lane]
                d = pl[0, lane]
                s, c = sin_cos(th)
                fx, fy, mz = pl[10, lane], pl[11, lane], pl[12, lane]  # 0 without disturbance
                g1, g2 = c * fx + s * fy, d * (-s * fx + c * fy) + mz  # S(q)^T tau_d
                fv = (held[2, lane] - g1) * pl[3, lane]
                fw = (held[3, lane] - g2) * pl[4, lane]
                x, y, th, v, w = _rk4(
                    x, y, th, v, w, c, s, fv, fw, d, pl[5, lane], pl[6, lane], pl[7, lane],
                    pl[8, lane], h, hh, h6,
                )  # fmt: skip
                st[0, lane], st[1, lane], st[2, lane], st[3, lane], st[4, lane] = x, y, th, v, w
    for lane in range(n_lanes):
        i = i0 + lane
        for c in range(5):
            final[i, c] = st[c, lane]
        for c in range(metrics.shape[1]):
            metrics[i, c] = acc[c, lane]
        failed_at[i] = fail[lane]


@jit(parallel=True)
def _loop(plant, law, pid, integral_limit, start, ref, noise, has_noise, delay, depth,
          ratio, h, period, weight, keep, t, bound, final, metrics, failed_at):  # fmt: skip
    n_blocks = (start.shape[0] + BLOCK - 1) // BLOCK
    for blk in parallel_range(n_blocks):
        _block(blk * BLOCK, plant, law, pid, integral_limit, start, ref, noise,
               has_noise, delay, depth, ratio, h, period, weight, keep, t, bound, final,
               metrics, failed_at)  # fmt: skip


def unsupported(law, record: bool) -> str | None:
    """Why this run cannot take the compiled loop, or None when it can."""
    if numba is None:
        return "numba is not installed (pip install -r requirements.txt)"
    return law_not_compiled(law, record)


def threads() -> int:
    """The threads a kernel call uses: numba's (the cores), capped by OMP_NUM_THREADS."""
    if numba is None:
        return 1
    n = numba.config.NUMBA_NUM_THREADS
    omp = os.environ.get("OMP_NUM_THREADS", "")
    if omp.isdigit() and int(omp) > 0:
        n = min(n, int(omp))
    return n


def _rows(values, dtype=float) -> np.ndarray:
    """``values`` as a C-contiguous, writable array: the one array type the kernel is compiled
    for (a read-only or strided array, e.g. a broadcast row, would compile it again)."""
    return np.require(values, dtype, ("C_CONTIGUOUS", "WRITEABLE", "ALIGNED"))


def _columns(values, n) -> np.ndarray:
    """Scalars or (N,) arrays as the columns of a C-contiguous (N, len(values)) array."""
    return np.stack([np.broadcast_to(np.asarray(v, dtype=float), (n,)) for v in values], axis=1)


def plant_rows(plant_model, h, dist) -> np.ndarray:
    """(N, 13) PLANT_COLUMNS: the constants of batch._ReducedRk4, the motor limit, tau_d."""
    rk4 = _ReducedRk4(plant_model, h)
    values = [getattr(rk4, name) for name in PLANT_COLUMNS[:9]]
    return _columns([*values, plant_model.max_wheel_torque, *dist.T], len(dist))


def law_rows(law, n) -> np.ndarray:
    """(N, 18) LAW_COLUMNS: the controller model's constants, grouped as the model's
    generalized_force_at and wheel_torques_at group them, and the gains."""
    m = law.model
    k, f, b = m.k_wheel, m.f_wheel, m.b
    model = [m.m, k, f, b, m.params.inertia_z + k * b * b, f * b * b, 0.5 * m.r, m.d]
    ki = law.ki if PID_FLAG[type(law)] else (0.0, 0.0, 0.0)
    return _columns([*model, m.max_wheel_torque, *law.kp, *law.kv, *ki], n)


def simulate(plant_model, law, trajectory, start, dist, noise, delay, period, ratio, h, n_s, t,
             metrics, error_bound, record):  # fmt: skip
    """batch._numpy_loop's contract, compiled: (final state (N, 5), failed_at (N,), None), the
    metrics filled into ``metrics`` (a batch._Metrics)."""
    n = len(start)
    limit = getattr(law, "integral_limit", None)
    no_noise, no_delay = np.zeros((1, 1, 6)), np.zeros((1, 1), np.int64)
    args = (
        _rows(plant_rows(plant_model, h, dist)), _rows(law_rows(law, n)), PID_FLAG[type(law)],
        math.inf if limit is None else float(limit), _rows(start),
        _rows(np.concatenate(trajectory.evaluate(t), axis=1)),  # (n_s + 1, 9) q_d, dq_d, d2q_d
        no_noise if noise is None else _rows(noise[:n_s]), noise is not None,
        no_delay if delay is None else _rows(delay, np.int64),
        0 if delay is None else _ring_depth(delay, ratio), int(ratio), float(h), float(period),
        _rows(metrics.weight), _rows(metrics.keep, np.bool_), _rows(t), float(error_bound),
    )  # fmt: skip
    final, acc, failed_at = np.empty((n, 5)), np.empty((n, N_METRICS)), np.empty(n)
    _run(*args, final, acc, failed_at)
    metrics.ise, metrics.sum_sq, metrics.max_abs = acc[:, 0:3].T, acc[:, 3:6].T, acc[:, 6:9].T
    metrics.lo, metrics.hi = acc[:, 9:12].T, acc[:, 12:15].T
    metrics.max_pos2, metrics.effort, metrics.n_sat = acc[:, 15], acc[:, 16], acc[:, 17]
    return final, failed_at, None


class _AtRest:
    """A reference that stays at the origin: load's run."""

    @staticmethod
    def evaluate(t):
        zeros = np.zeros((len(t), 3))
        return zeros, zeros, zeros


def load(robots: int | None = None) -> None:
    """Load the kernel now (from the cache, or compiled): a two-sample pd_digital run of
    ``robots`` robots (default: as many as keep this process's threads() busy, so the
    dispatcher that a full run takes, and only that one)."""
    n = robots or BLOCK * threads()
    law = make_batch_law("pd_digital", DiffDriveModel(robot_from_parameter_file()),
                         np.ones((n, 3)), np.ones((n, 3)))  # fmt: skip
    period = law.sample_period
    simulate_batch(law.model, law, _AtRest(), 2 * period, period, np.zeros(5), kernel="compiled")


class _HiddenInThisThread(importlib.abc.MetaPathFinder):
    """An import of ``package`` or of a module in it fails, in the thread that made this."""

    def __init__(self, package: str):
        self.package, self.thread = package, threading.get_ident()

    def find_spec(self, name, path=None, target=None):
        if threading.get_ident() == self.thread and (
            name == self.package or name.startswith(self.package + ".")
        ):
            raise ModuleNotFoundError(f"{name}: hidden while numba loads", name=name)
        return None


@contextlib.contextmanager
def _without_blas_probe():
    """numba's first load of a compiled function imports its library of implementations, and
    in it probes for BLAS by importing scipy.linalg: 0.2-0.4 s, a third of a warm start here
    (bench_core's cli_start_*). The kernel uses no BLAS, so its first call hides scipy.linalg
    from that probe, in its own thread only, when scipy.linalg is not imported yet. numba then
    takes its own inner product for np.cov and np.correlate; np.dot and np.linalg, which
    import scipy.linalg when they are compiled, and a later import of scipy.linalg work as
    before (test/sim/test_kernel_start.py)."""
    if "scipy.linalg" in sys.modules:
        yield
        return
    finder = _HiddenInThisThread("scipy.linalg")
    sys.meta_path.insert(0, finder)
    try:
        yield
    finally:
        sys.meta_path.remove(finder)


def _notice_if_compiling(dispatcher, done: threading.Event) -> None:
    """From NOTICE_AFTER_S into a first call on, once numba has missed its cache and compiles
    ``dispatcher``, one line on stderr in the name of the program the user started (a slow
    load from the cache says nothing)."""
    if done.wait(NOTICE_AFTER_S):
        return
    while not done.wait(0.2):
        stats = getattr(dispatcher, "stats", None)
        if stats is not None and sum(stats.cache_misses.values()):
            where = stats.cache_path
            cached = f"cached in {where}" if where else "not cached: no writable cache directory"
            program = program_name() or "python"
            print(f"{program}: compiling the batched kernel with numba, once ({cached})",
                  file=sys.stderr, flush=True)  # fmt: skip
            return


def _run(*args) -> None:
    """Every block of robots: on threads() threads through _loop (prange), or, with one thread
    or one block, block after block through _block itself. So numba's thread pool starts only
    where it is used: not in a Dask worker nor for a client's one-block runs (its start leaves
    a multiprocessing lock that a process ended by Ctrl-C reports as leaked). One call at a
    time; a first call that compiles says so (_notice_if_compiling), the first one of the
    process skips numba's BLAS probe (_without_blas_probe)."""
    n_blocks = -(-len(args[4]) // BLOCK)  # args[4]: the (N, 5) start
    n_threads = min(threads(), n_blocks)
    dispatcher = _loop if n_threads > 1 else _block

    def call():
        if n_threads > 1:
            numba.set_num_threads(n_threads)
            numba.set_parallel_chunksize(1)  # blocks handed out one by one: load balance
            _loop(*args)
        else:
            for b in range(n_blocks):
                _block(b * BLOCK, *args)

    with _lock:
        if dispatcher in _called:
            call()
            return
        done, watch = threading.Event(), None
        if multiprocessing.parent_process() is None:  # a Dask worker leaves it to its client
            watch = threading.Thread(target=_notice_if_compiling, args=(dispatcher, done))
            watch.daemon = True
            watch.start()
        try:
            with _without_blas_probe() if not _called else contextlib.nullcontext():
                call()
        finally:
            done.set()
            _called.add(dispatcher)
            if watch is not None:  # gone before the call returns (a fork server forks after)
                watch.join()
