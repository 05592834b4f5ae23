"""Core speed figures, printed as JSON. Not a test: compare the numbers side by side.

    python bench/bench_core.py [--quick]

- law evaluation time per call (PD, PID CT), and the same law written with the matrices of
  eq. 1 and a linear solve (the straightforward numpy way) as baseline;
- plant RK4 steps/s;
- a 20 s closed loop at 1 ms steps with the continuous law at every step, and the same
  scenario the way a user otherwise would write it: scipy solve_ivp restarted at each step;
- the batched closed loop (``simulate_batch``) in robot-steps/s, the compiled kernel and the
  numpy loop on the same batch at h = 1 ms: ``pd_digital`` on the nominal plant (``batch_*``),
  and a sweep's full step (``batch_sweep_*``: pd_digital_case1's variations of
  config/sweeps/bearcat_robustness.yaml, disturbance, odometry noise, actuation delay);
- the nonholonomic laws batched (``nonholonomic_*``): backstepping_ct and adaptive_ct on the
  numpy loop (the kernel has only the paper's laws) beside pd_digital compiled and on numpy,
  the same batch of plants (CG offsets 0.05-0.15 m) on the figure-eight at h = 1 ms;
- the kernel's compile, its cached start, and CLI starts (``tune`` in process and on its
  local cluster, ``sweep``) with a warm cache against the same on the numpy loop, each in a
  fresh process on a 0.2 s scenario (``cli_start_*``; ``--start`` runs only these), and each
  tool's --help, which imports no numba nor Dask (``cli_help_*``).
Targets (2-core machine): law <= 20 us, the 20 s run <= 1 s, batched >= 3e7 robot-steps/s and
>= 5x numpy, a CLI start with a warm cache <= 1 s over numpy's.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import subprocess
import sys
import tempfile
import time
from unittest import mock

import numpy as np
import yaml

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")
sys.path.insert(0, ROOT)
sys.path.insert(0, os.path.join(ROOT, "test", "model"))

from rk4_reference import rk4_step  # noqa: E402

from wmr_controller.common.paths import CONFIG_DIR  # noqa: E402
from wmr_controller.common.yaml_io import load_yaml  # noqa: E402
from wmr_controller.laws.base import Gains  # noqa: E402
from wmr_controller.laws.batch_forms import batch_law  # noqa: E402
from wmr_controller.laws.paper import PdComputedTorque, PidComputedTorque  # noqa: E402
from wmr_controller.laws.paper_batch import make_batch_law  # noqa: E402
from wmr_controller.model.dynamics import DiffDriveModel, batch_model  # noqa: E402
from wmr_controller.model.integrator import RobotState, rk4_step_scalar  # noqa: E402
from wmr_controller.model.robot_file import robot_from_parameter_file  # noqa: E402
from wmr_controller.reference.flat import FigureEight  # noqa: E402
from wmr_controller.reference.paper import Sinusoid  # noqa: E402
from wmr_controller.sim import batch_kernel  # noqa: E402
from wmr_controller.sim.batch import simulate_batch  # noqa: E402
from wmr_controller.sim.closed_loop import simulate  # noqa: E402
from wmr_controller.sim.scenario import load_scenario  # noqa: E402

PARAMS = robot_from_parameter_file()
MODEL = DiffDriveModel(PARAMS)
GAINS = Gains.create(kp=4.0, kv=4.0, ki=1.0)


def best_of(fn, repeats=5):
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return min(times)


def matrix_law(q, dq, q_d, dq_d, d2q_d):
    """Baseline: eq. 5 with M, N, S, B as numpy matrices and a solve for the wheels."""
    q, dq = np.asarray(q), np.asarray(dq)
    e, de = np.asarray(q_d) - q, np.asarray(dq_d) - dq
    u = np.asarray(d2q_d) + 4.0 * de + 4.0 * e
    tau3 = MODEL.mass_matrix(q) @ u + MODEL.nonlinear_terms(q, dq)
    S, B = MODEL.admissible_basis(q), MODEL.input_matrix(q)
    return np.clip(np.linalg.solve(S.T @ B, S.T @ tau3), -60.0, 60.0)


def bench_laws(n):
    q, dq, r = (0.1, 0.2, 0.3), (0.3, 0.1, 0.2), (0.15, 0.1, 0.25)
    out = {}
    for name, law in (
        ("pd_ct", PdComputedTorque(MODEL, GAINS)),
        ("pid_ct", PidComputedTorque(MODEL, GAINS)),
    ):
        t = best_of(lambda law=law: [law.compute(q, dq, r, dq, r, 0.001) for _ in range(n)])
        out[f"{name}_us_per_call"] = 1e6 * t / n
    t = best_of(lambda: [matrix_law(q, dq, r, dq, r) for _ in range(n // 10)])
    out["baseline_matrix_law_us_per_call"] = 1e6 * t / (n // 10)
    return out


def bench_rk4(n):
    """The plant's unrolled scalar RK4, and the generic (float/array) one it is tested against."""
    s = (0.0, 0.0, 0.1, 0.5, 0.2, 0.0, 0.0)
    out = {}
    for name, step in (("rk4_steps_per_s", rk4_step_scalar), ("rk4_generic_steps_per_s", rk4_step)):

        def run(step=step):
            x = s
            for _ in range(n):
                x = step(MODEL, x, 10.0, 12.0, 0.001)

        out[name] = n / best_of(run)
    return out


def closed_loop_20s():
    traj = FigureEight(size=2.0, peak_speed=0.5, cg_offset=PARAMS.cg_offset)
    q, dq, _ = traj.evaluate(0.0)
    v, w = MODEL.twist_from_velocity(q[2], dq)
    start = RobotState(q[0] + 0.05, q[1] - 0.05, q[2], v, w)
    law = PdComputedTorque(MODEL, GAINS)
    t = best_of(lambda: simulate(MODEL, law, traj, 20.0, 0.001, start), repeats=3)
    res = simulate(MODEL, law, traj, 20.0, 0.001, start)
    return t, res, traj, start


def scipy_baseline(traj, start, duration, step):
    """The way a user otherwise writes it: solve_ivp restarted at each step, law in between."""
    from scipy.integrate import solve_ivp  # noqa: PLC0415

    law = PdComputedTorque(MODEL, GAINS)
    y = np.array([start.x, start.y, start.theta, start.v, start.omega])
    n = round(duration / step)
    out = [y]
    for k in range(n):
        t0 = k * step
        q_d, dq_d, d2q_d = (a.tolist() for a in traj.evaluate(t0))
        dq = MODEL.velocity_from_twist(y[2], y[3], y[4])
        tau = law.compute(tuple(y[:3]), dq, q_d, dq_d, d2q_d, step).tau_wheels

        def f(_t, s, tau=tau):
            c, sn = math.cos(s[2]), math.sin(s[2])
            dv, dw = MODEL.reduced_acceleration(s[3], s[4], tau[0], tau[1])
            return [s[3] * c - MODEL.d * s[4] * sn, s[3] * sn + MODEL.d * s[4] * c, s[4], dv, dw]

        y = solve_ivp(f, (t0, t0 + step), y, rtol=1e-9, atol=1e-12).y[:, -1]
        out.append(y)
    return np.array(out)


def plain_batch(n_robots, duration):
    """simulate_batch's arguments: pd_digital (kp 2, kv 1, T 20 ms) on N nominal robots at rest
    on the paper's sinusoid, h = 1 ms."""
    law = make_batch_law("pd_digital", MODEL, [[2.0] * 3] * n_robots, [[1.0] * 3] * n_robots)
    start = np.array([0.0, 0.01, 0.0, 0.0, 0.0])
    return (batch_model([PARAMS] * n_robots), law, Sinusoid(0.01), duration, 0.001, start), {}


def sweep_core():
    """(the spec's module, the run's module, draw(spec, i0, i1)) of the sweep's core: as
    tuning/sweep.py has it, or as its split into sweep_file, sweep_run and variations does."""
    try:
        from wmr_controller.tuning import sweep_file, sweep_run, variations  # noqa: PLC0415
    except ImportError:
        from wmr_controller.tuning import sweep  # noqa: PLC0415

        return sweep, sweep, sweep.draw
    return sweep_file, sweep_run, lambda spec, i0, i1: variations.draw(spec.seed, spec.vary, i0, i1)


def sweep_batch(count):
    """simulate_batch's arguments of one sweep chunk: ``count`` variations of pd_digital_case1
    drawn from config/sweeps/bearcat_robustness.yaml, at the scenario's own step (1 ms)."""
    files, runs, draw = sweep_core()
    spec = files.load_spec(CONFIG_DIR / "sweeps" / "bearcat_robustness.yaml")
    spec = files.with_overrides(spec, count=count, chunk_size=count, integration_step=0.001)
    case = runs.prepare_case(load_scenario("paper/pd_digital_case1"), spec, "case1")
    seen = {}
    with mock.patch.object(runs, "simulate_batch", lambda *a, **kw: seen.update(a=a, kw=kw)):
        runs.simulate_variations(case, spec, draw(spec, 0, count))
    return seen["a"], seen["kw"]


def rates(name, batch, repeats):
    """Robot-steps/s of both loops on one batch, and how far apart their results are."""
    args, kwargs = batch
    steps = len(args[1].kp[0]) * round(args[3] / args[4])
    runs, out = {}, {}
    for kernel, key in (("compiled", f"{name}_robot_steps_per_s"),
                        ("numpy", f"{name}_numpy_robot_steps_per_s")):  # fmt: skip
        simulate_batch(*args, **kwargs, kernel=kernel)  # compiled or loaded, caches warm

        def run(kernel=kernel):
            runs[kernel] = simulate_batch(*args, **kwargs, kernel=kernel)

        out[key] = round(steps / best_of(run, repeats=repeats if kernel == "compiled" else 1))
    out[f"{name}_speedup"] = round(out[f"{name}_robot_steps_per_s"] / out[key], 1)
    a, b = runs["compiled"], runs["numpy"]
    out[f"{name}_max_difference_m"] = float(
        max(np.max(np.abs(a.final_state[:, :2] - b.final_state[:, :2])),
            np.max(np.abs(a.max_position - b.max_position)))
    )  # fmt: skip
    return out


def bench_batch(n_robots, duration, sweep_count, repeats):
    out = {"batch_robots": n_robots, "batch_integration_step_s": 0.001}
    out["batch_kernel_threads"] = batch_kernel.threads()
    out.update(rates("batch", plain_batch(n_robots, duration), repeats))
    out["batch_sweep_variations"] = sweep_count
    out.update(rates("batch_sweep", sweep_batch(sweep_count), repeats))
    return out


def figure_eight_batch(kind, n_robots, duration):
    """simulate_batch's arguments: ``kind`` (its defaults; pd_digital kp = kv = 4; T 20 ms, the
    nominal model) on N plants whose CG offsets span 0.05-0.15 m, starting at rest on the
    figure-eight, h = 1 ms (adaptive_ct's d_hat leaves the reference's d: it projects)."""
    traj = FigureEight(size=2.0, peak_speed=0.5, cg_offset=PARAMS.cg_offset)
    q, _, _ = traj.evaluate(0.0)
    plants = [dataclasses.replace(PARAMS, cg_offset=PARAMS.cg_offset + 0.05 * u)
              for u in np.linspace(-1.0, 1.0, n_robots)]  # fmt: skip
    spec = {"type": kind, "sample_period": 0.02, "kp": [4.0] * 3, "kv": [4.0] * 3}
    law = batch_law(spec, MODEL, n_robots)
    return batch_model(plants), law, traj, duration, 0.001, np.array([*q, 0.0, 0.0])


def bench_nonholonomic(n_robots, duration, repeats):
    """Robot-steps/s of the batched backstepping_ct and adaptive_ct (numpy loop) beside
    pd_digital (compiled and numpy) on the same batch, in the same run."""
    out = {"nonholonomic_robots": n_robots, "nonholonomic_integration_step_s": 0.001}
    steps = n_robots * round(duration / 0.001)
    for kind, kernels in (("pd_digital", ("compiled", "numpy")), ("backstepping_ct", ("numpy",)),
                          ("adaptive_ct", ("numpy",))):  # fmt: skip
        args = figure_eight_batch(kind, n_robots, duration)
        for kernel in kernels:
            simulate_batch(*args, kernel=kernel)  # compiled or loaded, caches warm
            t = best_of(lambda a=args, k=kernel: simulate_batch(*a, kernel=k),
                        repeats=repeats if kernel == "compiled" else 1)  # fmt: skip
            out[f"nonholonomic_{kind}_{kernel}_robot_steps_per_s"] = round(steps / t)
    compiled = out["nonholonomic_pd_digital_compiled_robot_steps_per_s"]
    for kind in ("pd_digital", "backstepping_ct", "adaptive_ct"):
        rate = out[f"nonholonomic_{kind}_numpy_robot_steps_per_s"]
        out[f"nonholonomic_{kind}_numpy_x_slower"] = round(compiled / rate, 1)  # than compiled
    return out


START_CODE = """
import json, sys, time
t0 = time.perf_counter()
from wmr_controller.sim import batch_kernel
t1 = time.perf_counter()
batch_kernel.load({robots})  # 2 blocks: the thread pool's path; 1 robot: one block
t2 = time.perf_counter()
print(json.dumps({{"import_s": t1 - t0, "first_call_s": t2 - t1}}))
"""
HELP_CODE = """
import json, sys, time
t0 = time.perf_counter()
from wmr_controller.tools import {tool}
try:
    code = {tool}.main(["--help"])
except SystemExit as stop:  # argparse's --help
    code = stop.code
print(json.dumps({{"s": time.perf_counter() - t0, "code": code,
                  "loaded": sorted({{m.split(".")[0] for m in sys.modules}} & {{"numba", "llvmlite",
                                    "dask", "distributed"}})}}))
"""


def fresh_process(code, env):
    done = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                          check=True, cwd=ROOT)  # fmt: skip
    return json.loads(done.stdout.strip().splitlines()[-1])


def timed(cmd, env):
    """Wall time of ``cmd`` [s], which must succeed."""
    start = time.perf_counter()
    subprocess.run(cmd, env=env, capture_output=True, check=True, cwd=ROOT)
    return time.perf_counter() - start


def start_scenario(folder) -> str:
    """pd_digital_case1 for 0.2 s (10 samples): a run whose work is nothing beside its start."""
    data = load_yaml(CONFIG_DIR / "paper" / "pd_digital_case1.yaml", "scenario")
    data.update(duration=0.2, robot=str(CONFIG_DIR / data["robot"]))
    path = os.path.join(folder, "start_case.yaml")
    with open(path, "w") as stream:
        yaml.safe_dump(data, stream)
    return path


def start_commands(scenario, out) -> dict:
    """{name: command} of the CLI starts timed: tune in this process and on its default local
    cluster, sweep in this process, each on the 0.2 s scenario."""

    def tool(name):
        return [sys.executable, "-m", f"wmr_controller.tools.{name}", scenario, "--quiet"]

    tune = [*tool("tune"), "--candidates", "4", "--generations", "1", "--variations", "1",
            "--output", f"{out}/t.yaml", "--force"]  # fmt: skip
    sweep = [*tool("sweep"), "--distribution", "bearcat_robustness", "--count", "16",
             "--chunk-size", "16", "--no-plots", "--output", f"{out}/sweep", "--force",
             "--in-process"]  # fmt: skip
    return {"tune": [*tune, "--in-process"], "tune_local_cluster": tune, "sweep": sweep}


def bench_start(repeats):
    """The kernel's compile and its cached start in fresh processes (an empty NUMBA_CACHE_DIR,
    then the same again); then CLI starts with that warm cache against the same commands on the
    numpy loop (WMR_BATCH_KERNEL=numpy: no numba imported, the start before the kernel), on a
    0.2 s scenario so that the work is negligible: each command once untimed (its dispatcher
    loaded once), then ``repeats`` times alternating, the least kept; and each tool's --help,
    which must import none of numba, llvmlite, dask, distributed."""
    out = {"load_average_1min_at_start_section": round(os.getloadavg()[0], 2)}
    with tempfile.TemporaryDirectory() as cache, tempfile.TemporaryDirectory() as work:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache)
        env.pop("WMR_BATCH_KERNEL", None)
        numpy_env = dict(env, WMR_BATCH_KERNEL="numpy")
        compiled = fresh_process(START_CODE.format(robots=2 * batch_kernel.BLOCK), env)
        fresh_process(START_CODE.format(robots=1), env)  # the one-block dispatcher compiled
        cached = fresh_process(START_CODE.format(robots=2 * batch_kernel.BLOCK), env)
        out["kernel_numba_import_s"] = round(compiled["import_s"], 3)
        out["kernel_compile_s"] = round(compiled["first_call_s"], 2)
        out["kernel_cached_start_s"] = round(cached["first_call_s"], 3)
        for name, cmd in start_commands(start_scenario(work), work).items():
            times = {"compiled": [], "numpy": []}
            for kernel_env in (env, numpy_env):
                timed(cmd, kernel_env)  # untimed: caches and the install warm
            for _ in range(repeats):
                times["compiled"].append(timed(cmd, env))
                times["numpy"].append(timed(cmd, numpy_env))
            warm, base = min(times["compiled"]), min(times["numpy"])
            out[f"cli_start_{name}_warm_s"] = round(warm, 3)
            out[f"cli_start_{name}_numpy_s"] = round(base, 3)
            out[f"cli_start_{name}_added_s"] = round(warm - base, 3)
        out["cli_start_warm_s"] = out["cli_start_tune_warm_s"]  # the target's figure
        out["cli_start_numpy_s"] = out["cli_start_tune_numpy_s"]
        out["cli_start_added_s"] = out["cli_start_tune_added_s"]
        helps = {}
        for tool in ("tune", "sweep", "experiment", "identify", "bag_report", "replay_check"):
            helps[tool] = min((fresh_process(HELP_CODE.format(tool=tool), env)
                               for _ in range(repeats)), key=lambda r: r["s"])  # fmt: skip
        out["cli_help_s"] = {tool: round(r["s"], 3) for tool, r in helps.items()}
        out["cli_help_imports"] = sorted({m for r in helps.values() for m in r["loaded"]})
        out["cli_start_repeats"] = repeats
    out["load_average_1min_at_end_of_start_section"] = round(os.getloadavg()[0], 2)
    return out


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="smaller counts (CI smoke run)")
    parser.add_argument("--start", action="store_true", help="only the start section")
    parser.add_argument("--repeats", type=int, default=3, help="of each timed start")
    args = parser.parse_args(argv)
    quick = args.quick
    result = {"machine_cpus": os.cpu_count(), "load_average_1min_at_start": os.getloadavg()[0]}
    if args.start:
        result.update(bench_start(args.repeats))
        print(json.dumps(result, indent=2))
        return
    result.update(bench_laws(2000 if quick else 20000))
    result.update(bench_rk4(2000 if quick else 20000))
    t_run, res, traj, start = closed_loop_20s()
    result["closed_loop_20s_at_1ms_s"] = t_run
    scipy_duration = 1.0 if quick else 20.0
    t0 = time.perf_counter()
    ref = scipy_baseline(traj, start, scipy_duration, 0.001)
    t_scipy = time.perf_counter() - t0
    result["scipy_solve_ivp_20s_s"] = t_scipy * 20.0 / scipy_duration
    result["speedup_vs_scipy"] = result["scipy_solve_ivp_20s_s"] / t_run
    n = len(ref)
    result["max_state_difference_vs_scipy_m"] = float(np.max(np.abs(ref[:, :2] - res.q[:n, :2])))
    if quick:
        result.update(bench_batch(1024, 0.2, 64, repeats=1))
        result.update(bench_nonholonomic(512, 0.2, repeats=1))
    else:
        result.update(bench_batch(8192, 2.0, 2048, repeats=3))
        result.update(bench_nonholonomic(4096, 2.0, repeats=3))
        result.update(bench_start(args.repeats))
    result["targets"] = {
        "law_us_per_call": 20.0,
        "closed_loop_20s_s": 1.0,
        "batch_robot_steps_per_s": 3e7,
        "batch_speedup": 5.0,
        "cli_start_added_s": 1.0,
    }
    result["load_average_1min_at_end"] = round(os.getloadavg()[0], 2)
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
