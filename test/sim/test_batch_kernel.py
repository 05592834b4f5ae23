"""The compiled batched loop (sim/batch_kernel.py) against the numpy one it must reproduce.

The numpy loop of ``simulate_batch`` is the reference: on a seeded batch of plant, controller
and gain variations (some saturating, some failing), every law, with and without disturbance,
measurement noise and actuation delay, the two agree to 1e-12 (m, rad, m/s) at every robot.
The kernel's own sin and cos are held to 1 ulp of numpy's.
"""

import dataclasses
import math
import sys
import threading
import time
import types

import numpy as np
import pytest

from wmr_controller.common.errors import ConfigError
from wmr_controller.laws.paper_batch import make_batch_law
from wmr_controller.model.dynamics import DiffDriveModel, batch_model
from wmr_controller.model.robot_file import robot_from_parameter_file
from wmr_controller.reference.flat import FigureEight
from wmr_controller.sim import batch_kernel
from wmr_controller.sim.batch import simulate_batch

needs_numba = pytest.mark.skipif(not batch_kernel.numba, reason="numba is not installed")
BEARCAT = robot_from_parameter_file()
N = 2 * batch_kernel.BLOCK + 7  # two full blocks and a partial one
PERIOD, STEP, DURATION = 0.02, 0.005, 3.0
N_S = round(DURATION / PERIOD)
TRAJECTORY = FigureEight(size=2.0, peak_speed=0.5, cg_offset=BEARCAT.cg_offset)
M_FIELDS = ("error_min", "error_max", "max_abs", "max_position", "rms", "ise", "final_state")


def variations(seed=7, n=N):
    """Plants, controller models, gains, starts and disturbances drawn from ``seed``."""
    rng = np.random.default_rng(seed)
    u = rng.uniform(-1.0, 1.0, (n, 8))
    plants = [
        dataclasses.replace(
            BEARCAT.scaled(
                mass=1 + 0.2 * a[0],
                inertia_z=1 + 0.2 * a[1],
                wheel_radius=1 + 0.03 * a[3],
                wheel_separation=1 + 0.05 * a[4],
                wheel_viscous_friction=1 + 0.5 * a[5],
                max_wheel_torque=1 - 0.3 * abs(a[6]),
            ),
            cg_offset=BEARCAT.cg_offset + 0.03 * a[2],
        )
        for a in u
    ]
    controllers = [BEARCAT.scaled(mass=1 + 0.1 * a[7], inertia_z=1 - 0.1 * a[7]) for a in u]
    kp = np.exp(rng.uniform(np.log(0.5), np.log(400.0), (n, 3)))  # the high end saturates
    kv = np.exp(rng.uniform(np.log(0.2), np.log(60.0), (n, 3)))  # the low end fails
    ki = np.exp(rng.uniform(np.log(0.1), np.log(30.0), (n, 3)))
    q, dq, _ = TRAJECTORY.evaluate(0.0)
    v, w = DiffDriveModel(BEARCAT).twist_from_velocity(q[2], dq)
    start = np.column_stack([q + rng.normal(0, 0.05, (n, 3)), np.full(n, v), np.full(n, w)])
    dist = rng.uniform(-2.0, 2.0, (n, 3)) * [1.0, 1.0, 0.25]
    return plants, controllers, (kp, kv, ki), start, dist


def effects(kind, seed=11):
    """simulate_batch's keyword arguments for one of the loop effects."""
    rng = np.random.default_rng(seed)
    out = {}
    if kind in ("disturbance", "all"):
        out["disturbance"] = variations()[4]
    if kind in ("noise", "all"):
        out["measurement_noise"] = rng.normal(0.0, [1e-3] * 3 + [3e-3] * 3, (N_S, N, 6))
    if kind in ("delay", "all"):
        ratio = round(PERIOD / STEP)
        latency = rng.integers(0, 2 * ratio + 1, N)  # up to two samples late
        jitter = rng.integers(0, ratio, (N_S, N))  # below one sample: in order
        out["actuation_delay"] = latency + jitter
    return out


def run_both(law_kind, effect, seed=7, **extra):
    plants, controllers, (kp, kv, ki), start, _ = variations(seed)
    runs = {}
    for kernel in ("numpy", "compiled"):
        law = make_batch_law(
            law_kind, batch_model(controllers), kp, kv, ki if law_kind == "pid_ct" else None,
            PERIOD, 0.05 if law_kind == "pid_ct" else None,
        )  # fmt: skip
        runs[kernel] = simulate_batch(
            batch_model(plants), law, TRAJECTORY, DURATION, STEP,
            start, control_period=PERIOD, error_bound=0.15, kernel=kernel,
            **effects(effect), **extra,
        )  # fmt: skip
    return runs["numpy"], runs["compiled"]


@needs_numba
@pytest.mark.parametrize("effect", ["none", "disturbance", "noise", "delay", "all"])
@pytest.mark.parametrize("law_kind", ["pd_ct", "pid_ct", "pd_digital"])
def test_compiled_loop_reproduces_the_numpy_loop(law_kind, effect):
    ref, run = run_both(law_kind, effect)
    for name in M_FIELDS:
        np.testing.assert_allclose(getattr(run, name), getattr(ref, name), rtol=0, atol=1e-12)
    np.testing.assert_allclose(run.effort, ref.effort, rtol=1e-12)
    np.testing.assert_array_equal(run.saturated_fraction, ref.saturated_fraction)
    np.testing.assert_array_equal(run.failed_at, ref.failed_at)  # NaN where none failed
    # the batch exercised the paths that branch: saturation, failure, stable tracking
    failed = np.isfinite(ref.failed_at)
    assert 0 < failed.sum() < N - 10
    assert np.any(ref.saturated_fraction[~failed] > 0)
    assert np.any(ref.max_position[~failed] < 0.1)
    assert (run.integration_step, run.span, run.control_period) == (
        ref.integration_step, ref.span, ref.control_period,
    )  # fmt: skip


@needs_numba
def test_a_robot_does_not_depend_on_its_batch_or_the_threads(monkeypatch):
    """Robots are independent lanes: a robot alone, at another lane, or on one thread gets the
    same numbers to the last bit (tune and sweep cut their batches freely)."""
    plants, controllers, (kp, kv, _), start, dist = variations()
    noise = effects("noise")["measurement_noise"]

    def run(rows):
        law = make_batch_law(
            "pd_digital", batch_model([controllers[i] for i in rows]), kp[rows], kv[rows]
        )  # fmt: skip
        return simulate_batch(
            batch_model([plants[i] for i in rows]), law, TRAJECTORY,
            DURATION, STEP, start[rows], disturbance=dist[rows],
            measurement_noise=noise[:, rows], error_bound=0.5, kernel="compiled",
        )  # fmt: skip

    whole = run(np.arange(N))
    rows = np.array([N - 1, 3, 70, 64, 0])
    part = run(rows)
    monkeypatch.setenv("OMP_NUM_THREADS", "1")
    assert batch_kernel.threads() == 1
    one_thread = run(np.arange(N))
    for name in (*M_FIELDS, "effort", "failed_at", "saturated_fraction"):
        np.testing.assert_array_equal(getattr(part, name), getattr(whole, name)[rows])
        np.testing.assert_array_equal(getattr(one_thread, name), getattr(whole, name))


def test_without_numba_auto_is_the_numpy_loop_and_compiled_says_why(monkeypatch):
    monkeypatch.setattr(batch_kernel, "numba", None)
    plants, controllers, (kp, kv, _), start, dist = variations(n=5)
    law = make_batch_law("pd_ct", batch_model(controllers), kp, kv, sample_period=PERIOD)
    args = (batch_model(plants), law, TRAJECTORY, 1.0, STEP, start)
    auto = simulate_batch(*args, disturbance=dist)
    ref = simulate_batch(*args, disturbance=dist, kernel="numpy")
    for name in (*M_FIELDS, "effort", "failed_at", "saturated_fraction"):
        np.testing.assert_array_equal(getattr(auto, name), getattr(ref, name))
    with pytest.raises(ConfigError, match=r"^kernel: compiled: numba is not installed"):
        simulate_batch(*args, kernel="compiled")
    with pytest.raises(ConfigError, match=r"^kernel: expected one of auto, compiled, numpy"):
        simulate_batch(*args, kernel="fast")


@needs_numba
def test_auto_takes_the_compiled_loop_unless_told_or_recording(monkeypatch):
    """The compiled loop is chosen by default; WMR_BATCH_KERNEL=numpy and record=True take the
    numpy one (the kernel records nothing). Seen by which loop gets called."""
    calls = []
    real = batch_kernel.simulate
    monkeypatch.setattr(batch_kernel, "simulate", lambda *a: calls.append(1) or real(*a))
    plants, controllers, (kp, kv, _), start, _ = variations(n=3)
    law = make_batch_law("pd_digital", batch_model(controllers), kp, kv)
    args = (batch_model(plants), law, TRAJECTORY, 0.2, STEP, start)
    simulate_batch(*args)
    assert calls == [1]
    simulate_batch(*args, record=True)
    monkeypatch.setenv("WMR_BATCH_KERNEL", "numpy")
    simulate_batch(*args)
    assert calls == [1]
    simulate_batch(*args, kernel="compiled")  # explicit beats the environment
    assert calls == [1, 1]


def test_threads_are_capped_by_omp_num_threads(monkeypatch):
    monkeypatch.delenv("OMP_NUM_THREADS", raising=False)
    full = batch_kernel.threads()
    monkeypatch.setenv("OMP_NUM_THREADS", "1")  # what Dask's nanny sets in each worker
    assert batch_kernel.threads() == 1
    monkeypatch.setenv("OMP_NUM_THREADS", "not a number")
    assert batch_kernel.threads() == full


def ulps(a, b):
    return np.abs(a - b) / np.spacing(np.maximum(np.abs(b), np.finfo(float).tiny))


def test_sin_cos_within_one_ulp_of_numpy():
    rng = np.random.default_rng(0)
    k = np.arange(-200, 201)
    x = np.concatenate(
        [
            np.linspace(-20.0, 20.0, 20001),
            rng.uniform(-1e5, 1e5, 5000),
            k * (math.pi / 2),  # next to the reduction's worst cases
            np.nextafter(k * (math.pi / 2), math.inf),
            [0.0, -0.0, 1e-300, -1e-300, 1e-8, math.pi, -math.pi, 0.785398163397448],
        ]
    )
    fn = np.vectorize(batch_kernel.sin_cos, otypes=[float, float])
    s, c = fn(x)
    assert ulps(s, np.sin(x)).max() <= 1.0
    assert ulps(c, np.cos(x)).max() <= 1.0
    assert math.copysign(1.0, s[-7]) == -1.0  # sin(-0) = -0


@needs_numba
def test_one_compiled_signature_serves_every_call(monkeypatch):
    """Whatever the arrays a caller passes (one robot's start row, read-only noise, delays or
    none, an integrating law or not), the kernel is compiled (and cached) once: a second
    signature would mean a second compile on a user's first start. One block, or one thread,
    runs block after block without numba's thread pool; more run on the pool."""
    plants, controllers, (kp, kv, ki), start, dist = variations()
    noise = effects("noise")["measurement_noise"].copy()
    noise.flags.writeable = False
    delay = effects("delay")["actuation_delay"]
    pool = []
    real_loop = batch_kernel._loop
    monkeypatch.setattr(batch_kernel, "_loop", lambda *a: pool.append(1) or real_loop(*a))
    for kind, rows, extra in (
        ("pd_digital", [0], {}),
        ("pid_ct", [0, 1, 2], {"measurement_noise": noise[:, :3], "actuation_delay": delay[:, :3]}),
        ("pd_ct", [2], {"disturbance": dist[2]}),
        ("pid_ct", list(range(N)), {"measurement_noise": noise, "actuation_delay": delay}),
    ):
        law = make_batch_law(
            kind, DiffDriveModel(controllers[0]), kp[rows], kv[rows],
            ki[rows] if kind == "pid_ct" else None, PERIOD,
        )  # fmt: skip
        if len(rows) == 1:  # a scalar plant and a (5,) start row
            model, initial = DiffDriveModel(plants[rows[0]]), start[rows[0]]
        else:
            model, initial = batch_model([plants[i] for i in rows]), start[rows]
        simulate_batch(model, law, TRAJECTORY, 0.5, STEP, initial, kernel="compiled", **extra)
    assert len(pool) == (1 if batch_kernel.threads() > 1 else 0)  # the last run only
    assert len(batch_kernel._block.signatures) == 1
    assert len(real_loop.signatures) <= 1


@pytest.mark.parametrize("misses", [0, 1])
def test_a_first_call_says_it_compiles_only_when_numba_missed_its_cache(
    misses, monkeypatch, capsys
):
    """The notice comes NOTICE_AFTER_S into the first call, in the program's name, when numba
    compiles; a first call slow to load from the cache says nothing."""
    stats = types.SimpleNamespace(cache_misses={"sig": misses}, cache_path="/some/cache")
    monkeypatch.setattr(batch_kernel, "NOTICE_AFTER_S", 0.05)
    monkeypatch.setattr(sys, "argv", ["/usr/bin/tune", "x"])
    done = threading.Event()
    dispatcher = types.SimpleNamespace(stats=stats)
    watcher = threading.Thread(target=batch_kernel._notice_if_compiling, args=(dispatcher, done))
    watcher.start()
    time.sleep(0.5)  # the call still running
    done.set()
    watcher.join(timeout=5)
    lines = capsys.readouterr().err.splitlines()
    expected = ["tune: compiling the batched kernel with numba, once (cached in /some/cache)"]
    assert lines == (expected if misses else [])


@needs_numba
def test_a_law_at_every_step_and_a_law_the_kernel_does_not_know(monkeypatch):
    """pd_ct without a sample period runs at every integration step (one step a sample): the
    loops agree there too. A law class the kernel does not know takes the numpy loop."""
    plants, controllers, (kp, kv, _), start, dist = variations(n=20)
    n_s = round(DURATION / STEP)
    noise = np.random.default_rng(2).normal(0.0, 1e-3, (n_s, 20, 6))
    runs = {}
    for kernel in ("numpy", "compiled"):
        law = make_batch_law("pd_ct", batch_model(controllers), kp, kv)
        assert law.sample_period is None
        runs[kernel] = simulate_batch(
            batch_model(plants), law, TRAJECTORY, DURATION, STEP, start, disturbance=dist,
            measurement_noise=noise, error_bound=0.15, kernel=kernel,
        )  # fmt: skip
    for name in M_FIELDS:
        np.testing.assert_allclose(
            getattr(runs["compiled"], name), getattr(runs["numpy"], name), rtol=0, atol=1e-12
        )  # fmt: skip
    np.testing.assert_array_equal(runs["compiled"].failed_at, runs["numpy"].failed_at)

    class OwnLaw(type(law)):
        pass

    own = OwnLaw(batch_model(controllers), kp, kv)
    args = (batch_model(plants), own, TRAJECTORY, 0.2, STEP, start)
    with pytest.raises(ConfigError, match=r"^kernel: compiled: the law OwnLaw is not one of"):
        simulate_batch(*args, kernel="compiled")
    monkeypatch.setattr(batch_kernel, "simulate", lambda *a: pytest.fail("compiled loop ran"))
    auto, ref = simulate_batch(*args), simulate_batch(*args, kernel="numpy")
    np.testing.assert_array_equal(auto.final_state, ref.final_state)
