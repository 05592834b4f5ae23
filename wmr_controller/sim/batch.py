"""Closed loop for N robots at once (candidates x plant variations): the numpy reference.

The same loop as ``simulation.simulate`` with a sampled law (eq. 7 timing): the reference is
evaluated once at the sample instants t_k = kT; at each t_k the batch law sees the (optionally
noisy) measured q, dq and its torque is held (zero-order hold) over ``ratio`` RK4 steps of
h = T / round(T / integration_step), exactly the step ``simulate`` and the plant node use. The
RK4 is the integrator's, specialised to the reduced (v, omega) dynamics: x, y do not feed back,
so only theta, v, omega are carried through the stages, and the wheel angles are not integrated.

Per robot the run accumulates, on the sample grid from ``metrics_from`` on (as ct_controller's
TrackingMetrics does): ISE per axis (trapezoid), max |e| per axis, mean e^2 per axis, max
position error |(e_x, e_y)|, the torque effort int(tau_l^2 + tau_r^2) dt of the applied
(held) torques, and the fraction of samples at which the law saturated. A robot whose state
turns non-finite or whose error leaves ``error_bound`` is marked failed at that time and put
back on the reference so the arrays stay finite; its metrics are then not meaningful.

``actuation_delay`` (for ``sweep``, docs/tuning.md) delays each robot's commands by whole
integration steps (latency and sample jitter, sim/loop_effects.py); the effort is then that of
the torques the wheels actually get, step by step. Without it the loop is the one above.

sim/batch_kernel.py is the same loop compiled (numba); ``simulate_batch`` runs it where it can
(``kernel``), and test/sim/test_batch_kernel.py holds it to this one.
"""

from __future__ import annotations

import importlib.util
import math
import os
from dataclasses import dataclass

import numpy as np

from wmr_controller.common.angles import wrap_angles
from wmr_controller.common.errors import ConfigError
from wmr_controller.laws.paper_batch import (
    BATCH_FORMS,
    BatchPdComputedTorque,
    BatchPdDigitalComputedTorque,
    BatchPidComputedTorque,
)
from wmr_controller.sim.sampling import evaluation_period, step_times, steps_per_sample

# the laws the compiled loop runs, and whether each integrates (sim/batch_kernel.py's ``pid``)
COMPILED_LAWS = {
    BatchPdComputedTorque: False,
    BatchPdDigitalComputedTorque: False,
    BatchPidComputedTorque: True,
}


@dataclass
class BatchRun:
    t: np.ndarray  # (n_s + 1,) sample instants [s]
    control_period: float
    integration_step: float
    span: float  # s, length of the metrics window
    final_state: np.ndarray  # (N, 5) x, y, theta, v, omega
    ise: np.ndarray  # (N, 3) int e^2 dt per axis (trapezoid on the sample grid)
    max_abs: np.ndarray  # (N, 3) max |e| per axis
    rms: np.ndarray  # (N, 3)
    max_position: np.ndarray  # (N,) max |(e_x, e_y)| [m]
    effort: np.ndarray  # (N,) int (tau_l^2 + tau_r^2) dt [N^2 m^2 s]
    saturated_fraction: np.ndarray  # (N,)
    failed_at: np.ndarray  # (N,) time of the first failure [s], NaN if none
    record: dict | None = None  # per sample: q, dq, error (n_s+1, N, 3); tau (n_s, N, 2); ...
    error_min: np.ndarray | None = None  # (N, 3) min e per axis (signed)
    error_max: np.ndarray | None = None  # (N, 3) max e per axis (signed)


def _as_rows(value, n, width, name):
    arr = np.zeros((n, width)) if value is None else np.asarray(value, dtype=float)
    if arr.ndim == 1:
        arr = np.broadcast_to(arr, (n, width))
    if arr.shape != (n, width) or not np.all(np.isfinite(arr)):
        raise ConfigError(f"{name}: expected finite values of shape ({n}, {width})")
    return arr


class _ReducedRk4:
    """RK4 of (x, y, theta, v, omega) under held wheel torques and held g_d = S^T tau_d."""

    def __init__(self, model, h):
        m = model
        md = m.m * m.d
        self.h, self.hh, self.h6 = h, 0.5 * h, h / 6.0
        self.d, self.r, self.b = m.d, m.r, m.b
        self.inv_mv, self.inv_iw = 1.0 / m.reduced_mass, 1.0 / m.reduced_inertia
        self.a1, self.a2 = md / m.reduced_mass, m.f_wheel / m.reduced_mass
        self.a3, self.a4 = m.f_wheel * m.b**2 / m.reduced_inertia, md / m.reduced_inertia

    def inputs(self, tl, tr, g1=0.0, g2=0.0):
        """Constant parts of dv/dt, domega/dt (eq. 1 projected with S^T)."""
        fv = ((tl + tr) / self.r - g1) * self.inv_mv
        fw = (self.b * (tr - tl) / self.r - g2) * self.inv_iw
        return fv, fw

    def _deriv(self, c, s, v, w, fv, fw):
        dw = self.d * w
        return (
            v * c - dw * s,
            v * s + dw * c,
            fv + self.a1 * w * w - self.a2 * v,
            fw - self.a3 * w - self.a4 * w * v,
        )

    def step(self, x, y, th, v, w, c, s, fv, fw):
        """One step; c, s = cos, sin of th (already at hand)."""
        hh, h = self.hh, self.h
        k1 = self._deriv(c, s, v, w, fv, fw)
        th2, v2, w2 = th + hh * w, v + hh * k1[2], w + hh * k1[3]
        k2 = self._deriv(np.cos(th2), np.sin(th2), v2, w2, fv, fw)
        th3, v3, w3 = th + hh * w2, v + hh * k2[2], w + hh * k2[3]
        k3 = self._deriv(np.cos(th3), np.sin(th3), v3, w3, fv, fw)
        th4, v4, w4 = th + h * w3, v + h * k3[2], w + h * k3[3]
        k4 = self._deriv(np.cos(th4), np.sin(th4), v4, w4, fv, fw)
        h6 = self.h6
        return (
            x + h6 * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0]),
            y + h6 * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1]),
            th + h6 * (w + 2.0 * w2 + 2.0 * w3 + w4),
            v + h6 * (k1[2] + 2.0 * k2[2] + 2.0 * k3[2] + k4[2]),
            w + h6 * (k1[3] + 2.0 * k2[3] + 2.0 * k3[3] + k4[3]),
        )


class _Metrics:
    """Online per-robot metrics on the samples ``t`` (``period`` apart) from ``metrics_from``
    on: the definition of sim.metrics.tracking_metrics, plus effort and saturation."""

    def __init__(self, n, t, keep, period):
        self.keep, self.n_kept = keep, int(keep.sum())
        first = int(np.argmax(keep))
        self.span = float(t[-1] - t[first])
        self.weight = np.where(keep, period, 0.0)  # trapezoid weights on the kept samples
        self.weight[first] *= 0.5
        self.weight[-1] *= 0.5
        self.period = period
        self.ise, self.sum_sq, self.max_abs = np.zeros((3, n)), np.zeros((3, n)), np.zeros((3, n))
        self.lo, self.hi = np.full((3, n), np.inf), np.full((3, n), -np.inf)
        self.max_pos2, self.effort, self.n_sat = np.zeros(n), np.zeros(n), np.zeros(n)

    def add_error(self, k, e, pos2):
        if self.keep[k]:
            for i in range(3):
                sq = e[i] * e[i]
                self.ise[i] += self.weight[k] * sq
                self.sum_sq[i] += sq
                np.maximum(self.max_abs[i], np.abs(e[i]), out=self.max_abs[i])
                np.minimum(self.lo[i], e[i], out=self.lo[i])
                np.maximum(self.hi[i], e[i], out=self.hi[i])
            np.maximum(self.max_pos2, pos2, out=self.max_pos2)

    def add_input(self, k, tl, tr, saturated):
        if self.keep[k]:
            self.effort += (tl * tl + tr * tr) * self.period
            self.n_sat += saturated

    def add_saturation(self, k, saturated):
        if self.keep[k]:
            self.n_sat += saturated

    def add_applied(self, k, tl, tr, h):
        """Torques applied over one integration step of sample interval k."""
        if self.keep[k]:
            self.effort += (tl * tl + tr * tr) * h


def _checked_delays(delay, n, n_s, ratio) -> np.ndarray:
    """actuation_delay as (n_s, N) whole steps, checked: >= 0, commands arriving in order."""
    delay = np.asarray(delay)
    if delay.ndim != 2 or delay.shape[1] != n or delay.shape[0] < n_s:
        raise ConfigError(f"actuation_delay: expected ({n_s}, {n}) whole steps")
    delay = delay[:n_s].astype(np.int64)
    if delay.min() < 0 or np.any(np.diff(delay, axis=0) <= -ratio):
        raise ConfigError("actuation_delay: steps must be >= 0 and arrive in order")
    return delay


def _ring_depth(delay, ratio) -> int:
    """Samples whose commands a robot may hold at once, computed but not yet superseded."""
    return int(delay.max()) // ratio + 2


class _DelayedCommands:
    """Per robot, the command of sample k reaches the wheels at step k ratio + delay[k, i]
    (delays (n_s, N) whole steps from _checked_delays, arrivals strictly increasing); zero
    torque before the first. A ring buffer keeps the commands computed but possibly not yet
    superseded."""

    def __init__(self, delay, n, n_s, ratio):
        arrival = np.arange(n_s)[:, None] * ratio + delay  # (n_s, N) absolute steps
        self.arrival = np.vstack([arrival, np.full((1, n), np.iinfo(np.int64).max)]).ravel()
        self.n, self.depth = n, _ring_depth(delay, ratio)
        self.buf_l = np.zeros((self.depth + 1) * n)  # rows of N; row ``depth`` stays zero
        self.buf_r = np.zeros((self.depth + 1) * n)
        self.rows = np.arange(n)
        self.nxt = self.rows.copy()  # flat index k N + i of the next command to arrive
        self.slot = self.rows + self.depth * n  # flat buffer index of the applied command

    def store(self, k, tl, tr):
        i = (k % self.depth) * self.n
        self.buf_l[i : i + self.n], self.buf_r[i : i + self.n] = tl, tr

    def applied(self, step):
        """(tau_l, tau_r) on the wheels over integration step ``step``."""
        due = self.arrival.take(self.nxt) <= step
        if due.any():
            k = self.nxt // self.n
            self.slot = np.where(due, (k % self.depth) * self.n + self.rows, self.slot)
            self.nxt = self.nxt + due * self.n
        return self.buf_l.take(self.slot), self.buf_r.take(self.slot)


def _with_noise(values, noise_k, first):
    """values[i] + noise_k[g, first + i] for robot r in group g = r % G."""
    g = noise_k.shape[0]
    return tuple((a.reshape(-1, g) + noise_k[:, first + i]).ravel() for i, a in enumerate(values))


KERNELS = ("auto", "compiled", "numpy")


def simulate_batch(
    plant_model,
    law,
    trajectory,
    duration: float,
    integration_step: float,
    initial_states,
    control_period: float | None = None,
    disturbance=None,
    measurement_noise=None,
    metrics_from: float = 0.0,
    error_bound: float = math.inf,
    record: bool = False,
    actuation_delay=None,
    kernel: str = "auto",
) -> BatchRun:
    """N robots: ``plant_model`` with scalar or (N,) parameters, ``initial_states`` (N, 5) or
    (5,) [x, y, theta, v, omega], ``disturbance`` tau_d (N, 3) or (3,), ``measurement_noise``
    (n_samples, G, 6) added to [q, dq] measured by robot i from group i % G (N % G == 0).
    Failure: non-finite state, |(e_x, e_y)| > error_bound or |e_theta| > error_bound (checked
    at the samples). ``actuation_delay`` (n_samples, N): integration steps from sample k to
    the arrival of its command at robot i's wheels (see _DelayedCommands).

    ``kernel``: "numpy" runs the loop below (the reference), "compiled" the one of
    sim/batch_kernel.py (numba), "auto" the compiled one where numba is installed, the law is
    one of laws/paper_batch.py's and nothing is recorded, else numpy; WMR_BATCH_KERNEL=numpy in
    the environment makes "auto" numpy."""
    if kernel not in KERNELS:
        raise ConfigError(f"kernel: expected one of {', '.join(KERNELS)}, got {kernel!r}")
    period, ratio, h, n_s = _sampling(law, duration, integration_step, control_period)
    n = law.robots
    start = _as_rows(initial_states, n, 5, "initial_states")
    dist = _as_rows(disturbance, n, 3, "disturbance")
    noise = _noise_rows(measurement_noise, n, n_s)
    t = step_times(n_s + 1, ratio * h)  # the sample instants of simulate (and of the nodes)
    keep = t >= metrics_from - 1e-12
    if keep.sum() < 2:
        raise ConfigError(f"metrics_from: {metrics_from} leaves less than two samples")
    metrics = _Metrics(n, t, keep, period)
    delay = None
    if actuation_delay is not None:
        delay = _checked_delays(actuation_delay, n, n_s, ratio)
    loop = _numpy_loop
    if _compiled_wanted(kernel, law, record):
        from wmr_controller.sim import batch_kernel  # noqa: PLC0415 - imported by _compiled_wanted

        loop = batch_kernel.simulate
    final_state, failed_at, rec = loop(
        plant_model, law, trajectory, start, dist, noise, delay, period, ratio, h, n_s, t,
        metrics, error_bound, record,
    )  # fmt: skip
    return _batch_run(t, period, h, metrics, final_state, failed_at, rec)


def compiled_law(kind: str) -> bool:
    """Whether the compiled loop runs the batch form of the law named ``kind``."""
    return BATCH_FORMS.get(kind) in COMPILED_LAWS


def law_not_compiled(law, record: bool) -> str | None:
    """Why this law or run takes the numpy loop whatever is installed, or None."""
    if type(law) not in COMPILED_LAWS:
        return f"the law {type(law).__name__} is not one of laws/paper_batch.py's"
    if record:
        return "record=True runs the numpy loop"
    return None


def _compiled_wanted(kernel, law, record) -> bool:
    """Whether ``kernel`` selects the compiled loop for this law; ConfigError where "compiled"
    cannot be had. numba is imported only for a run it may take (not for a law it does not
    run, nor for a recording one)."""
    if kernel == "numpy" or (kernel == "auto" and os.environ.get("WMR_BATCH_KERNEL") == "numpy"):
        return False
    why = law_not_compiled(law, record)
    if why is None:
        from wmr_controller.sim import batch_kernel  # noqa: PLC0415 - numba: 0.4 s to import

        why = batch_kernel.unsupported(law, record)
    if kernel == "compiled" and why:
        raise ConfigError(f"kernel: compiled: {why}")
    return not why


def load_kernel(robots: int | None = None) -> bool:
    """Load the compiled loop into this process now, as a run of ``robots`` robots would (from
    numba's cache; compiled there on a first start; default: a full run on this process's
    threads): what an engine's workers do before their first chunk (tuning/kernel_preload.py).
    False, and nothing imported, where runs take the numpy loop (WMR_BATCH_KERNEL=numpy, no
    numba)."""
    if os.environ.get("WMR_BATCH_KERNEL") == "numpy" or importlib.util.find_spec("numba") is None:
        return False
    from wmr_controller.sim import batch_kernel  # noqa: PLC0415

    batch_kernel.load(robots)
    return True


def _numpy_loop(plant_model, law, trajectory, start, dist, noise, delay, period, ratio, h, n_s,
                t, metrics, error_bound, record):  # fmt: skip
    """The reference loop, numpy passes over the robots: (final state (N, 5), failed_at (N,),
    record or None); the metrics accumulate in ``metrics``."""
    n = len(start)
    x, y, th, v, w = (c.copy() for c in start.T)
    fx, fy, mz = (np.ascontiguousarray(c) for c in dist.T)
    has_dist = bool(np.any(dist != 0.0))
    ref_q, ref_dq, ref_ddq = (a.tolist() for a in trajectory.evaluate(t))
    delayed = None if delay is None else _DelayedCommands(delay, n, n_s, ratio)
    rk4 = _ReducedRk4(plant_model, h)
    lim = plant_model.max_wheel_torque
    failed_at = np.full(n, np.nan)
    rec = {k: [] for k in ("q", "dq", "error", "tau", "saturated")} if record else None
    law.reset()
    with np.errstate(over="ignore", invalid="ignore"):
        for k in range(n_s + 1):
            c, s = np.cos(th), np.sin(th)
            dq = plant_model.velocity_at(c, s, v, w)  # S(q) nu
            qd = ref_q[k]
            e = (qd[0] - x, qd[1] - y, wrap_angles(qd[2] - th))
            pos2 = e[0] * e[0] + e[1] * e[1]
            ok = (pos2 <= error_bound**2) & (np.abs(e[2]) <= error_bound) & np.isfinite(v + w)
            if not ok.all():  # failed: note when, put back at rest on the reference
                bad = ~ok
                failed_at[bad & np.isnan(failed_at)] = t[k]
                x[bad], y[bad], th[bad], v[bad], w[bad] = qd[0], qd[1], qd[2], 0.0, 0.0
                c, s = np.cos(th), np.sin(th)
                dq = tuple(np.where(bad, 0.0, a) for a in dq)
                e = tuple(np.where(bad, 0.0, a) for a in e)
                pos2 = np.where(bad, 0.0, pos2)
            metrics.add_error(k, e, pos2)
            if record:
                rec["q"].append((x.copy(), y.copy(), th.copy()))
                rec["dq"].append(dq)
                rec["error"].append(e)
            if k == n_s:
                break
            mq, mdq = (x, y, th), dq
            if noise is not None:
                mq, mdq = _with_noise(mq, noise[k], 0), _with_noise(dq, noise[k], 3)
            out = law.compute(mq, mdq, qd, ref_dq[k], ref_ddq[k], period)
            tl, tr = np.clip(out.tau_left, -lim, lim), np.clip(out.tau_right, -lim, lim)
            if delayed is None:
                metrics.add_input(k, tl, tr, out.saturated)
            else:
                metrics.add_saturation(k, out.saturated)
                delayed.store(k, tl, tr)
            if record:
                rec["tau"].append((tl, tr))
                rec["saturated"].append(out.saturated)
            if not has_dist and delayed is None:
                fv, fw = rk4.inputs(tl, tr)
            for j in range(ratio):
                if j:
                    c, s = np.cos(th), np.sin(th)
                if delayed is not None:
                    tl, tr = delayed.applied(k * ratio + j)
                    metrics.add_applied(k, tl, tr, h)
                    if not has_dist:
                        fv, fw = rk4.inputs(tl, tr)
                if has_dist:  # g_d = S(q)^T tau_d at the step's start, held over it
                    fv, fw = rk4.inputs(tl, tr, *plant_model.projected_at(c, s, (fx, fy, mz)))
                x, y, th, v, w = rk4.step(x, y, th, v, w, c, s, fv, fw)
    final_state = np.stack([x, y, th, v, w], axis=1)
    return final_state, failed_at, rec


def _sampling(law, duration, integration_step, control_period):
    """(T, integration steps per sample, h, number of samples) of a run of ``duration``."""
    if not (duration > 0.0 and math.isfinite(duration)):
        raise ConfigError(f"duration: must be > 0, got {duration!r}")
    period = evaluation_period(integration_step, law.sample_period, control_period)
    ratio = steps_per_sample(period, integration_step)
    h = period / ratio
    n_steps = round(duration / h)
    if n_steps % ratio or n_steps == 0:
        raise ConfigError(f"duration: {duration} is not a whole number of samples of {period}")
    return period, ratio, h, n_steps // ratio


def _noise_rows(measurement_noise, n: int, n_s: int):
    """The (n_samples, G, 6) measurement noise as floats, checked; None for none."""
    if measurement_noise is None:
        return None
    noise = np.asarray(measurement_noise, dtype=float)
    if noise.ndim != 3 or noise.shape[0] < n_s or noise.shape[2] != 6 or n % noise.shape[1]:
        raise ConfigError(f"measurement_noise: expected ({n_s}, G, 6), N % G == 0")
    return noise


def _batch_run(t, period, h, m: _Metrics, final_state, failed_at, rec) -> BatchRun:
    if rec is not None:
        sat = np.stack(rec.pop("saturated"))
        rec = {key: np.stack([np.stack(row, axis=-1) for row in val]) for key, val in rec.items()}
        rec["saturated"] = sat
    return BatchRun(
        t=t,
        control_period=period,
        integration_step=h,
        span=m.span,
        final_state=final_state,
        ise=m.ise.T.copy(),
        max_abs=m.max_abs.T.copy(),
        rms=np.sqrt(m.sum_sq.T / m.n_kept),
        max_position=np.sqrt(m.max_pos2),
        effort=m.effort,
        saturated_fraction=m.n_sat / max(1, m.n_kept - 1),
        failed_at=failed_at,
        record=rec,
        error_min=m.lo.T.copy(),
        error_max=m.hi.T.copy(),
    )
